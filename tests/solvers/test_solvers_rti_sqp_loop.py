"""The SQP iterations in C (``solvers/rti/sqp_loop.py``), chained by the usual step's call
after its first QP, command what the Python path's iterations (``rti/sqp.py``) command: the
same QPs a step, the same reasons to stop, the same damping carried on, and commands within
1e-9 (the merit's sums run in another order than NumPy's)."""

from __future__ import annotations

import dataclasses
import math
from collections import Counter

import numpy as np
import pytest

from cnmpc.control import Command
from cnmpc.control import usual_step as usual_module
from cnmpc.control.controller import Controller
from cnmpc.control.usual_step import Stop
from cnmpc.experiment import run_scenario
from cnmpc.scenarios import get_scenario
from cnmpc.solvers.codegen import CODEGEN_ENV
from cnmpc.solvers.rti import sqp_loop
from cnmpc.solvers.rti.sqp_loop import REASONS

pytestmark = pytest.mark.skipif(
    sqp_loop.library() is None
    or usual_module.library() is None
    or usual_module.casadi_buffer_entry() is None,
    reason="needs a C compiler and CasADi's buffer entry points",
)

FIELDS = ("v", "q_next", "q_pred", "v_pred", "platform_velocity")


def _loop(
    off: bool, steps: int, horizon: int = 40, solver_options: dict | None = None
) -> tuple[list[Command], Counter[Stop], Controller]:
    """A closed loop at ``horizon`` (no step budget: the iterations stop by ``tol`` and
    ``max_iterations`` alone, unless ``solver_options`` say otherwise), with the C call or
    (``off``) the Python path; its commands, the call's stops and the controller."""
    commands: list[Command] = []
    sc = get_scenario("mobile-trajectory-constrained")
    sc = dataclasses.replace(sc, problem=dataclasses.replace(sc.problem, horizon=horizon))
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(CODEGEN_ENV, "1")
        if off:
            mp.setattr(sqp_loop, "library", lambda: None)
        res = run_scenario(sc, "rti", steps, max_solve_time=math.inf,
                           solver_options=solver_options,
                           on_step=lambda k, cmd: commands.append(cmd))  # fmt: skip
    return commands, res.controller.usual_stops, res.controller


def _close(a: list[Command], b: list[Command]) -> None:
    assert len(a) == len(b)
    for k, (x, y) in enumerate(zip(a, b, strict=True)):
        assert (x.status, x.solver_status, x.iterations) == (
            y.status,
            y.solver_status,
            y.iterations,
        ), k
        for field in FIELDS:
            np.testing.assert_allclose(getattr(x, field), getattr(y, field), rtol=0, atol=1e-9)


def test_the_iterations_in_c_command_what_pythons_do():
    """Np = 40 on mobile-trajectory-constrained (screened obstacle rows, the damping on): the
    call iterates on most steps, and the commands, the QPs per step, the reasons and the
    state the next step starts from are the Python path's."""
    fast, stops, ctl = _loop(False, 40)
    slow, none, ref = _loop(True, 40)
    assert ctl._usual is not None and ctl._usual.sqp is not None
    assert ref._usual is None and not none
    assert stops[Stop.DONE] == stops.total() >= 35
    iterated = [c for c in fast if c.iterations >= 2]
    assert len(iterated) >= 20  # a real loop of iterations, not one QP a step
    assert {c.solver_status for c in fast[1:]} <= {f"sqp_{r}" for r in REASONS}
    _close(fast, slow)
    assert ctl.backend.last_sqp == ref.backend.last_sqp
    for attr in ("w", "lam_w", "lam_g"):
        np.testing.assert_allclose(getattr(ctl._guess, attr), getattr(ref._guess, attr), atol=1e-9)


def test_a_line_search_and_a_step_cap_stop_as_in_python():
    """Two QPs at most and no early exit (``tol`` tiny): every step runs its line search to
    the cap or its end, the merit's weights and the damping's adaptation included."""
    opts = {"max_iterations": 3, "tol": 1e-12}
    fast, stops, ctl = _loop(False, 25, solver_options=opts)
    slow, _, ref = _loop(True, 25, solver_options=opts)
    assert stops[Stop.DONE] == stops.total()
    reasons = {c.solver_status for c in fast[1:]}
    assert "sqp_max_iterations" in reasons
    _close(fast, slow)
    assert ctl.backend.start_damping(cold=False) == ref.backend.start_damping(cold=False)


def test_a_time_budget_ends_the_iterations_as_in_python():
    """A budget every step has spent after its first QP: one QP a step, ``time_budget``."""
    opts = {"time_budget_ms": 1e-6}
    fast, stops, _ = _loop(False, 15, solver_options=opts)
    slow, _, _ = _loop(True, 15, solver_options=opts)
    assert stops[Stop.DONE] == stops.total()
    assert {c.solver_status for c in fast[1:]} <= {"sqp_time_budget", "sqp_converged"}
    assert "sqp_time_budget" in {c.solver_status for c in fast}
    _close(fast, slow)


def test_a_failed_qp_is_solved_again_in_python():
    """With one interior-point iteration allowed, riccati's QPs fail: the call leaves them to
    the Python path (:attr:`Stop.SQP_REDO`), which HPIPM rescues and iterates from, as it
    does without the call."""
    opts = {"qp_options": {"iter_max": 1}}
    fast, stops, ctl = _loop(False, 15, solver_options=opts)
    slow, _, ref = _loop(True, 15, solver_options=opts)
    assert Stop.SQP_REDO in stops
    assert ctl.backend.rescued == ref.backend.rescued > 0
    _close(fast, slow)


def test_the_python_path_stands_in_without_the_compiled_loop():
    """Without the loop's library the controller iterates in Python (no usual step call)."""
    sc = get_scenario("mobile-path")
    long = dataclasses.replace(sc.problem, horizon=40)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(sqp_loop, "library", lambda: None)
        assert Controller(long, solver="rti")._usual is None
    ctl = Controller(long, solver="rti")
    assert ctl.backend.max_iterations > 1 and ctl._usual.sqp is not None


def test_an_iterating_step_needs_the_loop():
    """An iterating backend's parts without the loop's library: refused, not one QP a step."""
    pb = dataclasses.replace(get_scenario("fixed-pose").problem, horizon=40)
    ctl = Controller(pb, solver="rti")
    parts = ctl.backend.usual_parts(ctl._bounds.entry.output)
    assert parts.sqp is not None
    with pytest.raises(ValueError, match="needs the compiled SQP loop"):
        usual_module.UsualStep(usual_module.library(), usual_module.casadi_buffer_entry(),
                               parts, ctl.transcription, ctl._shifts[1], ctl._p, ctl._bounds,
                               ctl._guard.clamp, None)  # fmt: skip
