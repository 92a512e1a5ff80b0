"""The iteration deadline of interior-point solves and IPOPT's use of a timed-out iterate."""

from __future__ import annotations

import numpy as np
import pytest

from cnmpc.solvers import deadline as deadline_mod
from cnmpc.solvers.base import Guess
from cnmpc.solvers.deadline import SAFETY, IterationDeadline
from cnmpc.solvers.ipopt import IpoptBackend


class _Clock:
    """A perf_counter that advances only when told to [s]."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_the_deadline_stops_before_an_iteration_that_would_overrun(monkeypatch) -> None:
    """Iterations of 10 ms against a 40 ms limit: after 20 ms, 20 ms are left, 2 iterations,
    so the solver goes on; after 30 ms only 10 ms are, less than 1.5 iterations: it stops."""
    clock = _Clock()
    monkeypatch.setattr(deadline_mod.time, "perf_counter", clock)
    cb = IterationDeadline(2, 1, 0, limit_s=0.040)
    cb.start()
    stops = []
    for _ in range(3):
        clock.now += 0.010
        stops.append(cb.eval([])[0])
    assert stops == [0, 0, 1]
    assert cb.stopped
    cb.start()  # a new solve: the limit counts from its start, the estimate is kept
    assert not cb.stopped
    clock.now += 0.040 - SAFETY * 0.010 + 1e-4
    assert cb.eval([])[0] == 1  # 10 ms estimated, less than 1.5 of them left


def test_a_timed_out_ipopt_iterate_is_used_only_when_feasible(first_step) -> None:
    """A warm IPOPT stopped at once (a 1 ns limit) returns its starting point. Started from a
    solution that is feasible, it counts as solved; started from a guess that breaks the
    dynamics, it does not (the controller then falls back on its plan)."""
    fs = first_step("fixed-pose", horizon=4)
    backend = IpoptBackend(fs.tr, {"sb": "yes", "max_wall_time": 1e-9})
    cold = backend.solve(fs.p, fs.lbw, fs.ubw, Guess(fs.w0))
    assert cold.success and cold.status == "Solve_Succeeded"  # the cold solve has no limit
    warm = backend.solve(fs.p, fs.lbw, fs.ubw, Guess(cold.w, cold.lam_w, cold.lam_g))
    assert warm.status in ("User_Requested_Stop", "Maximum_WallTime_Exceeded")
    assert warm.iterations <= 1
    assert warm.success
    bad = cold.w.copy()
    bad[fs.tr.x_idx[2][0]] += 0.1  # [rad]: joint 1 of stage 2 off its dynamics
    broken = backend.solve(fs.p, fs.lbw, fs.ubw, Guess(bad, cold.lam_w, cold.lam_g))
    assert broken.status in ("User_Requested_Stop", "Maximum_WallTime_Exceeded")
    assert not broken.success


@pytest.mark.parametrize("limit", [None, 10.0])
def test_ipopt_without_a_limit_or_with_a_long_one_converges(first_step, limit) -> None:
    """The callback does not change a solve that has time: the same optimum as without it."""
    fs = first_step("fixed-pose", horizon=4)
    opts = {"sb": "yes"} if limit is None else {"sb": "yes", "max_wall_time": limit}
    backend = IpoptBackend(fs.tr, opts)
    ref = IpoptBackend(fs.tr, {"sb": "yes"})
    cold = ref.solve(fs.p, fs.lbw, fs.ubw, Guess(fs.w0))
    guess = Guess(cold.w + 1e-3, cold.lam_w, cold.lam_g)
    a = backend.solve(fs.p, fs.lbw, fs.ubw, guess)
    b = ref.solve(fs.p, fs.lbw, fs.ubw, guess)
    assert a.status == "Solve_Succeeded" and a.success
    np.testing.assert_allclose(a.w, b.w, atol=1e-9)


def test_a_timed_out_iterate_that_pays_in_slack_is_not_used(first_step) -> None:
    """An unconverged iterate may cut into an obstacle and pay for it in slack: the
    constraints hold, but it is refused. fixed-pose-obstacles' solution with one stage's slack
    raised to 1 cm² (σ_2 and the input s_1 that carries it, so the dynamics hold) is used as
    it is without the slack, and refused with it."""
    fs = first_step("fixed-pose-obstacles", horizon=4)
    tr = fs.tr
    backend = IpoptBackend(tr, {"sb": "yes", "max_wall_time": 1e-9})
    cold = backend.solve(fs.p, fs.lbw, fs.ubw, Guess(fs.w0))
    assert cold.success
    plain = backend.solve(fs.p, fs.lbw, fs.ubw, Guess(cold.w, cold.lam_w, cold.lam_g))
    assert plain.success  # a solution, stopped at once: used
    paid = cold.w.copy()
    paid[tr.x_idx[2][tr.stage.slack]] = paid[tr.u_idx[1][tr.stage.slack_input]] = 0.01
    res = backend.solve(fs.p, fs.lbw, fs.ubw, Guess(paid, cold.lam_w, cold.lam_g))
    assert res.status in ("User_Requested_Stop", "Maximum_WallTime_Exceeded")
    assert not res.success
