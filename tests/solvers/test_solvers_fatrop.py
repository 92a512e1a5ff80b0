"""fatrop against IPOPT: the same optimum, multipliers and closed-loop commands.

Tolerances: fatrop stops at an unscaled KKT error of 1e-6, IPOPT (the reference) at 1e-10. A
primal error is about the KKT error over the smallest curvature, which is the posture weight
(Qq = 0.01, curvature 0.02) along the redundant arm's null space: 1e-6 / 0.02 = 5e-5, hence
``atol=1e-4`` on w (measured: 2e-5 on fixed-pose). The cost is flat to first order there, so
it agrees to ~1e-9 relative; multipliers to 1e-3 of their largest.
"""

from __future__ import annotations

import numpy as np
import pytest

from cnmpc.control import Controller
from cnmpc.errors import InputError
from cnmpc.ocp.transcription import Transcription
from cnmpc.scenarios import get_scenario
from cnmpc.solvers import available_backends, make_backend
from cnmpc.solvers.base import Guess, SolveResult
from cnmpc.solvers.fatrop import FatropBackend
from cnmpc.solvers.ipopt import IpoptBackend

#: IPOPT as the reference: tight, and with a monotone barrier like fatrop's, so that both
#: follow the same central path into the same local minimum (the adaptive barrier may not).
REFERENCE = {"tol": 1e-10, "mu_strategy": "monotone", "sb": "yes"}


def _cost(tr: Transcription, w: np.ndarray, p: np.ndarray) -> float:
    import casadi as cs

    return float(cs.Function("f", [tr.w, tr.p], [tr.cost()])(w, p))


@pytest.mark.parametrize("name", ["fixed-pose", "fixed-pose-obstacles", "mobile-path-constrained"])
def test_same_optimum_as_ipopt(name: str, first_step) -> None:
    tr, p, lbw, ubw, w0 = first_step(name)
    guess = Guess(w0)
    ref = IpoptBackend(tr, REFERENCE).solve(p, lbw, ubw, guess)
    res = FatropBackend(tr).solve(p, lbw, ubw, guess)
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


def test_closed_loop_commands_match_ipopt() -> None:
    sc = get_scenario("fixed-pose-obstacles")
    ref = Controller(sc.problem, solver="ipopt", solver_options=REFERENCE)
    fat = Controller(sc.problem, solver="fatrop")
    q = sc.q0.copy()
    for k in range(20):
        obs = sc.obstacles(0.1 * k)
        a, b = ref.step(q, 0.1 * k, obs), fat.step(q, 0.1 * k, obs)
        assert a.status.value == b.status.value == "solved", (k, a.solver_status, b.solver_status)
        np.testing.assert_allclose(b.v, a.v, atol=1e-4, err_msg=f"step {k}")
        q = q + 0.1 * a.v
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
