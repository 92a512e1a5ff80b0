"""The rti backend's choice of QP solver: riccati by default where it builds, HPIPM without a
compiler and for riccati's failures, the same closed loop either way."""

from __future__ import annotations

import logging

import numpy as np
import pytest

import cnmpc
from cnmpc.errors import InputError
from cnmpc.ocp.transcription import transcribe
from cnmpc.scenarios import get_scenario
from cnmpc.solvers.ocpqp import OcpQpSettings, riccati_available
from cnmpc.solvers.rti import RtiBackend
from cnmpc.solvers.rti import qp as rti_qp

needs_compiler = pytest.mark.skipif(not riccati_available(), reason="needs a C compiler")


def _commands(sc, solver_options: dict, steps: int = 12) -> tuple[np.ndarray, object]:
    ctl = cnmpc.Controller(sc.problem, solver="rti", solver_options=solver_options)
    q, out = sc.q0, []
    for k in range(steps):
        t = k * sc.problem.Ts
        cmd = ctl.step(q, t, sc.obstacles(t) if sc.obstacles else None)
        assert cmd.ok
        out.append(cmd.v)
        q = cmd.q_next
    return np.array(out), ctl.backend


@needs_compiler
def test_riccati_is_the_default() -> None:
    be = RtiBackend(transcribe(get_scenario("fixed-pose").problem))
    assert be.qp_solver == "riccati"


@needs_compiler
@pytest.mark.parametrize("name", ["fixed-pose-obstacles", "panda-self-collision"])
def test_riccati_and_hpipm_solve_every_qp_of_a_closed_loop_alike(name: str) -> None:
    """Along riccati's closed loop, HPIPM (the backend's rescue, which reads the same arrays)
    solves each step's QP again: the same step and multipliers. Both stop at a stationarity
    residual of 1e-5 on gradients of 1e4, so they agree to ~1e-3 of the step. (Two closed
    loops drift apart instead: the screening's choice of rows amplifies such differences.)"""
    sc = get_scenario(name)
    ctl = cnmpc.Controller(sc.problem, solver="rti", solver_options=sc.solver_options)
    be, q, steps = ctl.backend, sc.q0, []
    assert be.qp_solver == "riccati"
    for k in range(12):
        t = k * sc.problem.Ts
        q = ctl.step(q, t, sc.obstacles(t) if sc.obstacles else None).q_next
        ric = {n: v.copy() for n, v in be._qp.outs.items()}
        be._rescue()
        hp = be._rescue.outs
        assert be._rescue.stats()["success"]
        step = np.abs(hp["x"]).max()
        steps.append(step)
        assert np.abs(ric["x"] - hp["x"]).max() <= 2e-3 * max(step, 1e-3)
        for lam in ("lam_x", "lam_a"):
            assert np.abs(ric[lam] - hp[lam]).max() <= 1e-3 * max(np.abs(hp[lam]).max(), 1.0)
    assert max(steps) > 0.1  # real steps


@needs_compiler
def test_a_failed_riccati_qp_is_solved_again_by_hpipm() -> None:
    """One interior-point iteration cannot converge: every QP goes to HPIPM, and the loop is
    HPIPM's own."""
    sc = get_scenario("fixed-pose-obstacles")
    rescued, be = _commands(sc, {"qp_solver": "riccati", "qp_options": {"iter_max": 1}})
    hp, _ = _commands(sc, {"qp_solver": "hpipm"})
    assert be.rescued == 12
    np.testing.assert_allclose(rescued, hp, rtol=0, atol=1e-12)


def test_without_a_compiler_rti_uses_hpipm(
    monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    monkeypatch.setattr(rti_qp, "riccati_unavailable", lambda: "no working 'gcc'")
    rti_qp._say_once.cache_clear()  # once per process: not if another test said it
    with caplog.at_level(logging.WARNING, logger="cnmpc"):
        be = RtiBackend(transcribe(get_scenario("fixed-pose").problem), {"codegen": False})
    assert be.qp_solver == "hpipm" and not be.compiled
    assert "rti uses CasADi's HPIPM: the riccati QP solver is unavailable (no working 'gcc')" in (
        caplog.text
    )


@needs_compiler
def test_riccati_options_are_checked() -> None:
    tr = transcribe(get_scenario("fixed-pose").problem)
    with pytest.raises(InputError, match=r"riccati QP options: unknown \['max_iter'\]"):
        RtiBackend(tr, {"qp_solver": "riccati", "qp_options": {"max_iter": 5}})
    with pytest.raises(InputError, match="riccati tol_comp must be a positive number, got 0"):
        RtiBackend(tr, {"qp_solver": "riccati", "qp_options": {"tol_comp": 0.0}})


@needs_compiler
def test_qp_options_set_the_riccati_tolerances_with_one_qp_a_step_or_more() -> None:
    """riccati keeps its own tolerances (1e-5) whether a step takes one QP or iterates;
    ``qp_options`` win."""
    tr = transcribe(get_scenario("fixed-pose").problem)

    def settings(opts: dict) -> OcpQpSettings:
        return RtiBackend(tr, {"codegen": False, "qp_solver": "riccati", **opts})._qp.settings

    one, many = settings({"max_iterations": 1}), settings({"max_iterations": 3})
    assert one == many == OcpQpSettings()
    assert (many.tol_stat, many.tol_comp) == (1e-5, 1e-5)
    told = settings({"max_iterations": 3, "qp_options": {"tol_stat": 1e-7}})
    assert (told.tol_stat, told.tol_comp) == (1e-7, 1e-5)
