"""The robot's spheres as the OCP and the checks see them: against each other (self-collision)
and against the scene's primitives.

Bodies are the collision model's spheres when the robot has one, else its test points (spheres
of radius 0 that keep their own d_min from primitives). Each needs, from a primitive, the
distance ``R_i = r_i + scene_d_min`` (a test point: its d_min); a pair (a, b) of the model
needs ``‖c_a − c_b‖ ≥ R_ab = r_a + r_b + self_margin``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import casadi as cs
import numpy as np

from cnmpc.native_clock import NativeClock
from cnmpc.ocp.problem import Problem
from cnmpc.robot.point_map import ColumnMap, PointMap
from cnmpc.scene import Scene, signed_distance


class SphereClearances(NamedTuple):
    """Clearances [m] along h configurations (h ≥ 1).

    Attributes:
        own: ``‖c_a − c_b‖ − R_ab`` of every pair (h, P).
        scene: ``d(c_i, primitive_j) − R_i`` of the :attr:`Bodies.scene_bodies` (h, n_prim, ms).
    """

    own: np.ndarray
    scene: np.ndarray


@dataclass(frozen=True, eq=False)
class Bodies:
    """Spheres on the robot's links, with what they must keep clear of.

    Attributes:
        links: link-frame index of each sphere (m,).
        offsets: centres in their link frames (m, 3) [m].
        scene_R: required distance of each centre from a primitive (m,) [m].
        scene_bodies: the spheres checked against primitives: those on moving links (a sphere
            on frame 0, the fixed base, cannot be moved away from a static primitive).
        pairs: self-collision pairs (P, 2), indices into the spheres.
        pair_R: required centre distance of each pair (P,) [m].
        scene: the primitives.
        n_frames: number of link frames L (joints + 2: base and tool).
    """

    links: np.ndarray
    offsets: np.ndarray
    scene_R: np.ndarray
    scene_bodies: np.ndarray
    pairs: np.ndarray
    pair_R: np.ndarray
    scene: Scene
    n_frames: int
    centres_fun: cs.Function  # q -> 3 × m world centres [m]
    clearances_fun: cs.Function  # q -> (P + n_prim·ms) × 1: pairs, then each primitive's [m]

    @property
    def n(self) -> int:
        return len(self.links)

    @cached_property
    def _centres_map(self) -> PointMap:
        return PointMap(self.centres_fun)

    def centres(self, q: np.ndarray) -> np.ndarray:
        """World centres (m, 3) [m] at ``q``."""
        return np.asarray(self.centres_fun(q)).T.reshape(-1, 3)

    def centres_along(self, Q: np.ndarray) -> np.ndarray:
        """World centres (h, m, 3) [m] along configurations ``Q`` (h, n)."""
        return self._centres_map(Q)

    def clearances_along(self, Q: np.ndarray) -> SphereClearances:
        """Every pair's and every scene body's clearance along configurations ``Q`` (h, n), in
        one CasADi call (the function mapped over Q): the same values as :meth:`self_clearances` and
        :meth:`scene_clearances` of :meth:`centres_along`, without the NumPy steps between.
        Interpreted; :class:`ClearanceMap` takes a compiled ``clearances_fun``."""
        return self._clearances_map(Q)

    @cached_property
    def _clearances_map(self) -> ClearanceMap:
        return ClearanceMap(self)

    def self_clearances(self, C: np.ndarray) -> np.ndarray:
        """``‖c_a − c_b‖ − R_ab`` (..., P) [m] of every pair, for centres C (..., m, 3)."""
        if not len(self.pairs):
            return np.zeros((*C.shape[:-2], 0))
        d = C[..., self.pairs[:, 0], :] - C[..., self.pairs[:, 1], :]
        return np.sqrt(np.einsum("...i,...i->...", d, d)) - self.pair_R

    def scene_clearances(self, C: np.ndarray) -> np.ndarray:
        """``d(c_i, primitive_j) − R_i`` (..., n_prim, ms) [m] of the :attr:`scene_bodies`, for
        centres C (..., m, 3) of every sphere."""
        lead = C.shape[:-2]
        idx = self.scene_bodies
        flat = C[..., idx, :].reshape(-1, 3)
        rows = [
            signed_distance(prim, flat).reshape(*lead, len(idx)) - self.scene_R[idx]
            for prim in self.scene.primitives
        ]
        return np.stack(rows, axis=-2) if rows else np.zeros((*lead, 0, len(idx)))


class ClearanceMap:
    """``Q (h, n) -> SphereClearances``: :attr:`Bodies.clearances_fun`, or a function with its
    signature (its generated C, ``casadi.external``), mapped over the configurations.

    Args:
        bodies: the spheres whose clearances ``fun`` gives.
        fun: ``q -> (P + n_prim·ms) × 1`` as ``bodies.clearances_fun``; default that one
            (interpreted).
        clock: times the evaluations (optional).
    """

    def __init__(
        self, bodies: Bodies, fun: cs.Function | None = None, clock: NativeClock | None = None
    ) -> None:
        fun = bodies.clearances_fun if fun is None else fun
        ref = bodies.clearances_fun
        if fun.size_in(0) != ref.size_in(0) or fun.size_out(0) != ref.size_out(0):
            raise ValueError(f"{fun.name()}: not the signature of {ref.name()}")
        self.bodies = bodies
        self.fun = fun
        self._map = ColumnMap(fun, clock)

    def __call__(self, Q: np.ndarray) -> SphereClearances:
        b = self.bodies
        flat = self._map(Q)
        P, h = len(b.pairs), len(flat)
        scene = flat[:, P:].reshape(h, len(b.scene), len(b.scene_bodies))
        return SphereClearances(flat[:, :P], scene)


def collision_bodies(problem: Problem) -> Bodies:
    """The bodies of ``problem``'s robot (its collision spheres, else its test points), with
    every pair of its collision model (whether or not the OCP uses them)."""
    robot, settings = problem.robot, problem.obstacles
    model = robot.collision
    if model is not None and model.spheres:
        links = [robot.link_index(s.link) for s in model.spheres]
        offsets = model.centres()
        radii = model.radii()
        scene_R = radii + settings.scene_d_min
        pairs = np.array(model.pairs, dtype=int).reshape(-1, 2)
        pair_R = radii[pairs[:, 0]] + radii[pairs[:, 1]] + settings.self_margin
    else:
        points = problem.test_points
        links = [robot.link_index(tp.link) for tp in points]
        offsets = np.array([tp.offset for tp in points]).reshape(-1, 3)
        scene_R = np.array([tp.d_min for tp in points])
        pairs, pair_R = np.zeros((0, 2), dtype=int), np.zeros(0)
    q = cs.SX.sym("q", robot.n_joints)
    frames = robot.link_frames_sym(q)
    cols = [
        frames[li][:3, :3] @ cs.DM(off) + frames[li][:3, 3]
        for li, off in zip(links, offsets, strict=True)
    ]
    fun = cs.Function("sphere_centres", [q], [cs.horzcat(*cols) if cols else cs.SX(3, 0)])
    scene_bodies = np.nonzero(np.array(links, dtype=int) != 0)[0]
    rows = [cs.norm_2(cols[a] - cols[b]) - R for (a, b), R in zip(pairs, pair_R, strict=True)]
    for prim in problem.scene.primitives:
        rows += [signed_distance(prim, cols[i]) - scene_R[i] for i in scene_bodies]
    clear = cs.Function("sphere_clearances", [q], [cs.vertcat(*rows) if rows else cs.SX(0, 1)])
    return Bodies(
        links=np.array(links, dtype=int),
        offsets=offsets,
        scene_R=np.asarray(scene_R, dtype=float),
        scene_bodies=scene_bodies,
        pairs=pairs,
        pair_R=np.asarray(pair_R, dtype=float),
        scene=problem.scene,
        n_frames=robot.n_joints + 2,
        centres_fun=fun,
        clearances_fun=clear,
    )
