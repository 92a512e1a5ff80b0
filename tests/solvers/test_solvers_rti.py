"""The ``rti`` backend: its QP against a second QP solver, convergence to IPOPT's optimum, the
closed loop on the paper's scenarios, and the exact-Hessian hazard on a barrier cost."""

from __future__ import annotations

import dataclasses
import time
from functools import cache

import casadi as cs
import numpy as np
import pytest

import cnmpc
from cnmpc import robots
from cnmpc.errors import InputError
from cnmpc.experiment import RunResult, run_scenario
from cnmpc.native_clock import timed
from cnmpc.ocp import ObstacleSettings, Problem, Weights
from cnmpc.ocp.transcription import Transcription, transcribe
from cnmpc.scenarios import get_scenario, paper_scenario_names
from cnmpc.scenarios.paper import FIXED_OBSTACLES, FIXED_Q0, fixed_target
from cnmpc.scenarios.scenario import Scenario, static_obstacles
from cnmpc.solvers import Guess, make_backend
from cnmpc.solvers.ocpqp import riccati_available
from cnmpc.solvers.rti import RtiBackend
from cnmpc.solvers.rti.layout import qp_layout
from cnmpc.solvers.rti.linearise import gauss_newton_qp
from cnmpc.solvers.rti.screening import screen
from cnmpc.tasks import Path, PoseTarget

QUIET = {"ipopt": {"sb": "yes", "print_level": 0}}
ONE_QP = {"max_iterations": 1}  # the plain real-time iteration


def _point(sc: Scenario, tr: Transcription) -> tuple[np.ndarray, np.ndarray, np.ndarray, Guess]:
    """Parameters, bounds and a cold guess (q0 held) at the scenario's start."""
    pb = sc.problem
    p = np.zeros(tr.params.size)
    refs = None if pb.is_path else [pb.task.reference(0.1 * k) for k in range(1, tr.N + 1)]
    obs = sc.obstacles(0.0) if sc.obstacles else None
    tr.pack_params(p, home=pb.robot.home, refs=refs, obstacles=obs)
    lbw, ubw = tr.bounds(sc.q0)
    return p, lbw, ubw, Guess(tr.hold(sc.q0))


@pytest.mark.parametrize("name", ["fixed-pose-obstacles", "mobile-trajectory-cost"])
@pytest.mark.parametrize("screened", [False, True])
@pytest.mark.parametrize("qp_solver", ["riccati", "hpipm"])
def test_qp_matches_a_second_qp_solver(name: str, screened: bool, qp_solver: str) -> None:
    """riccati and HPIPM on our stage layout (rows as transcribed, gaps negated, optionally
    screened) solve the same QP as DAQP on the plain sparse one: the same step."""
    if qp_solver == "riccati" and not riccati_available():
        pytest.skip("the riccati QP solver needs a C compiler")
    sc = get_scenario(name)
    tr = transcribe(sc.problem)
    p, lbw, ubw, guess = _point(sc, tr)
    opts = {"max_constraints_per_stage": 4 if screened else None, "max_iterations": 1}
    opts["qp_solver"] = qp_solver
    hp = RtiBackend(tr, opts).solve(p, lbw, ubw, guess)
    ref = RtiBackend(tr, {"qp_solver": "daqp", "max_constraints_per_stage": None, **ONE_QP})
    ref = ref.solve(p, lbw, ubw, guess)
    assert hp.success and ref.success
    step = np.abs(ref.w - guess.w).max()
    assert step > 0.1  # a real step, not a trivial QP
    # Both stop at a stationarity residual of 1e-5 on gradients of order 1e4 (qp.py): the
    # velocity changes Δv carry no cost of their own (Qa = 0), so they agree to ~3e-4 of the step.
    assert np.abs(hp.w - ref.w).max() <= 2e-3 * step


def test_qp_rows_are_hpipms_stage_layout_without_reordering() -> None:
    """The QP's constraint matrix, rows as in the NLP: per stage k the gap rows
    ``A_k Δx_k + B_k Δu_k − Δx_{k+1}`` (``−I`` on x_{k+1}), then rows on x_k only, sized as HPIPM
    is told (``ng``); the terminal rows last."""
    sc = get_scenario("fixed-pose-obstacles")
    tr = transcribe(sc.problem)
    p, _, _, guess = _point(sc, tr)
    lay = qp_layout(tr)
    fn, _ = gauss_newton_qp(tr, lay, 1e-8, compiled=False)
    A = fn(guess.w, p)[2].full()
    assert lay.ng == [0] + [8 * 6] * tr.N and A.shape == (tr.n_g, tr.n_w)
    row = 0
    for k in range(tr.N + 1):
        if k < tr.N:
            gap = A[row : row + tr.nx]
            np.testing.assert_array_equal(gap[:, tr.x_idx[k + 1]], -np.eye(tr.nx))
            others = np.ones(tr.n_w, dtype=bool)
            others[np.concatenate([tr.x_idx[k], tr.u_idx[k], tr.x_idx[k + 1]])] = False
            assert not gap[:, others].any()
            row += tr.nx
        con = A[row : row + lay.ng[k]]
        others = np.ones(tr.n_w, dtype=bool)
        others[tr.x_idx[k]] = False
        assert not con[:, others].any() and (lay.ng[k] == 0 or con[:, tr.x_idx[k]].any())
        row += lay.ng[k]
    assert row == tr.n_g


@cache
def _ipopt_optimum(name: str) -> tuple[Transcription, np.ndarray, np.ndarray, np.ndarray, Guess]:
    sc = get_scenario(name)
    tr = transcribe(sc.problem)
    p, lbw, ubw, guess = _point(sc, tr)
    ip = make_backend("ipopt", tr, {"print_level": 0, "sb": "yes", "tol": 1e-10})
    sol = ip.solve(p, lbw, ubw, guess)
    assert sol.success
    return tr, p, lbw, ubw, Guess(sol.w, sol.lam_w, sol.lam_g)


@pytest.mark.parametrize("name", ["fixed-pose", "fixed-pose-obstacles"])
def test_iterated_rti_reaches_ipopts_optimum(name: str) -> None:
    """Gauss–Newton SQP with full steps has the NLP's KKT points as fixed points (only the
    Hessian is approximate): iterating the RTI on one fixed problem from a perturbed optimum
    (the warm-start regime the RTI lives in) lands on IPOPT's optimum, and its multipliers
    satisfy the NLP's stationarity condition."""
    tr, p, lbw, ubw, opt = _ipopt_optimum(name)
    rti = RtiBackend(tr, ONE_QP)
    w0 = opt.w + 0.05 * np.random.default_rng(0).standard_normal(tr.n_w)
    w0[tr.x_idx[0]] = opt.w[tr.x_idx[0]]
    guess = Guess(np.clip(w0, lbw, ubw))
    for _ in range(60):
        res = rti.solve(p, lbw, ubw, guess)
        assert res.success
        assert np.all(res.w >= lbw - 1e-8) and np.all(res.w <= ubw + 1e-8)
        if np.abs(res.w - guess.w).max() < 1e-7:
            break
        guess = Guess(res.w)
    # Up to HPIPM's tolerances (absolute 1e-5 on residuals of gradients of order 10⁴).
    assert np.abs(res.w - opt.w).max() < 1e-3
    f = cs.Function("f", [tr.w, tr.p], [tr.cost()])
    assert float(f(res.w, p)) == pytest.approx(float(f(opt.w, p)), rel=1e-6)
    # ∇f + J_gᵀλ_g + λ_w = 0 with the QP's multipliers mapped back to our constraint order.
    grad = cs.Function(
        "grad", [tr.w, tr.p], [cs.gradient(tr.cost(), tr.w), cs.jacobian(tr.g, tr.w)]
    )
    gf, jg = (np.asarray(v.full()) for v in grad(res.w, p))
    kkt = gf.ravel() + jg.T @ res.lam_g + res.lam_w
    assert np.abs(kkt).max() < 1e-3 * max(1.0, np.abs(gf).max())


#: Closed-loop steps per scenario: the whole run, or a prefix covering the obstacles
#: (trajectory: they are passed around t ≈ 15–22 s; path: around θ ≈ 2.5–3.5 m).
STEPS = {
    "fixed-pose": 60,
    "fixed-pose-obstacles": 60,
    "mobile-trajectory": 60,
    "mobile-trajectory-cost": 230,
    "mobile-trajectory-constrained": 230,
    "mobile-path": 60,
    "mobile-path-cost": 150,
    "mobile-path-constrained": 150,
}


@cache
def _run(name: str, solver: str) -> RunResult:
    return run_scenario(get_scenario(name), solver, STEPS[name], solver_options=QUIET.get(solver))


def _tracking(res: RunResult) -> float:
    """Tracking error [m]: final pose error for a pose target, largest error after the first
    second for a trajectory, largest distance to the path for a path."""
    m, task = res.metrics, res.scenario.problem.task
    if isinstance(task, PoseTarget):
        return m["position_error_m"]["final"]
    if isinstance(task, Path):
        return m["path_distance_m"]["max"]
    return m["position_error_m"]["max_after_1s"]


def test_every_paper_scenario_is_covered() -> None:
    assert sorted(STEPS) == sorted(paper_scenario_names())


@pytest.mark.slow
@pytest.mark.parametrize("name", list(STEPS))
def test_closed_loop_matches_ipopt(name: str) -> None:
    rti, ipopt = _run(name, "rti"), _run(name, "ipopt")
    m = rti.metrics
    assert m["solver_failures"] == 0
    assert not any(m["limit_violation"].values())  # 0.0, or None: no stream to check
    if m["collision_steps"] is not None:
        assert m["collision_steps"] == 0 and m["min_clearance_m"] >= 0.0
    assert _tracking(rti) <= 1.5 * _tracking(ipopt) + 1e-4
    assert np.all(rti.log.iterations == 1)  # Np = 10: one QP per step by default


def _barrier_only() -> Scenario:
    """The LWR IV to the VI-A pose past two obstacle points that are only in the cost (barrier
    weight c = 0.03): nothing hard keeps it out, only the barrier's curvature model."""
    pb = Problem(
        robots.lwr4(),
        PoseTarget(fixed_target()),
        weights=Weights(),
        obstacles=ObstacleSettings(
            mode="cost", test_points=robots.lwr4_test_points(c=0.03), self_collision=False
        ),
    )
    return Scenario("barrier-only", "", pb, FIXED_Q0, 8.0, static_obstacles(FIXED_OBSTACLES))


def test_gauss_newton_keeps_clear_where_exact_hessian_walks_in() -> None:
    """The exact-Hessian hazard: the Lagrangian Hessian of c/s, convexified by eigenvalue
    clipping, loses the barrier's curvature along the obstacle direction, and that RTI steps
    inside the minimum distance. The Gauss–Newton RTI (2JᵀJ of r = sqrt(c/s)) keeps clear."""
    sc = _barrier_only()
    gn = run_scenario(sc, "rti").metrics
    exact = run_scenario(sc, "rti", solver_options={"hessian": "exact"}).metrics
    assert gn["collision_steps"] == 0 and gn["min_clearance_m"] > 0.0
    assert exact["collision_steps"] > 0 and exact["min_clearance_m"] < -0.02


def test_split_equals_solve_and_needs_prepare() -> None:
    sc = get_scenario("fixed-pose")
    tr = transcribe(sc.problem)
    p, lbw, ubw, guess = _point(sc, tr)
    whole = RtiBackend(tr).solve(p, lbw, ubw, guess)
    rti = RtiBackend(tr)  # a fresh one: the QP solver's active-set guess keeps its history
    rti.prepare(p, guess)
    split = rti.feedback(lbw, ubw)
    np.testing.assert_array_equal(whole.w, split.w)
    with pytest.raises(RuntimeError, match="prepare"):
        rti.feedback(lbw, ubw)  # one feedback per preparation
    assert rti.setup_time_s > 0 and rti.build_time_s == rti.load_time_s == 0.0


def test_in_place_qp_equals_a_normal_call_step_after_step() -> None:
    """The QP is evaluated on a FunctionBuffer. CasADi's HPIPM interface uses the output-pointer
    array as scratch, so without re-pointing the outputs every call, the second solve onwards
    wrote its solution elsewhere (the stale step looked like state carried between solves).
    Over a closed loop, every in-place solve equals a normal DM call on the same data."""
    sc = get_scenario("fixed-pose-obstacles")
    ctl = cnmpc.Controller(sc.problem, solver="rti", solver_options={"qp_solver": "hpipm"})
    be, q = ctl.backend, sc.q0
    fn, checked = be._qp.fn, 0
    for k in range(8):
        cmd = ctl.step(q, 0.1 * k, sc.obstacles(0.1 * k))
        data = {n: cs.DM(fn.sparsity_in(n), v) for n, v in be._qp.ins.items() if v.size}
        ref = fn.call(data)
        for name, out in be._qp.outs.items():
            np.testing.assert_allclose(out, ref[name].full().ravel(), rtol=0, atol=1e-12)
        checked += np.abs(be._qp.outs["x"]).max() > 1e-6  # nontrivial steps
        q = cmd.q_next
    assert checked >= 6


def test_controller_reports_feedback_time() -> None:
    """rti's commands report the feedback's time and the time inside its compiled calls (each
    step's share of the backend's running total); ipopt's report neither."""
    pb = cnmpc.Problem(robots.lwr4(), cnmpc.PoseTarget(fixed_target()))
    rti = cnmpc.Controller(pb, solver="rti")
    ipopt = cnmpc.Controller(pb, solver_options=QUIET["ipopt"])
    total = rti.backend.compiled_time_s
    compiled = 0.0
    for k in range(3):
        cmd = rti.step(FIXED_Q0, 0.1 * k)
        assert cmd.ok and cmd.iterations == 1
        assert 0 < cmd.feedback_time_ms < cmd.solve_time_ms
        assert 0 < cmd.compiled_time_ms < cmd.solve_time_ms
        compiled += cmd.compiled_time_ms
    assert compiled == pytest.approx((rti.backend.compiled_time_s - total) * 1e3, rel=1e-9)
    cmd = ipopt.step(FIXED_Q0)
    assert cmd.feedback_time_ms is None and cmd.compiled_time_ms is None


def test_bad_options_name_what_is_allowed() -> None:
    tr = transcribe(get_scenario("fixed-pose").problem)
    with pytest.raises(InputError, match=r"unknown rti option.*allowed: hessian"):
        make_backend("rti", tr, {"hesian": "exact"})
    with pytest.raises(InputError, match="hessian must be one of"):
        make_backend("rti", tr, {"hessian": "newton"})
    with pytest.raises(InputError, match="max_constraints_per_stage"):
        make_backend("rti", tr, {"max_constraints_per_stage": 0})


def test_qp_size_is_linear_in_the_horizon() -> None:
    """What one step evaluates grows linearly in Np: the linearisation's operations and the
    QP's nonzeros (HPIPM's Riccati recursion is linear in N for fixed stage sizes)."""
    pb = get_scenario("mobile-trajectory-constrained").problem
    sizes = {}
    for N in (10, 20, 40):
        rti = RtiBackend(transcribe(dataclasses.replace(pb, horizon=N)))
        fn = rti._lin.fn
        sizes[N] = np.array([fn.n_instructions(), fn.nnz_out(0), fn.nnz_out(2)], dtype=float)
    assert np.all(sizes[40] / sizes[10] < 4.4)
    assert np.all(sizes[40] / sizes[20] < 2.2)


def test_screen_select_and_nonzeros_match_take_along_axis(first_step) -> None:
    """Screen.select / a_nonzeros against take_along_axis and a dense reference: the kept
    rows of the full constraint matrix, row by row."""
    tr = first_step("fixed-pose-obstacles")[0]
    lay = qp_layout(tr)
    _, sp_a = gauss_newton_qp(tr, lay, 1e-6, compiled=False)
    sc = screen(tr, lay, sp_a, 4)
    rng = np.random.default_rng(0)
    a_full = rng.normal(size=sp_a.nnz())
    lba = rng.normal(size=tr.n_g)
    rows, keep = sc.select(lba)
    np.testing.assert_array_equal(rows[sc.slots], np.take_along_axis(sc.con_rows, keep, axis=1))
    dense_full = cs.DM(sp_a, a_full).full()
    dense_red = cs.DM(sc.sparsity, sc.a_nonzeros(a_full, keep)).full()
    np.testing.assert_array_equal(dense_red, dense_full[rows])


def test_controller_reports_its_kernels_time_apart() -> None:
    """The step's time inside the small compiled kernels (bounds, clamp, the guard's chain, the
    screening) is reported apart from the linearisation's and the QP's; together they stay
    within the step. Each kernel call is timed: making the clamp's C call slower by a sleep
    shows up in kernel_time_ms, not in compiled_time_ms."""
    sc = get_scenario("fixed-pose-obstacles")
    ctl = cnmpc.Controller(sc.problem, solver="rti")
    q = sc.q0
    for k in range(4):
        cmd = ctl.step(q, 0.1 * k, sc.obstacles(0.1 * k))
        assert cmd.kernel_time_ms > 0.0
        assert cmd.compiled_time_ms + cmd.kernel_time_ms < cmd.solve_time_ms
        q = cmd.q_next
    clamp = ctl._guard.clamp
    fast = clamp._fn
    clock = ctl._kernel_clock

    def slowed(ref: object) -> object:
        time.sleep(0.005)
        return fast(ref)

    clamp._fn = timed(slowed, clock)
    cmd = ctl.step(q, 0.4, sc.obstacles(0.4))
    assert cmd.kernel_time_ms >= 5.0
    assert cmd.compiled_time_ms < 5.0
