"""Whether a solved plan still has the right obstacle slots: the deciding half of a second solve.

A step's slots (each test point's K nearest obstacle points, the sphere pairs of the
collision slots) are chosen along the plan it starts from. The solve then moves that plan,
and a point no slot holds may now be in its way: a cold start, which plans from the robot
standing still, can give every slot to one nearby cluster and plan a sweep into another.
:class:`SlotCheck` chooses the slots again along the solved plan, packs them into the
parameters, and says whether the step needs solving again; the controller solves
(``Controller._resolve_if_slots_change``). The usual step's C call makes the same decision
along its QP's plan itself (:mod:`cnmpc.ocp.point_choice`, ``ocp/collision_slots.py``).
"""

from __future__ import annotations

import numpy as np

from cnmpc.control.clearance_guard import TOLERANCE
from cnmpc.ocp.collision_bodies import ClearanceMap, SphereClearances
from cnmpc.ocp.obstacles import Obstacles, slot_clearances
from cnmpc.ocp.problem import Problem
from cnmpc.ocp.transcription import Transcription
from cnmpc.robot.point_map import PointMap

#: In the cost modes a new obstacle slot needs no second solve when the plan keeps this many
#: minimum distances clear of it (d ≥ 2·d_min): there the barrier's gradient is about 1 % of
#: its gradient at 1.1·d_min. With 1000 points on mobile-trajectory-constrained, 0 (the
#: constraint mode's rule) changed rti's largest tracking error from 289 to 367 mm (ipopt's
#: from 285 to 309 mm), and 1.0 kept 289 mm with 1.23 instead of 1.58 solves per step
#: (docs/solvers-history.md).
SLOT_BARRIER_CLEARANCE = 1.0


class SlotCheck:
    """The obstacle and collision slots chosen along a plan, and whether they changed in its way.

    Args:
        problem: the problem as planned (its minimum distances with the tracking room).
        transcription: its transcription, whose parameters hold the slots.
        positions: the test points' positions ``Q (m, n) -> (m, nR, 3)`` [m].
        spheres: every sphere pair's and sphere's clearance along a plan, where the
            transcription's collision slots choose by them; else ``None``.
        d_min: each test point's minimum distance (nR,) [m], as planned.
        params: the parameter vector the solver reads; :meth:`changed` writes the new slots
            into it.
    """

    def __init__(
        self,
        problem: Problem,
        transcription: Transcription,
        positions: PointMap,
        spheres: ClearanceMap | None,
        d_min: np.ndarray,
        params: np.ndarray,
    ) -> None:
        self._problem = problem
        self._tr = transcription
        self._positions = positions
        self._spheres = spheres
        self._d_min = d_min
        self._p = params
        self._qi = np.stack(transcription.x_idx)[:, : problem.robot.n_joints]  # joints in w
        col = transcription.collision
        self.predicts = col is not None and col.needs_prediction  # sphere pairs along the plan

    def points(self, w: np.ndarray) -> np.ndarray:
        """Test-point positions (N+1, nR, 3) [m] along the plan in ``w``."""
        return self._positions(w[self._qi])

    def clearances(self, w: np.ndarray) -> SphereClearances | None:
        """Every sphere pair's and sphere's clearance along the plan in ``w`` (N+1 stages),
        when the collision slots need them to choose (``ocp/collision_slots.py``); else
        ``None``."""
        if not self.predicts:
            return None
        return self._spheres(w[self._qi])

    def changed(
        self, w: np.ndarray, obs: Obstacles, refs: np.ndarray | None, points_slotted: bool
    ) -> bool:
        """Whether the plan in ``w``, just solved, needs solving again with the slots chosen
        along it, which it packs into the parameters (with ``obs`` and the reference rows
        ``refs``) where they may have changed.

        A cloud's slots (``points_slotted``: more points than slots) count as changed when a
        test point's K nearest points are others than before and the plan does not keep clear
        of the new ones (:meth:`clear_of`). Collision slots count as changed only when the plan
        violates a pair left out of them."""
        tr = self._tr
        before = self._p[tr.params.obstacles].copy()
        spheres = self.clearances(w)
        missed = spheres is not None and tr.collision.missed(self._p[tr.params.collision], spheres)
        if not points_slotted and not missed:
            return False
        plan_points = self.points(w) if points_slotted else None
        tr.pack_params(
            self._p,
            home=self._problem.robot.home,
            ref_rows=refs,
            obstacles=obs,
            predicted_points=plan_points,
            predicted_clearances=spheres,
        )
        same_obs = not points_slotted or same_slots(
            before, self._p[tr.params.obstacles], tr.params.n_points
        )
        return missed or not (same_obs or self.clear_of(plan_points))

    def clear_of(self, plan_points: np.ndarray) -> bool:
        """Whether a plan whose test points pass ``plan_points`` (N+1, nR, 3) [m] keeps every
        point of the obstacle slots now packed far enough away that solving again with them
        would change little.

        In the constraint mode that is outside the minimum distance: the plan meets the new
        rows (37), and any point it dropped was farther than the new ones, so its row was
        inactive too (to the solver's tolerance). In the cost modes every slot's barrier
        pulls on the optimum, so a new point must be :data:`SLOT_BARRIER_CLEARANCE` minimum
        distances clear. With a dense cloud the nearest few points of a cluster change nearly
        every step: this keeps the second solve for the steps where a new point is in the
        plan's way (a cold start's sweep into a cluster no slot saw)."""
        tr, pb = self._tr, self._problem
        slots = self._p[tr.params.obstacles].reshape(tr.params.n_points, -1, 7)
        clear = slot_clearances(plan_points, slots, self._d_min, pb.Ts)
        if pb.obstacles.mode.cost:
            clear -= SLOT_BARRIER_CLEARANCE * self._d_min[None, :, None]
        return bool(clear.min(initial=np.inf) >= -TOLERANCE)


def same_slots(a: np.ndarray, b: np.ndarray, n_points: int) -> bool:
    """Whether two packed obstacle-slot blocks hold the same points per test point, in any
    order."""
    if np.array_equal(a, b):  # slots go nearest first: the same points mostly keep their order
        return True
    a, b = a.reshape(n_points, -1, 7).tolist(), b.reshape(n_points, -1, 7).tolist()
    # Sets of rows: 100× faster than np.unique(axis=0) on these (K, 7) blocks (3 ms a step
    # with 10 test points).
    return all(set(map(tuple, x)) == set(map(tuple, y)) for x, y in zip(a, b, strict=True))
