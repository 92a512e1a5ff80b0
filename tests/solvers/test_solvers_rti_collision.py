"""The RTI backend's screening with self-collision and scene rows: per stage only the rows of
smallest value (the nearest pairs and primitives) enter the QP, and the screened QP's step is
the full QP's when the rows left out are inactive."""

from __future__ import annotations

import casadi as cs
import numpy as np

from cnmpc.ocp import transcribe
from cnmpc.solvers.base import Guess
from cnmpc.solvers.rti.backend import RtiBackend


def _point(pb, tr, q: np.ndarray):
    robot = pb.robot
    p = np.zeros(tr.params.size)
    refs = [pb.task.reference(k * pb.Ts) for k in range(1, tr.N + 1)]
    w = tr.hold(q)
    C = tr.collision.bodies.clearances_along(np.tile(q, (tr.N + 1, 1)))
    tr.pack_params(p, home=robot.home, refs=refs, predicted_clearances=C)
    lbw, ubw = tr.bounds(q)
    return p, lbw, ubw, Guess(w)


def test_screening_keeps_the_nearest_collision_rows(collision_problem) -> None:
    pb = collision_problem(mode="constraint", self_slots=6)
    tr = transcribe(pb)
    m = tr.ng[1]
    assert m == 6 + 3 * 3  # pair slots, then 3 spheres per primitive
    q = np.array([0.2, 2.2, 1.9])  # folded: the last link near the base
    p, lbw, ubw, guess = _point(pb, tr, q)
    M = 4
    rti = RtiBackend(tr, {"max_constraints_per_stage": M, "max_iterations": 1})  # one QP
    rti.prepare(p, guess)
    g = np.asarray(cs.Function("g", [tr.w, tr.p], [tr.g])(guess.w, p)).ravel()
    kept = set(rti._rows[rti._screen.slots.ravel()])
    for k in range(1, tr.N + 1):
        rows = tr.path_rows[k]
        nearest = set(rows[np.argsort(g[rows])[:M]])
        assert nearest <= kept
    # The full QP (every row, a second QP solver) takes the same step.
    hp = rti.feedback(lbw, ubw)
    ref = RtiBackend(
        tr, {"qp_solver": "daqp", "max_constraints_per_stage": None, "max_iterations": 1}
    )
    ref = ref.solve(p, lbw, ubw, guess)
    assert hp.success and ref.success
    step = np.abs(ref.w - guess.w).max()
    assert step > 1e-3
    assert np.abs(hp.w - ref.w).max() <= 1e-4 * step
