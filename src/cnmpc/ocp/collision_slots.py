"""Self-collision and scene rows of the OCP, in slots chosen each step.

A robot with 40 spheres has hundreds of sphere pairs, and 40 spheres per primitive; rows for all
of them would make the NLP slow for no gain, since only a few ever come near. As with the
obstacle points (``nearest_slots``), the NLP has a fixed number of slots per stage: ``K_s``
sphere pairs, and ``K_p`` spheres per primitive. A sphere on link l with centre o in that
link is the slot vector ``s`` that holds ``(o, 1)`` in block l of 4 and 0 elsewhere, so that its
centre is ``M s`` with ``M = [R_1 p_1 … R_L p_L]`` (the stage's link frames): linear in the
parameters and exact. A pair slot holds ``s_a − s_b``, whose image ``M (s_a − s_b)`` is
``c_a − c_b``: one product instead of two, which makes the rti linearisation of
panda-self-collision a third smaller (199 k → 133 k operations). Each slot also holds the
distance it needs. Each step, the pairs (spheres) that come nearest over the
predicted motion fill the slots; the soundness argument of ``nearest_slots`` carries over: any
pair left out stays, at every stage of the predicted motion, at least as far (beyond its own
required distance) as the farthest chosen one at its nearest.

Rows (≥ 0, in m², softened by the stage's slack σ like the point constraints (37)):

* pair: ``‖c_a − c_b‖² − R_ab² + σ``;
* primitive: ``clearance_value(prim, c, R) + σ`` (``cnmpc.scene.distance``).

Unused slots are parked: their row is lifted by ``PARK`` and their barrier weight is 0.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as cs
import numpy as np

from cnmpc.ocp.barrier import barrier_residual
from cnmpc.ocp.collision_bodies import Bodies, SphereClearances, collision_bodies
from cnmpc.ocp.problem import Problem
from cnmpc.scene import clearance_value

PARK = 1e6  # [m²] added to the rows of unused slots
PARK_R = 1.0  # [m] required distance of an unused slot, keeps its barrier finite
#: [m] how far inside its distance a pair left out of the slots may come along a plan before
#: :meth:`CollisionSlots.missed` says so (rounding, not geometry)
MISSED_TOLERANCE = 1e-6


@dataclass(frozen=True, eq=False)
class CollisionSlots:
    """The collision slots of one problem and how to fill them.

    Attributes:
        bodies: the robot's spheres, pairs and the scene.
        frame_links: link-frame indices that carry spheres (the blocks of a slot vector), (Lb,).
        n_self: pair slots per stage (0: no self-collision rows).
        n_scene: sphere slots per primitive (0: no scene rows).
        self_constraint, self_barrier: pair rows as constraints; as barrier cost terms.
        scene_constraint, scene_barrier: the same for the primitives.
        barrier_c: barrier weight [m²]; barrier_margin: as ``ObstacleSettings``.
        home: the robot's home configuration, to choose slots when no prediction is given.
    """

    bodies: Bodies
    frame_links: np.ndarray
    n_self: int
    n_scene: int
    self_constraint: bool
    self_barrier: bool
    scene_constraint: bool
    scene_barrier: bool
    barrier_c: float
    barrier_margin: float
    home: np.ndarray

    # -- layout ---------------------------------------------------------------------------------
    @property
    def n_links(self) -> int:
        return len(self.frame_links)

    @property
    def self_width(self) -> int:
        return self.sphere_width + 2  # (s_a − s_b, R, active)

    @property
    def scene_width(self) -> int:
        return self.sphere_width + 2  # (s, R, active)

    @property
    def n_prims(self) -> int:
        return len(self.bodies.scene) if self.n_scene else 0

    @property
    def size(self) -> int:
        """Number of parameters."""
        return self.n_self * self.self_width + self.n_prims * self.n_scene * self.scene_width

    @property
    def has_constraints(self) -> bool:
        """Whether any stage gets constraint rows (and so needs the slack)."""
        return bool(
            (self.self_constraint and self.n_self) or (self.scene_constraint and self.n_prims)
        )

    @property
    def needs_prediction(self) -> bool:
        """Whether filling the slots needs the predicted sphere centres (more candidates than
        slots)."""
        b = self.bodies
        many = len(b.scene_bodies) > self.n_scene
        return len(b.pairs) > self.n_self > 0 or (self.n_prims > 0 and many)

    # -- symbolic rows --------------------------------------------------------------------------
    def stage_rows(self, frames: list[cs.SX], p: cs.SX) -> tuple[list[cs.SX], list[cs.SX]]:
        """Constraint values (≥ 0 wanted, before the slack) and barrier residuals of one stage.

        Args:
            frames: the stage's link frames (4×4 SX, frames 0..n and the tool).
            p: this problem's collision parameters (``size`` × 1).
        """
        # [R_1 p_1 … R_L p_L] (3 × 4L): a sphere's centre is this times its slot vector.
        M = cs.horzcat(*[frames[li][:3, :] for li in self.frame_links])
        S = self.sphere_width

        def centre(block: cs.SX) -> cs.SX:
            return M @ block

        cons, bars = [], []
        for k in range(self.n_self):
            s = p[k * self.self_width : (k + 1) * self.self_width]
            R, act = s[S], s[S + 1]
            val = cs.sumsqr(centre(s[:S])) - R**2  # c_a − c_b is linear in the slot vector
            if self.self_constraint:
                cons.append(val + (1 - act) * PARK)
            if self.self_barrier:
                bars.append(act * barrier_residual(val, self.barrier_c, self.barrier_margin * R**2))
        base = self.n_self * self.self_width
        for j, prim in enumerate(self.bodies.scene.primitives[: self.n_prims]):
            for k in range(self.n_scene):
                start = base + (j * self.n_scene + k) * self.scene_width
                s = p[start : start + self.scene_width]
                R, act = s[S], s[S + 1]
                val = clearance_value(prim, centre(s[:S]), R)
                if self.scene_constraint:
                    cons.append(val + (1 - act) * PARK)
                if self.scene_barrier:
                    bars.append(
                        act * barrier_residual(val, self.barrier_c, self.barrier_margin * R**2)
                    )
        return cons, bars

    # -- numeric parameters ---------------------------------------------------------------------
    def pack(self, out: np.ndarray, predicted: SphereClearances | None) -> np.ndarray:
        """Fill the slots (``out``, length ``size``) with the nearest pairs and spheres.

        Args:
            predicted: every pair's and sphere's clearances over the predicted motion
                (:meth:`Bodies.clearances_along`, h stages, stage 0 first); without it (and more
                candidates than slots) the ones nearest at the robot's home configuration are
                chosen (the controller always passes its prediction).
        """
        b = self.bodies
        if predicted is None and self.needs_prediction:
            predicted = b.clearances_along(self.home[None])
        if self.n_self:
            block = out[: self.n_self * self.self_width].reshape(self.n_self, self.self_width)
            own = None if predicted is None else predicted.own
            _fill(block, self.pair_table, nearest(len(b.pairs), self.n_self, own))
        if self.n_prims:
            start = self.n_self * self.self_width
            block = out[start : start + self.n_prims * self.n_scene * self.scene_width]
            block = block.reshape(self.n_prims, self.n_scene, self.scene_width)
            cl = None if predicted is None else predicted.scene  # (h, n_prim, ms)
            ms = len(b.scene_bodies)
            for j in range(self.n_prims):
                chosen = nearest(ms, self.n_scene, None if cl is None else cl[:, j])
                _fill(block[j], self.scene_table, b.scene_bodies[chosen])
        return out

    def missed(
        self, packed: np.ndarray, predicted: SphereClearances, tol: float = MISSED_TOLERANCE
    ) -> bool:
        """Whether a pair or sphere left out of the slots in ``packed`` is closer than its
        required distance (by more than ``tol`` [m]) somewhere along ``predicted`` (clearances
        as :meth:`pack` takes them): only then does a plan need solving again with the slots
        chosen anew."""
        b = self.bodies
        # Every pair clear everywhere (the usual step): one reduction, not a search.
        own, scene = predicted.own, predicted.scene
        if self.n_self and len(b.pairs) > self.n_self and own.min(initial=np.inf) < -tol:
            block = packed[: self.n_self * self.self_width].reshape(self.n_self, -1)
            for i in np.nonzero(own.min(axis=0) < -tol)[0]:
                if not np.any(np.all(np.isclose(block, self.pair_table[i]), axis=1)):
                    return True
        many = len(b.scene_bodies) > self.n_scene
        if self.n_prims and many and scene.min(initial=np.inf) < -tol:
            start = self.n_self * self.self_width
            block = packed[start : start + self.n_prims * self.n_scene * self.scene_width]
            block = block.reshape(self.n_prims, self.n_scene, self.scene_width)
            worst = scene.min(axis=0)  # (n_prim, ms)
            for j, i in zip(*np.nonzero(worst < -tol), strict=True):
                row = self.scene_table[b.scene_bodies[i]]
                if not np.any(np.all(np.isclose(block[j], row), axis=1)):
                    return True
        return False

    @property
    def sphere_width(self) -> int:
        """Parameters of one sphere in a slot: ``(o, 1)`` in its link's block of 4."""
        return 4 * self.n_links

    @cached_property
    def pair_table(self) -> np.ndarray:
        """Each sphere pair's slot parameters (P, self_width): the difference of its spheres'
        rows, its distance R [m] and 1.0 (active); :meth:`pack` copies the chosen ones."""
        b, rows = self.bodies, self.sphere_rows
        diff = rows[b.pairs[:, 0]] - rows[b.pairs[:, 1]]
        return np.column_stack([diff, b.pair_R, np.ones(len(b.pairs))])

    @cached_property
    def scene_table(self) -> np.ndarray:
        """Each sphere's slot parameters against a primitive (m, scene_width): its row, its
        distance R [m] and 1.0 (active)."""
        b = self.bodies
        return np.column_stack([self.sphere_rows, b.scene_R, np.ones(b.n)])

    @cached_property
    def sphere_rows(self) -> np.ndarray:
        """Each sphere's slot parameters (m, 4·Lb): ``(o, 1)`` [m] in the block of its link,
        0 elsewhere, so that ``[R_1 p_1 … R_L p_L] @ row`` is its centre ``R_l o + p_l``."""
        b = self.bodies
        rows = np.zeros((b.n, self.n_links, 4))
        link = np.searchsorted(self.frame_links, b.links)
        rows[np.arange(b.n), link, :3] = b.offsets
        rows[np.arange(b.n), link, 3] = 1.0
        return rows.reshape(b.n, -1)


def _fill(block: np.ndarray, table: np.ndarray, chosen: np.ndarray) -> None:
    """Slots ``block`` (k, width) from the rows ``chosen`` of ``table``, the rest parked
    (zeros, radius ``PARK_R``, inactive)."""
    k = len(chosen)
    block[:k] = table[chosen]
    if k < len(block):
        block[k:] = 0.0
        block[k:, -2] = PARK_R


def nearest(n: int, k: int, clearances: np.ndarray | None) -> np.ndarray:
    """Indices of the k candidates (of n) with the smallest clearance over the stages
    (``clearances`` (h, n) [m]), ascending; all of them when n ≤ k. Ties go to the lower
    index and NaN comes last (a stable sort's), as in the controller's C choice
    (``ocp/slot_choice.c``)."""
    if n <= k:
        return np.arange(n)
    if clearances is None:
        raise ValueError(f"{n} candidates for {k} slots: predicted centres are needed to choose")
    worst = clearances.min(axis=0)
    return np.sort(np.argsort(worst, kind="stable")[:k])


def collision_slots(problem: Problem) -> CollisionSlots | None:
    """The collision slots ``problem`` needs, or ``None`` (no self pairs in use, no scene)."""
    settings = problem.obstacles
    mode = settings.mode
    bodies = collision_bodies(problem)
    n_self = min(settings.self_slots, len(bodies.pairs)) if settings.self_collision else 0
    movable = len(bodies.scene_bodies)
    use_scene = len(problem.scene) > 0 and mode.value != "none" and movable > 0
    n_scene = min(settings.scene_slots, movable) if use_scene else 0
    if not n_self and not n_scene:
        return None
    return CollisionSlots(
        bodies=bodies,
        frame_links=np.unique(bodies.links),
        n_self=n_self,
        n_scene=n_scene,
        self_constraint=True,
        # No barrier on pairs: they are constraints in every mode, and a barrier on spheres
        # that always sit close (neighbouring links) holds the motion back: fixed-pose in mode
        # "cost" stalls 0.106 m from its target with it (weight 0.01), 1.7 mm after 3 s without.
        self_barrier=False,
        scene_constraint=mode.constraint,
        scene_barrier=mode.cost,
        barrier_c=settings.collision_c,
        barrier_margin=settings.barrier_margin,
        home=np.asarray(problem.robot.home, dtype=float),
    )
