"""fatrop against IPOPT: the same optimum, multipliers and closed-loop commands.

Tolerances: fatrop stops at a KKT error of 1e-9 of its scaled problem (cost scaled to a largest
gradient of 100, so 1e-9 ≈ 1e-7…1e-5 unscaled), IPOPT (the reference) at 1e-10. A primal error
is about the KKT error over the smallest curvature, which is the posture weight (Qq = 0.01,
curvature 0.02) along the redundant arm's null space, hence ``atol=1e-4`` on w (measured:
1e-5 on mobile-path-constrained). The cost is flat to first order there, so it agrees to ~1e-9
relative; multipliers to 1e-3 of their largest.

The cold first step of fixed-pose-obstacles (a 178° turn past two obstacles, from rest) has
several local minima (costs 14368, 17566, 22326, 22360, 22696 measured), and which one an
interior-point method ends in depends on its barrier path: IPOPT's monotone and adaptive
barriers end in different ones. There the two are compared from a guess shifted from a
solution, as in the closed loop.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cnmpc.control import Controller
from cnmpc.control.warm_start import shift_guess
from cnmpc.errors import InputError
from cnmpc.ocp.transcription import Transcription
from cnmpc.scenarios import get_scenario
from cnmpc.solvers import available_backends, make_backend
from cnmpc.solvers.base import Guess, SolveResult
from cnmpc.solvers.fatrop import (
    FatropBackend,
    objective_scale,
    rolled_out,
    with_needed_slack,
)
from cnmpc.solvers.fatrop_budget import ITERATION_TIME_MARGIN, REAL_TIME_TOL
from cnmpc.solvers.ipopt import IpoptBackend

#: IPOPT as the reference: tight, and with a monotone barrier like fatrop's, so that both
#: follow the same central path into the same local minimum (the adaptive barrier may not).
REFERENCE = {"tol": 1e-10, "mu_strategy": "monotone", "sb": "yes"}


def _cost(tr: Transcription, w: np.ndarray, p: np.ndarray) -> float:
    import casadi as cs

    return float(cs.Function("f", [tr.w, tr.p], [tr.cost()])(w, p))


def _assert_same_optimum(tr: Transcription, p: np.ndarray, ref: SolveResult, res: SolveResult):
    assert isinstance(res, SolveResult)
    assert ref.success and res.success, (ref.status, res.status)
    assert res.status == "SOLVER_RET_SUCCESS" and res.iterations > 0 and res.solve_time_ms > 0
    np.testing.assert_allclose(res.w, ref.w, atol=1e-4)
    f_ref = _cost(tr, ref.w, p)
    assert _cost(tr, res.w, p) == pytest.approx(f_ref, rel=1e-8, abs=1e-8)
    # Multipliers of the same rows (no reordering): both sign conventions are CasADi's.
    scale = 1.0 + np.max(np.abs(ref.lam_g))
    np.testing.assert_allclose(res.lam_g, ref.lam_g, atol=1e-3 * scale)
    np.testing.assert_allclose(res.lam_w, ref.lam_w, atol=1e-3 * (1.0 + np.max(np.abs(ref.lam_w))))


@pytest.mark.parametrize("name", ["fixed-pose", "mobile-path-constrained"])
def test_same_optimum_as_ipopt(name: str, first_step) -> None:
    tr, p, lbw, ubw, w0 = first_step(name)
    guess = Guess(w0)
    ref = IpoptBackend(tr, REFERENCE).solve(p, lbw, ubw, guess)
    res = FatropBackend(tr).solve(p, lbw, ubw, guess)
    _assert_same_optimum(tr, p, ref, res)


@pytest.mark.parametrize("followed", [1.0, 0.5], ids=["plan-followed", "command-halved"])
def test_same_optimum_as_ipopt_on_the_next_step(followed: float, first_step) -> None:
    """fixed-pose-obstacles, the step after IPOPT's first: the guess shifted from its solution,
    x_0 where the plan's first command (or half of it, as the clearance guard may send) took
    the arm. With half the command, the shifted guess breaks the dynamics of stage 0 by half
    the plan's first velocity (0.37 rad/s)."""
    tr, p, lbw, ubw, w0 = first_step("fixed-pose-obstacles")
    ipopt = IpoptBackend(tr, REFERENCE)
    first = ipopt.solve(p, lbw, ubw, Guess(w0))
    assert first.success, first.status
    n, Ts = tr.problem.robot.n_joints, tr.problem.Ts
    v = followed * tr.velocities(first.w)[0]
    q = w0[:n] + 0.5 * Ts * v  # from rest: the ramp covers half of Ts·v
    guess = shift_guess(tr, Guess(first.w, first.lam_w, first.lam_g), q, v)
    lbw, ubw = tr.bounds(q, 0.0, v)
    ref = ipopt.solve(p, lbw, ubw, guess)
    res = FatropBackend(tr).solve(p, lbw, ubw, guess)
    _assert_same_optimum(tr, p, ref, res)
    # Measured 27 and 45; without the cost scaling and the roll-out 36 and a failure (200).
    assert res.iterations <= 60


def test_rolled_out_guess_is_feasible(first_step) -> None:
    """The guess fatrop starts from satisfies the dynamics, the bounds (joints aside) and, with
    its slacks raised, every obstacle constraint: checked on CasADi's own g."""
    import casadi as cs

    tr, p, lbw, ubw, w0 = first_step("fixed-pose-obstacles")
    rng = np.random.default_rng(0)
    w = w0 + rng.normal(scale=0.5, size=w0.shape)  # far from every dynamics and bound
    out = rolled_out(tr, w, lbw, ubw)
    g = np.asarray(cs.Function("g", [tr.w, tr.p], [tr.g])(out, p)).ravel()
    dyn = np.concatenate(tr.dyn_rows)
    assert np.max(np.abs(g[dyn])) < 1e-12
    joints = np.stack(tr.x_idx)[:, tr.stage.q].ravel()
    other = np.setdiff1d(np.arange(tr.n_w), joints)
    assert np.all(out[other] >= lbw[other]) and np.all(out[other] <= ubw[other])
    assert np.array_equal(out[tr.x_idx[0]], np.clip(w, lbw, ubw)[tr.x_idx[0]])  # x_0 pinned
    slack = with_needed_slack(tr, out, g, 1e-4)
    g2 = np.asarray(cs.Function("g", [tr.w, tr.p], [tr.g])(slack, p)).ravel()
    path = np.concatenate(tr.path_rows[1:])
    assert np.min(g2[path]) == pytest.approx(1e-4, abs=1e-12)  # the tightest row at the margin
    assert np.max(np.abs(g2[dyn])) < 1e-12  # σ_{j} = s_{j−1} kept


def test_objective_scale_brings_the_largest_gradient_to_100() -> None:
    assert objective_scale(np.array([1.0, -1e5, 3.0])) == pytest.approx(1e-3)
    assert objective_scale(np.array([50.0, -2.0])) == 1.0
    assert objective_scale(np.zeros(0)) == 1.0


def test_closed_loop_commands_match_ipopt() -> None:
    """Both from IPOPT's first plan (the cold start's local minimum is the method's choice, see
    the module docstring), then 20 steps each on its own warm starts; the first steps pass
    the clearance guard."""
    sc = get_scenario("fixed-pose-obstacles")
    ref = Controller(sc.problem, solver="ipopt", solver_options=REFERENCE)
    fat = Controller(sc.problem, solver="fatrop")
    q = sc.q0.copy()
    ref.warm_up(q, 0.0, sc.obstacles(0.0))
    fat.warm_up(q, 0.0, sc.obstacles(0.0))
    fat._guess, fat._plan = ref._guess, ref._plan.copy()
    sent = None
    for k in range(20):
        obs = sc.obstacles(0.1 * k)
        # The loop sends IPOPT's command: fatrop's next step starts from it too (v_sent).
        a, b = ref.step(q, 0.1 * k, obs), fat.step(q, 0.1 * k, obs, v_sent=sent)
        # Both solved (the clearance guard may scale both commands: the same plan, the same scale).
        assert a.status.value in ("solved", "guarded"), (k, a.status, a.solver_status)
        assert b.status is a.status, (k, a.status, b.status, b.solver_status)
        # 2e-4 at step 2, where fatrop stops at an acceptable point (its dual convergence
        # stalls along the null space; the cost agrees to 2e-8), 1e-6 or less from step 8 on.
        np.testing.assert_allclose(b.v, a.v, atol=5e-4, err_msg=f"step {k}")
        q, sent = a.q_next, a.v
    assert np.linalg.norm(q - sc.q0) > 0.1  # the arm moved: the steps were not all trivial


@pytest.mark.parametrize("name", ["fixed-pose", "fixed-pose-obstacles"])
def test_auto_structure_detection_on_the_transcription_as_is(name: str, first_step) -> None:
    """fatrop gets ``tr.g`` unpermuted; ``structure_detection="auto"`` must find the stages."""
    tr, p, lbw, ubw, w0 = first_step(name)
    guess = Guess(w0)
    backend = FatropBackend(tr)
    res = backend.solve(p, lbw, ubw, guess)
    assert res.success and res.lam_g.shape == (tr.n_g,)
    stats = backend._cold.stats()  # what structure_detection="auto" found
    N, m = tr.N, 8 * 6 if tr.has_slack else 0  # fixed-pose-obstacles: 8 test points × 6 slots
    assert stats["nx"] == [tr.nx] * (N + 1)
    assert stats["nu"] == [tr.nu] * N + [0]
    assert stats["ng"] == [0] + [m] * N == list(tr.ng)


def test_registered_quiet_and_timed(capfd: pytest.CaptureFixture[str], first_step) -> None:
    assert "fatrop" in available_backends()
    tr, p, lbw, ubw, w0 = first_step("fixed-pose")
    guess = Guess(w0)
    backend = make_backend("fatrop", tr)
    assert backend.build_time_s == 0.0 and backend.load_time_s == 0.0
    backend.solve(p, lbw, ubw, guess)
    out = capfd.readouterr()
    assert out.out == "" and out.err == ""


def test_unknown_fatrop_option_is_an_input_error(first_step) -> None:
    tr, p, lbw, ubw, w0 = first_step("fixed-pose")
    guess = Guess(w0)
    with pytest.raises(InputError, match="warm_start_init_point"):
        FatropBackend(tr, {"warm_start_init_point": "yes"}).solve(p, lbw, ubw, guess)


def test_acceptable_point_is_checked_against_the_kkt_conditions(first_step) -> None:
    """IPOPT's solution and multipliers (cost scale 1) pass the backend's own acceptability
    check; the same point moved by 1e-3 rad, or with the multipliers dropped, does not."""
    tr, p, lbw, ubw, w0 = first_step("fixed-pose")
    ref = IpoptBackend(tr, REFERENCE).solve(p, lbw, ubw, Guess(w0))
    backend = FatropBackend(tr)
    p1 = np.append(p, 1.0)
    assert backend._acceptable(ref.w, p1, ref.lam_w, ref.lam_g, lbw, ubw)
    moved = ref.w.copy()
    moved[tr.x_idx[3][0]] += 1e-3
    assert not backend._acceptable(moved, p1, ref.lam_w, ref.lam_g, lbw, ubw)
    zero_w, zero_g = np.zeros_like(ref.lam_w), np.zeros_like(ref.lam_g)
    assert not backend._acceptable(ref.w, p1, zero_w, zero_g, lbw, ubw)


def _next_step(first_step):
    """fixed-pose-obstacles, the step after IPOPT's first, its plan followed: a warm solve
    that takes fatrop a few dozen iterations (the NLP, bounds and shifted guess)."""
    tr, p, lbw, ubw, w0 = first_step("fixed-pose-obstacles")
    first = IpoptBackend(tr, REFERENCE).solve(p, lbw, ubw, Guess(w0))
    n, Ts = tr.problem.robot.n_joints, tr.problem.Ts
    v = tr.velocities(first.w)[0]
    q = w0[:n] + 0.5 * Ts * v
    guess = shift_guess(tr, Guess(first.w, first.lam_w, first.lam_g), q, v)
    lbw1, ubw1 = tr.bounds(q, 0.0, v)
    return tr, p, (lbw, ubw, Guess(w0)), (lbw1, ubw1, guess)


def _feasible(tr: Transcription, w: np.ndarray, p: np.ndarray, lbw, ubw, tol: float) -> bool:
    import casadi as cs

    g = np.asarray(cs.Function("g", [tr.w, tr.p], [tr.g])(w, p)).ravel()
    if tr.has_slack:  # the obstacle slacks at zero too
        sig = [tr.x_idx[k][tr.stage.slack] for k in range(tr.N + 1)]
        inp = [tr.u_idx[k][tr.stage.slack_input] for k in range(tr.N)]
        if np.any(w[sig + inp] > tol):
            return False
    return bool(
        np.all(g >= tr.lbg - tol) and np.all(g <= tr.ubg + tol)
        and np.all(w >= lbw - tol) and np.all(w <= ubw + tol)
    )  # fmt: skip


def test_max_wall_time_caps_the_warm_iterations(first_step) -> None:
    """The limit becomes a cap on the warm solve's iterations, those that fit in it at the
    cold solve's time per iteration (with the margin): a limit of 3.5 cold iterations stops
    the warm solve after 2 or 3 (how many depends on the measured time), a limit below one
    iteration returns before the first, a limit of an hour leaves it as without one (at the
    real-time tolerance)."""
    tr, p, (lbw, ubw, cold), (lbw1, ubw1, warm) = _next_step(first_step)
    free = FatropBackend(tr, {"tol": REAL_TIME_TOL}).solve(p, lbw1, ubw1, warm)
    first = FatropBackend(tr).solve(p, lbw, ubw, cold)
    assert free.success and free.iterations > 5 and first.iterations > 5
    per_iteration = first.solve_time_ms / 1e3 / first.iterations  # [s]
    for limit in (3.5 * ITERATION_TIME_MARGIN * per_iteration, 1e-9, 3600.0):
        backend = FatropBackend(tr, {"max_wall_time": limit})
        assert backend.max_wall_time == limit and backend.iteration_cap is None
        own = backend.solve(p, lbw, ubw, cold)  # the cold solve: never capped
        assert own.iterations == first.iterations
        fit = math.floor(limit / (ITERATION_TIME_MARGIN * own.solve_time_ms / 1e3 / own.iterations))
        assert backend.iteration_cap == min(fit, 201) == backend.caps[0]
        res = backend.solve(p, lbw1, ubw1, warm)  # the estimate is the cold one: the first cap
        if fit < free.iterations:
            # Stopped by the cap: its iterate counts only if it is feasible (0 iterations:
            # the guess, never).
            assert res.iterations == max(fit, 0)
            assert res.success == (fit > 0 and _feasible(tr, res.w, p, lbw1, ubw1, 1e-4))
        else:
            assert res.iterations == free.iterations and res.success
            np.testing.assert_allclose(res.w, free.w, atol=1e-12)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), "fast", True])
def test_max_wall_time_must_be_positive_seconds(bad: object, first_step) -> None:
    tr = first_step("fixed-pose").tr
    with pytest.raises(InputError, match="max_wall_time"):
        FatropBackend(tr, {"max_wall_time": bad})


def test_controller_gives_fatrop_its_budget() -> None:
    """max_solve_time [ms] reaches fatrop as max_wall_time [s], 0.8 of it as for IPOPT."""
    problem = get_scenario("fixed-pose").problem
    assert Controller(problem, solver="fatrop", max_solve_time=50.0).backend.max_wall_time == (
        pytest.approx(0.040)
    )
    assert Controller(problem, solver="fatrop").backend.max_wall_time is None


def test_a_busier_machine_gets_a_smaller_cap(first_step) -> None:
    """The warm solvers' caps come from the cold solve's time per iteration. When the
    estimate rises (a slower machine), the next warm solve runs the smallest cap, and its
    own time brings the estimate back down, slowly."""
    tr, p, (lbw, ubw, cold), (lbw1, ubw1, warm) = _next_step(first_step)
    first = FatropBackend(tr).solve(p, lbw, ubw, cold)
    per_iteration = first.solve_time_ms / 1e3 / first.iterations  # [s]
    backend = FatropBackend(tr, {"max_wall_time": 20 * ITERATION_TIME_MARGIN * per_iteration})
    backend.solve(p, lbw, ubw, cold)
    caps = backend.caps
    assert len(caps) == 3 and caps[0] == backend.iteration_cap and caps[0] > caps[-1] >= 1
    free = FatropBackend(tr, {"tol": REAL_TIME_TOL}).solve(p, lbw1, ubw1, warm)
    assert free.iterations > caps[-1]
    busy = backend.iteration_time * 10.0  # as if the machine had become ten times slower
    backend.iteration_time = busy
    res = backend.solve(p, lbw1, ubw1, warm)
    assert res.iterations == caps[-1]
    assert per_iteration / 10 < backend.iteration_time < busy
