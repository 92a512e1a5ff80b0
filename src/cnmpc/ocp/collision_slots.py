"""Self-collision and scene rows of the OCP, in slots chosen each step.

A robot with 40 spheres has hundreds of sphere pairs, and 40 spheres per primitive; rows for all
of them would make the NLP slow for no gain, since only a few ever come near. As with the
obstacle points (``nearest_slots``), the NLP has a fixed number of slots per stage: ``K_s``
sphere pairs, and ``K_p`` spheres per primitive. Each slot's parameters say which sphere (its
link as a one-hot weight over the links that carry spheres, and its centre in that link) and the
distance it needs, so the sphere's centre is ``c = (Σ_l w_l R_l)·o + Σ_l w_l p_l``: linear in
the parameters, exact, and cheap. Each step, the pairs (spheres) that come nearest over the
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
from cnmpc.ocp.collision_bodies import Bodies, collision_bodies
from cnmpc.ocp.problem import Problem
from cnmpc.scene import clearance_value

PARK = 1e6  # [m²] added to the rows of unused slots
_PARK_R = 1.0  # [m] required distance of an unused slot, keeps its barrier finite


@dataclass(frozen=True, eq=False)
class CollisionSlots:
    """The collision slots of one problem and how to fill them.

    Attributes:
        bodies: the robot's spheres, pairs and the scene.
        frame_links: link-frame indices that carry spheres (the one-hot's entries), (Lb,).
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
        return 2 * (self.n_links + 3) + 2  # (w_a, o_a, w_b, o_b, R, active)

    @property
    def scene_width(self) -> int:
        return self.n_links + 3 + 2  # (w, o, R, active)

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
        Rs = [frames[li][:3, :3] for li in self.frame_links]
        ps = [frames[li][:3, 3] for li in self.frame_links]
        L = self.n_links

        def centre(block: cs.SX) -> cs.SX:
            w, o = block[:L], block[L : L + 3]
            A = sum((w[i] * Rs[i] for i in range(L)), cs.SX.zeros(3, 3))
            b = sum((w[i] * ps[i] for i in range(L)), cs.SX.zeros(3, 1))
            return A @ o + b

        cons, bars = [], []
        for k in range(self.n_self):
            s = p[k * self.self_width : (k + 1) * self.self_width]
            ca, cb = centre(s[: L + 3]), centre(s[L + 3 : 2 * L + 6])
            R, act = s[2 * L + 6], s[2 * L + 7]
            val = cs.sumsqr(ca - cb) - R**2
            if self.self_constraint:
                cons.append(val + (1 - act) * PARK)
            if self.self_barrier:
                bars.append(act * barrier_residual(val, self.barrier_c, self.barrier_margin * R**2))
        base = self.n_self * self.self_width
        for j, prim in enumerate(self.bodies.scene.primitives[: self.n_prims]):
            for k in range(self.n_scene):
                start = base + (j * self.n_scene + k) * self.scene_width
                s = p[start : start + self.scene_width]
                R, act = s[L + 3], s[L + 4]
                val = clearance_value(prim, centre(s[: L + 3]), R)
                if self.scene_constraint:
                    cons.append(val + (1 - act) * PARK)
                if self.scene_barrier:
                    bars.append(
                        act * barrier_residual(val, self.barrier_c, self.barrier_margin * R**2)
                    )
        return cons, bars

    # -- numeric parameters ---------------------------------------------------------------------
    def pack(self, out: np.ndarray, predicted: np.ndarray | None) -> np.ndarray:
        """Fill the slots (``out``, length ``size``) with the nearest pairs and spheres.

        Args:
            predicted: sphere centres (h, m, 3) [m] over the predicted motion, stage 0 first;
                without it (and more candidates than slots) the ones nearest at the robot's
                home configuration are chosen (the controller always passes its prediction).
        """
        b, L = self.bodies, self.n_links
        if predicted is None and self.needs_prediction:
            predicted = b.centres(self.home)[None]
        if self.n_self:
            block = out[: self.n_self * self.self_width].reshape(self.n_self, self.self_width)
            block[:] = 0.0
            block[:, 2 * L + 6] = _PARK_R
            chosen = _nearest(
                len(b.pairs),
                self.n_self,
                None if predicted is None else b.self_clearances(predicted),
            )
            rows = self.sphere_rows
            k = len(chosen)
            block[:k, : L + 3] = rows[b.pairs[chosen, 0]]
            block[:k, L + 3 : 2 * L + 6] = rows[b.pairs[chosen, 1]]
            block[:k, 2 * L + 6] = b.pair_R[chosen]
            block[:k, 2 * L + 7] = 1.0
        if self.n_prims:
            start = self.n_self * self.self_width
            block = out[start : start + self.n_prims * self.n_scene * self.scene_width]
            block = block.reshape(self.n_prims, self.n_scene, self.scene_width)
            block[:] = 0.0
            block[..., L + 3] = _PARK_R
            cl = None if predicted is None else b.scene_clearances(predicted)  # (h, n_prim, m)
            for j in range(self.n_prims):
                ms = len(b.scene_bodies)
                chosen = b.scene_bodies[
                    _nearest(ms, self.n_scene, None if cl is None else cl[:, j])
                ]
                k = len(chosen)
                block[j, :k, : L + 3] = self.sphere_rows[chosen]
                block[j, :k, L + 3] = b.scene_R[chosen]
                block[j, :k, L + 4] = 1.0
        return out

    def missed(self, packed: np.ndarray, predicted: np.ndarray, tol: float = 1e-6) -> bool:
        """Whether a pair or sphere left out of the slots in ``packed`` is closer than its
        required distance (by more than ``tol`` [m]) somewhere along ``predicted`` (h, m, 3)
        [m]: only then does a plan need solving again with the slots chosen anew."""
        b = self.bodies
        if self.n_self and len(b.pairs) > self.n_self:
            block = packed[: self.n_self * self.self_width].reshape(self.n_self, -1)
            worst = b.self_clearances(predicted).min(axis=0)
            for i in np.nonzero(worst < -tol)[0]:
                a, c = b.pairs[i]
                rows = self.sphere_rows
                row = np.concatenate([rows[a], rows[c], [b.pair_R[i], 1.0]])
                if not np.any(np.all(np.isclose(block, row), axis=1)):
                    return True
        if self.n_prims and len(b.scene_bodies) > self.n_scene:
            start = self.n_self * self.self_width
            block = packed[start : start + self.n_prims * self.n_scene * self.scene_width]
            block = block.reshape(self.n_prims, self.n_scene, self.scene_width)
            worst = b.scene_clearances(predicted).min(axis=0)  # (n_prim, m)
            for j, i in zip(*np.nonzero(worst < -tol), strict=True):
                i = b.scene_bodies[i]
                row = np.concatenate([self.sphere_rows[i], [b.scene_R[i], 1.0]])
                if not np.any(np.all(np.isclose(block[j], row), axis=1)):
                    return True
        return False

    @cached_property
    def sphere_rows(self) -> np.ndarray:
        """Each sphere's slot parameters (m, Lb + 3): one-hot link weight, centre offset."""
        w = (self.bodies.links[:, None] == self.frame_links[None, :]).astype(float)
        return np.concatenate([w, self.bodies.offsets], axis=1)


def _nearest(n: int, k: int, clearances: np.ndarray | None) -> np.ndarray:
    """Indices of the k candidates (of n) with the smallest clearance over the stages
    (``clearances`` (h, n) [m]); all of them when n ≤ k."""
    if n <= k:
        return np.arange(n)
    if clearances is None:
        raise ValueError(f"{n} candidates for {k} slots: predicted centres are needed to choose")
    worst = clearances.min(axis=0)
    return np.sort(np.argpartition(worst, k - 1)[:k])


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
