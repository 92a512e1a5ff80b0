"""The ``rti`` backend's SQP iterations (``rti/sqp.py``): a full SQP reaches IPOPT's optimum,
the iteration and time budgets stop it, the merit function is the NLP's, options are checked."""

from __future__ import annotations

import dataclasses
import math

import casadi as cs
import numpy as np
import pytest

import cnmpc
from cnmpc.errors import InputError
from cnmpc.experiment import run_scenario
from cnmpc.ocp.transcription import Transcription, transcribe
from cnmpc.scenarios import get_scenario
from cnmpc.solvers import Guess, make_backend
from cnmpc.solvers.ocpqp import OcpQp, OcpQpSettings, riccati_available
from cnmpc.solvers.rti import RtiBackend
from cnmpc.solvers.rti.options import DEFAULT_DAMPING, DEFAULT_MAX_FIRST_STEP
from cnmpc.solvers.rti.sqp import DAMPING_DOWN, DAMPING_MAX, DAMPING_MIN, DAMPING_UP, Damping, Merit

#: Iterate even after a long first step (the cold starts here).
ALWAYS = {"max_first_step": math.inf}
#: The QP solvers' complementarity tolerance (1e-5 by default) leaves steps of ~1e-3 in
#: directions without curvature (Δv with Qa = 0); converging to 1e-6 needs a tighter QP.
TIGHT_QP = (
    {"qp_solver": "riccati", "qp_options": {"tol_comp": 1e-8, "tol_stat": 1e-8}}
    if riccati_available()
    else {"qp_solver": "hpipm", "qp_options": {"hpipm": {"res_m_max": 1e-8}}}
)


def _cold(name: str) -> tuple[Transcription, np.ndarray, np.ndarray, np.ndarray, Guess]:
    """Parameters, bounds and the cold-start guess (the robot held) of ``name``'s first step."""
    sc = get_scenario(name)
    tr = transcribe(sc.problem)
    pb = sc.problem
    p = np.zeros(tr.params.size)
    refs = None if pb.is_path else [pb.task.reference(0.1 * k) for k in range(1, tr.N + 1)]
    tr.pack_params(
        p, home=pb.robot.home, refs=refs, obstacles=sc.obstacles(0.0) if sc.obstacles else None
    )
    lbw, ubw = tr.bounds(sc.q0)
    return tr, p, lbw, ubw, Guess(tr.hold(sc.q0))


def _ipopt(tr: Transcription, p: np.ndarray, lbw: np.ndarray, ubw: np.ndarray, guess: Guess):
    # No bound relaxation: IPOPT would otherwise put the slacks at −1e-8 and, with their
    # exact-penalty weight, report a cost 1e-4 per stage below the true optimum.
    opts = {"print_level": 0, "sb": "yes", "tol": 1e-10, "bound_relax_factor": 0.0}
    sol = make_backend("ipopt", tr, opts).solve(p, lbw, ubw, guess)
    assert sol.success
    return sol


@pytest.mark.parametrize(
    ("name", "perturbation"),
    [
        ("fixed-pose", None),
        ("mobile-trajectory-constrained", None),
        # From the held robot the SQP and IPOPT go round the obstacles into different local
        # optima; near IPOPT's (the warm-start regime) the SQP must find it.
        ("fixed-pose-obstacles", 0.1),
    ],
)
def test_full_sqp_reaches_ipopts_optimum(name: str, perturbation: float | None) -> None:
    """Given iterations (and no time limit), one ``solve`` is a full SQP: it converges
    (step ≤ tol) to IPOPT's optimum: same w, same cost, and multipliers that satisfy the NLP's
    stationarity condition."""
    tr, p, lbw, ubw, guess = _cold(name)
    opt = _ipopt(tr, p, lbw, ubw, guess)
    if perturbation is not None:
        w0 = opt.w + perturbation * np.random.default_rng(0).standard_normal(tr.n_w)
        guess = Guess(np.clip(w0, lbw, ubw))
    opts = {"max_iterations": 200, "tol": 1e-6, "max_first_step": math.inf, **TIGHT_QP}
    rti = RtiBackend(tr, opts)
    res = rti.solve(p, lbw, ubw, guess)
    assert res.success and rti.last_sqp is not None and rti.last_sqp.converged
    assert 1 < res.iterations == rti.last_sqp.iterations < 200
    assert np.all(res.w >= lbw - 1e-9) and np.all(res.w <= ubw + 1e-9)
    assert np.abs(res.w - opt.w).max() < 1e-4
    f = cs.Function("f", [tr.w, tr.p], [tr.cost()])
    assert float(f(res.w, p)) == pytest.approx(float(f(opt.w, p)), rel=1e-7, abs=1e-8)
    grad = cs.Function(
        "grad", [tr.w, tr.p], [cs.gradient(tr.cost(), tr.w), cs.jacobian(tr.g, tr.w)]
    )
    gf, jg = (np.asarray(v.full()) for v in grad(res.w, p))
    kkt = gf.ravel() + jg.T @ res.lam_g + res.lam_w
    assert np.abs(kkt).max() < 1e-4 * max(1.0, np.abs(gf).max())


@pytest.mark.skipif(not riccati_available(), reason="riccati's own guessed solutions")
def test_the_full_sqps_qp_steps_keep_their_variable_bounds(monkeypatch) -> None:
    """Every QP of a full SQP near IPOPT's optimum ends within a thousandth of tol_ineq of
    its variable bounds. The step is clipped onto them, and a variable outside by e breaks
    its dynamics row by e once clipped: 8.6e-10 of that, weighed in the merit at that row's
    multiplier, stalled the line search of ``test_full_sqp_reaches_ipopts_optimum``
    (fixed-pose-obstacles) when the active set's solves left the bounds to tol_ineq."""
    tr, p, lbw, ubw, guess = _cold("fixed-pose-obstacles")
    opt = _ipopt(tr, p, lbw, ubw, guess)
    w0 = opt.w + 0.1 * np.random.default_rng(0).standard_normal(tr.n_w)
    outside: list[float] = []
    feedback = OcpQp.feedback

    def recorded(self: OcpQp, lbw: np.ndarray, ubw: np.ndarray) -> np.ndarray | None:
        w_next = feedback(self, lbw, ubw)
        x, lbx, ubx = self.outs["x"], self.ins["lbx"], self.ins["ubx"]
        outside.append(float(np.maximum(np.maximum(lbx - x, x - ubx), 0.0).max()))
        return w_next

    monkeypatch.setattr(OcpQp, "feedback", recorded)
    opts = {"max_iterations": 200, "tol": 1e-6, "max_first_step": math.inf, **TIGHT_QP}
    rti = RtiBackend(tr, opts)
    assert rti.solve(p, lbw, ubw, Guess(np.clip(w0, lbw, ubw))).success
    assert len(outside) > 10
    assert max(outside) <= 1e-3 * OcpQpSettings().tol_ineq


@pytest.mark.slow
def test_long_horizon_closed_loop_tracks_like_ipopt() -> None:
    """Issue 14: at Np = 40 on the constrained trajectory the default ``rti`` (damped SQP
    iterations after the first QP) tracks within 1.5× ipopt, with no collision and no failed
    step; one QP per step does not (1.57 m against 0.15 m)."""
    sc = get_scenario("mobile-trajectory-constrained")
    sc = dataclasses.replace(sc, problem=dataclasses.replace(sc.problem, horizon=40))
    steps = 230  # past the obstacles (t ≈ 15–22 s)
    rti = run_scenario(sc, "rti", steps).metrics
    ipopt = run_scenario(sc, "ipopt", steps).metrics
    assert rti["solver_failures"] == 0 and rti["collision_steps"] == 0
    err = rti["position_error_m"]["max_after_1s"]
    assert err <= 1.5 * ipopt["position_error_m"]["max_after_1s"]


@pytest.mark.slow
def test_long_horizon_goes_round_the_obstacle() -> None:
    """At Np = 40 a converged SQP settles in front of panda-pose-obstacles' obstacle, 417 mm
    from the target, as ipopt does; the default rti iterates only after first steps up to
    ``max_first_step`` and, as the real-time iteration, goes round it to the target."""
    sc = get_scenario("panda-pose-obstacles")
    sc = dataclasses.replace(sc, problem=dataclasses.replace(sc.problem, horizon=40))
    default = run_scenario(sc, "rti", None).metrics
    assert default["reached"] and default["collision_steps"] == 0
    assert default["solver_failures"] == 0
    settled = run_scenario(sc, "rti", None, solver_options=ALWAYS).metrics
    assert not settled["reached"] and settled["position_error_m"]["final"] > 0.3


def test_iteration_budget_is_respected() -> None:
    tr, p, lbw, ubw, guess = _cold("fixed-pose-obstacles")
    for k in (1, 2, 4):
        rti = RtiBackend(tr, {"max_iterations": k, "tol": 1e-12, "max_first_step": math.inf})
        res = rti.solve(p, lbw, ubw, guess)
        assert res.success and res.iterations == k
        if k > 1:
            assert rti.last_sqp.reason == "max_iterations"


def test_time_budget_stops_iterating() -> None:
    """A budget shorter than one iteration leaves the real-time iteration alone; a long one
    lets the SQP converge. Each iteration starts only if it is expected to end in time."""
    tr, p, lbw, ubw, guess = _cold("fixed-pose-obstacles")
    short = RtiBackend(tr, {"max_iterations": 50, "time_budget_ms": 1e-3, **ALWAYS})
    res = short.solve(p, lbw, ubw, guess)
    assert res.success and res.iterations == 1 and short.last_sqp.reason == "time_budget"
    long = RtiBackend(tr, {"max_iterations": 50, "tol": 1e-4, "time_budget_ms": 1e6, **ALWAYS})
    res = long.solve(p, lbw, ubw, guess)
    assert res.iterations > 1 and long.last_sqp.converged


def test_a_long_first_step_is_not_iterated() -> None:
    """From the held robot the first QP step is long (far from any local optimum): with
    ``max_first_step`` the step keeps the real-time iteration's one QP there."""
    tr, p, lbw, ubw, guess = _cold("fixed-pose-obstacles")
    rti = RtiBackend(tr, {"max_iterations": 5, "max_first_step": 0.5})
    res = rti.solve(p, lbw, ubw, guess)
    assert res.iterations == 1 and rti.last_sqp.reason == "far"
    assert rti.last_sqp.step_norm == pytest.approx(np.abs(res.w - guess.w).max())
    assert rti.last_sqp.step_norm > rti.options.max_first_step


def test_default_iterations_grow_with_the_horizon() -> None:
    """One QP a step up to Np = 20 (the paper's RTI, undamped); beyond, up to 8, damped."""
    pb = get_scenario("mobile-trajectory-constrained").problem
    short = RtiBackend(transcribe(pb))
    assert pb.horizon == 10 and short.max_iterations == 1 and short._merit is None
    assert short._damping.value == 0.0
    assert RtiBackend(transcribe(dataclasses.replace(pb, horizon=20))).max_iterations == 1
    long = RtiBackend(transcribe(dataclasses.replace(pb, horizon=21)))
    assert long.max_iterations == 8 and long._damping.value == DEFAULT_DAMPING > 0
    assert long.options.max_first_step == DEFAULT_MAX_FIRST_STEP == 1.0
    assert RtiBackend(transcribe(pb), {"max_iterations": 2}).max_iterations == 2


def test_damping_adapts_within_its_range() -> None:
    d = Damping(0.1)
    d.after_step(full=False)
    assert d.value == pytest.approx(0.1 * DAMPING_UP)
    d.after_step(full=True)
    assert d.value == pytest.approx(0.1 * DAMPING_UP * DAMPING_DOWN)
    for _ in range(100):
        d.after_step(full=False)
    assert d.value == DAMPING_MAX
    for _ in range(100):
        d.after_step(full=True)
    assert d.value == DAMPING_MIN
    d.reset()
    assert d.value == 0.1
    off = Damping(0.0)
    off.after_step(full=False)
    assert off.value == 0.0


def test_damping_is_added_to_the_hessians_diagonal() -> None:
    """The prepared QP's Hessian is the Gauss–Newton one plus μ on its diagonal, nothing
    else; a cold guess (no multipliers) starts μ again from its initial value."""
    tr, p, _, _, guess = _cold("fixed-pose-obstacles")
    plain = RtiBackend(tr, {"max_iterations": 1})
    damped = RtiBackend(tr, {"max_iterations": 3, "damping": 0.7})
    plain.prepare(p, guess)
    damped.prepare(p, guess)
    h0, h1 = plain._qp.ins["h"], damped._qp.ins["h"]
    rows, cols = plain._sp_h.get_triplet()
    on = np.asarray(rows) == np.asarray(cols)
    assert on.sum() == tr.n_w
    np.testing.assert_allclose(h1[on] - h0[on], 0.7, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(h1[~on], h0[~on])
    damped._damping.value = 5.0
    damped.prepare(p, guess)  # cold: back to 0.7
    np.testing.assert_allclose(h1[on] - h0[on], 0.7, rtol=0, atol=1e-12)
    damped._damping.value = 5.0
    damped.prepare(p, Guess(guess.w, np.zeros(tr.n_w), np.zeros(tr.n_g)))  # warm: kept
    np.testing.assert_allclose(damped._qp.ins["h"][on] - h0[on], 5.0, rtol=0, atol=1e-12)


def test_damping_keeps_the_optimum() -> None:
    """μ changes the path, not where it ends: damped or not, the full SQP ends at the same w."""
    tr, p, lbw, ubw, guess = _cold("mobile-trajectory-constrained")
    opts = {"max_iterations": 200, "tol": 1e-6, "max_first_step": math.inf, **TIGHT_QP}
    ends = []
    for damping in (0.0, 0.1, 10.0):
        rti = RtiBackend(tr, {**opts, "damping": damping})
        res = rti.solve(p, lbw, ubw, guess)
        assert res.success and rti.last_sqp.converged
        ends.append(res.w)
    assert np.abs(ends[1] - ends[0]).max() < 1e-5
    assert np.abs(ends[2] - ends[0]).max() < 1e-5


def test_a_first_step_within_tol_is_the_whole_step() -> None:
    """Converged after one QP: no second QP only to find the step small."""
    tr, p, lbw, ubw, guess = _cold("fixed-pose")
    rti = RtiBackend(tr, {"max_iterations": 5, "tol": 1e6})
    res = rti.solve(p, lbw, ubw, guess)
    assert res.iterations == 1 and rti.last_sqp.converged and rti.last_sqp.reason == "converged"


def test_controller_passes_its_time_budget() -> None:
    pb = get_scenario("fixed-pose").problem
    ctl = cnmpc.Controller(pb, solver="rti", max_solve_time=50.0)
    assert ctl.backend.options.time_budget_ms == pytest.approx(40.0)  # 0.8 of the budget
    own = cnmpc.Controller(
        pb, solver="rti", solver_options={"time_budget_ms": 5.0}, max_solve_time=50.0
    )
    assert own.backend.options.time_budget_ms == 5.0
    assert cnmpc.Controller(pb, solver="rti").backend.options.time_budget_ms is None


def test_merit_is_cost_plus_weighted_violation() -> None:
    """φ = f + Σ νᵢ vᵢ against the NLP evaluated directly; weights follow |λ| as documented."""
    tr, p, _, _, guess = _cold("fixed-pose-obstacles")
    w = guess.w + 0.1 * np.random.default_rng(1).standard_normal(tr.n_w)
    merit = Merit(tr)
    f, v = merit.evaluate(w, p)
    ref = cs.Function("fg", [tr.w, tr.p], [tr.cost(), tr.g])
    f_ref, g = (np.asarray(x.full()).ravel() for x in ref(w, p))
    v_ref = np.maximum(tr.lbg - g, 0) + np.maximum(g - tr.ubg, 0)
    assert f == pytest.approx(f_ref[0], rel=1e-12)
    np.testing.assert_allclose(v, v_ref, rtol=1e-12, atol=1e-12)
    assert v.max() > 0  # the perturbed point violates the dynamics
    lam = np.random.default_rng(2).standard_normal(tr.n_g)
    merit.update_weights(lam)
    np.testing.assert_allclose(merit.weights, np.abs(lam))
    merit.update_weights(np.zeros(tr.n_g))
    np.testing.assert_allclose(merit.weights, 0.5 * np.abs(lam))
    assert merit.penalty(v) == pytest.approx(0.5 * np.abs(lam) @ v_ref)


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"max_iterations": 0}, "max_iterations must be an integer ≥ 1"),
        ({"max_iterations": 2.5}, "max_iterations must be an integer ≥ 1"),
        ({"max_iterations": True}, "max_iterations must be an integer ≥ 1"),
        ({"tol": 0.0}, "tol must be a finite number > 0"),
        ({"tol": float("nan")}, "tol must be a finite number > 0"),
        ({"time_budget_ms": -1.0}, "time_budget_ms must be a finite number > 0"),
        ({"time_budget_ms": float("inf")}, "time_budget_ms must be a finite number > 0"),
        ({"time_budget_ms": "1"}, "time_budget_ms must be a finite number > 0"),
        ({"max_first_step": 0.0}, "max_first_step must be a number > 0"),
        ({"max_first_step": True}, "max_first_step must be a number > 0"),
        ({"damping": -0.1}, "damping must be a finite number ≥ 0"),
        ({"damping": float("inf")}, "damping must be a finite number ≥ 0"),
        ({"damping": "0.1"}, "damping must be a finite number ≥ 0"),
    ],
)
def test_bad_iteration_options_name_what_is_allowed(options: dict, match: str) -> None:
    tr = transcribe(get_scenario("fixed-pose").problem)
    with pytest.raises(InputError, match=match):
        make_backend("rti", tr, options)
