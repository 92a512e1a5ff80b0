"""The usual step in one C call (``control/usual_step.py``) commands what the controller's
Python path commands, bit for bit, and leaves the same state behind; where it stops (the QP
fails, the linearisation fails, the guard refuses, the slots chosen along the new plan
change), the Python path goes on as it would have; it is off where a step's QPs are not
riccati's on the Gauss–Newton Hessian."""

from __future__ import annotations

import ctypes
import ctypes.util
import dataclasses

import numpy as np
import pytest

from cnmpc.bench.cloud import with_cloud
from cnmpc.control import Command, StepStatus
from cnmpc.control import controller as controller_module
from cnmpc.control import usual_step as usual_module
from cnmpc.control.controller import Controller
from cnmpc.control.usual_step import Stop
from cnmpc.experiment import run_scenario
from cnmpc.ocp.obstacles import Obstacles
from cnmpc.scenarios import get_scenario
from cnmpc.solvers.codegen import CODEGEN_ENV
from cnmpc.solvers.rti.buffers import Evaluator
from cnmpc.tasks import Trajectory

pytestmark = pytest.mark.skipif(
    usual_module.library() is None or usual_module.casadi_buffer_entry() is None,
    reason="needs a C compiler and CasADi's buffer entry points",
)

FIELDS = ("v", "q_next", "q_pred", "v_pred", "platform_velocity")


def _loop(name, off=False, steps=None, solver_options=None, codegen=False, cloud=0, pairs=0):
    """A closed loop's commands, the stops the C call took and the controller; with generated
    code (the guard's first check needs the compiled kinematics) or interpreted; with
    ``pairs`` slots for the sphere pairs instead of the scenario's."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(CODEGEN_ENV, "1" if codegen else "0")
        if off:  # as without a compiler for it: the Python path throughout
            mp.setattr(usual_module, "library", lambda: None)
        commands: list[Command] = []
        sc = get_scenario(name)
        if pairs:
            pb = sc.problem
            settings = dataclasses.replace(pb.obstacles, self_slots=pairs)
            sc = dataclasses.replace(sc, problem=dataclasses.replace(pb, obstacles=settings))
        res = run_scenario(
            with_cloud(sc, cloud) if cloud else sc,
            "rti",
            steps,
            solver_options=solver_options,
            on_step=lambda k, cmd: commands.append(cmd),
        )
    return commands, res.controller.usual_stops, res.controller


def _same(a: list[Command], b: list[Command]) -> None:
    assert len(a) == len(b)
    for k, (x, y) in enumerate(zip(a, b, strict=True)):
        assert x.status == y.status and x.solver_status == y.solver_status, k
        assert x.theta == y.theta and x.v_theta == y.v_theta, k
        for field in FIELDS:
            u, w = getattr(x, field), getattr(y, field)
            if u is None:
                assert w is None, (k, field)
            else:
                assert np.array_equal(u, w), (k, field, np.abs(u - w).max())


@pytest.mark.parametrize(
    ("name", "codegen"),
    [
        ("fixed-pose", False),
        ("mobile-trajectory", False),
        ("mobile-path", False),
        ("fixed-pose-obstacles", True),
        ("mobile-trajectory-constrained", True),
        ("mobile-panda-trajectory", True),  # a moving point, its velocity packed too
    ],
)
def test_the_usual_step_commands_the_python_paths_bits(name, codegen):
    """A pose, a spline trajectory, a path and its θ (the linearisation interpreted), and
    obstacle points the guard checks (generated code): every command's bits, the parameters
    the call packed, and the state the next step starts from."""
    fast, stops, ctl = _loop(name, steps=60, codegen=codegen)
    slow, none, ref = _loop(name, off=True, steps=60, codegen=codegen)
    assert ctl._usual is not None and ref._usual is None and not none
    assert ctl._usual.packs
    assert stops[Stop.DONE] >= 50  # the C call made nearly every step
    _same(fast, slow)
    assert np.array_equal(ctl._p, ref._p)
    for attr in ("w", "lam_w", "lam_g"):
        assert np.array_equal(getattr(ctl._guess, attr), getattr(ref._guess, attr)), attr
    assert np.array_equal(ctl._plan, ref._plan)
    assert ctl._guard.track_margin == ref._guard.track_margin and ctl._theta == ref._theta
    assert np.array_equal(ctl._guard.expected[1], ref._guard.expected[1])


def test_the_warm_start_a_step_keeps_is_not_overwritten_by_the_next_call(monkeypatch):
    """A finished call's result goes into one of two sets that the warm start keeps without a
    copy: the next call writes the other one, so the guess a step kept is the same after the
    next step ran, whatever that step's stop (guarded steps included), and guesses of
    consecutive finished steps never share memory."""
    real, kept, changed = Controller.step, [], []

    def step(self, *args, **kwargs):
        cmd = real(self, *args, **kwargs)
        if kept:
            guess, copies = kept[-1]
            for a, b in zip((guess.w, guess.lam_w, guess.lam_g), copies, strict=True):
                assert np.array_equal(a, b)  # the set it holds was left alone
            if guess is not self._guess and guess.lam_g is not None:
                changed.append(np.shares_memory(guess.w, self._guess.w))
        g = self._guess
        kept.append((g, tuple(np.copy(a) for a in (g.w, g.lam_w, g.lam_g))))
        return cmd

    monkeypatch.setattr(Controller, "step", step)
    _, stops, ctl = _loop("fixed-pose-obstacles", codegen=True)
    assert Stop.DONE in stops and Stop.PYTHON_FINISHES in stops
    assert len(changed) > 50 and not any(changed)
    with pytest.raises(RuntimeError, match="did not finish"):
        ctl._usual._done = False
        ctl._usual.take_guess()


def test_a_guarded_step_goes_on_in_python():
    """fixed-pose-obstacles has a step whose command the guard scales: the C call stops with
    the QP's step and the guard's search runs in Python, with the same result."""
    fast, stops, _ = _loop("fixed-pose-obstacles", codegen=True)
    slow, _, _ = _loop("fixed-pose-obstacles", off=True, codegen=True)
    assert Stop.PYTHON_FINISHES in stops
    assert any(c.status is StepStatus.GUARDED for c in fast)
    _same(fast, slow)


def test_a_failed_qp_is_rescued_as_in_python():
    """With one interior-point iteration allowed, the loop's first QPs fail: the C call stops
    there and HPIPM's rescue, or the fallback, follows as on the Python path."""
    opts = {"qp_options": {"iter_max": 1}}
    fast, stops, ctl = _loop("fixed-pose", steps=25, solver_options=opts)
    slow, _, ref = _loop("fixed-pose", off=True, steps=25, solver_options=opts)
    assert Stop.QP_FAILED in stops and Stop.DONE in stops
    assert ctl.backend.rescued == ref.backend.rescued > 0
    _same(fast, slow)


def test_a_failed_linearisation_falls_back_as_in_python(monkeypatch):
    """From step 5 on the linearisation reports a failure, in C (CasADi's return code
    replaced) and in Python (the evaluator's): both fall back on the plan, then stop,
    with the same commands."""
    libc = ctypes.CDLL(ctypes.util.find_library("c"))
    nonzero = ctypes.cast(libc.abs, ctypes.c_void_p).value  # abs(buffer address) != 0

    def failing(off: bool) -> list[Command]:
        sc = get_scenario("fixed-pose")
        with pytest.MonkeyPatch.context() as mp:
            if off:
                mp.setattr(usual_module, "library", lambda: None)
            ctl = Controller(sc.problem, solver="rti")
        q, t, out = sc.q0, 0.0, []
        ctl.warm_up(q, t)
        for k in range(10):
            if k == 5 and ctl._usual is not None:  # CasADi's ret() -> nonzero
                ctl._usual._call.lin_ret = nonzero
            if k == 5:
                lin, real = ctl.backend._lin, Evaluator.__call__

                def fails(self, lin=lin, real=real):
                    return 1 if self is lin else real(self)

                monkeypatch.setattr(Evaluator, "__call__", fails)
            cmd = ctl.step(q, t)
            out.append(cmd)
            q, t = cmd.q_next, t + sc.problem.Ts
        monkeypatch.undo()
        return out

    fast, slow = failing(False), failing(True)
    assert [c.status for c in fast[5:]][:2] == [StepStatus.FALLBACK] * 2
    _same(fast, slow)


@pytest.mark.parametrize(
    ("name", "pairs", "stop", "resolves"),
    [
        ("panda-self-collision", 0, Stop.PYTHON_FINISHES, 0),  # guarded steps
        ("panda-table", 0, Stop.PYTHON_FINISHES, 0),  # a table's spheres per primitive too
        ("panda-pose-obstacles", 0, Stop.QP_FAILED, 0),  # HPIPM's rescue, checked in Python
        ("panda-self-collision", 1, Stop.DONE, 3),  # one pair slot: it often changes
    ],
)
def test_slots_chosen_in_the_call_are_pythons_with_the_same_bits(name, pairs, stop, resolves):
    """The sphere pairs (and spheres per primitive) chosen by the call along the shifted
    plan and checked along its QP's: the same commands as Python's choice, with and without
    the call, the steps whose slots change solved again in the call."""
    fast, stops, ctl = _loop(name, steps=40, codegen=True, pairs=pairs)
    slow, none, ref = _loop(name, off=True, steps=40, codegen=True, pairs=pairs)
    assert ctl._usual is not None and ctl._usual.packs and not none
    assert stops[Stop.DONE] >= 30 and stop in stops
    assert ctl.usual_resolves >= resolves and Stop.SLOTS_MISSED not in stops
    _same(fast, slow)
    assert np.array_equal(ctl._guess.lam_g, ref._guess.lam_g)
    assert np.array_equal(ctl._p, ref._p)


@pytest.mark.parametrize(
    ("name", "cloud", "stop", "resolves"),
    [
        ("mobile-trajectory-constrained", 100, Stop.DONE, 0),
        ("mobile-trajectory-cost", 100, Stop.DONE, 0),  # new slots kept 2·d_min clear
        ("mobile-path-constrained", 16, Stop.DONE, 0),  # its θ
        ("mobile-panda-trajectory", 20, Stop.DONE, 0),  # moving points: their velocities too
        # solved again nearly every step, then the guard's search in Python
        ("fixed-pose-obstacles", 400, Stop.PYTHON_FINISHES, 25),
        ("panda-pose-obstacles", 100, Stop.DONE, 0),  # the sphere pairs chosen again with them
    ],
)
def test_a_clouds_slots_chosen_in_the_call_are_pythons_with_the_same_bits(
    name, cloud, stop, resolves
):
    """More points than slots, static and moving: the call chooses each test point's nearest
    along the shifted plan and again along its QP's, and solves the step again where they
    changed and the plan does not keep clear of the new ones; the same commands, parameters
    and state as Python's choice."""
    fast, stops, ctl = _loop(name, steps=40, codegen=True, cloud=cloud)
    slow, none, ref = _loop(name, off=True, steps=40, codegen=True, cloud=cloud)
    assert ctl._usual is not None and ctl._usual.packs and ctl._usual.chooses_points
    assert not none and stops[stop] >= 25 and Stop.SLOTS_MISSED not in stops
    assert ctl.usual_resolves >= resolves
    _same(fast, slow)
    assert np.array_equal(ctl._p, ref._p)
    for attr in ("w", "lam_w", "lam_g"):
        assert np.array_equal(getattr(ctl._guess, attr), getattr(ref._guess, attr)), attr


def test_a_second_solve_past_its_deadline_is_left_to_python(monkeypatch):
    """Where a second solve would start past the step's deadline for one (half of
    ``max_solve_time``), the call stops with its first QP's step and the Python path decides,
    as without the call: here, given no deadline, it solves again."""
    real = usual_module.UsualStep.__call__

    def late(self, *args, **kwargs):
        kwargs["resolve_until"] = -np.inf
        return real(self, *args, **kwargs)

    monkeypatch.setattr(usual_module.UsualStep, "__call__", late)
    fast, stops, ctl = _loop("fixed-pose-obstacles", steps=20, codegen=True, cloud=400)
    monkeypatch.undo()
    slow, _, _ = _loop("fixed-pose-obstacles", off=True, steps=20, codegen=True, cloud=400)
    assert stops[Stop.SLOTS_MISSED] >= 10 and ctl.usual_resolves == 0
    _same(fast, slow)


def _second_linearisation_fails(off: bool) -> tuple[list[Command], Controller]:
    """fixed-pose-obstacles with 400 cloud points stepped by hand, where every step's second
    linearisation reports a failure: in the call (CasADi's return code replaced by a
    callback) and on the Python path (the evaluator's)."""
    sc = with_cloud(get_scenario("fixed-pose-obstacles"), 400)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(CODEGEN_ENV, "1")
        if off:
            mp.setattr(usual_module, "library", lambda: None)
        ctl = Controller(sc.problem, solver="rti")
    calls = [0]
    ret_type = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p)
    casadi_ret = ret_type(usual_module.casadi_buffer_entry()[1])

    @ret_type
    def ret(buffer: int) -> int:
        calls[0] += 1
        return 1 if calls[0] == 2 else casadi_ret(buffer)

    lin, evaluate = ctl.backend._lin, Evaluator.__call__

    def fails(self, lin=lin, evaluate=evaluate):
        if self is not lin:
            return evaluate(self)
        calls[0] += 1
        return 1 if calls[0] == 2 else evaluate(self)

    q, t, out = sc.q0, 0.0, []
    ctl.warm_up(q, t, sc.obstacles(t))
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(Evaluator, "__call__", fails)  # the steps on the Python path
        if not off:
            ctl._usual._call.lin_ret = ctypes.cast(ret, ctypes.c_void_p).value
        for _ in range(15):
            calls[0] = 0
            cmd = ctl.step(q, t, sc.obstacles(t))
            out.append(cmd)
            q, t = cmd.q_next, t + sc.problem.Ts
    return out, ctl


def test_a_failed_second_solve_keeps_the_first_as_in_python():
    """The second solve's linearisation fails: the step goes on with its first QP's result
    (:attr:`Stop.RESOLVE_FAILED`), with the same commands as the Python path's."""
    (fast, ctl), (slow, _) = _second_linearisation_fails(False), _second_linearisation_fails(True)
    stops = ctl.usual_stops
    assert stops[Stop.RESOLVE_FAILED] >= 5 and ctl.usual_resolves == stops[Stop.RESOLVE_FAILED]
    assert all(c.ok for c in fast)
    _same(fast, slow)


def test_a_failed_point_choice_is_an_error_not_a_command():
    """Where the call cannot choose a cloud's slots (its kinematics or its memory failed), the
    step raises, as the Python path's kinematics would, instead of solving with stale slots."""
    sc = with_cloud(get_scenario("mobile-trajectory-constrained"), 20)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(CODEGEN_ENV, "1")
        ctl = Controller(sc.problem, solver="rti")
    assert ctl._usual is not None and ctl._usual.chooses_points
    q, t = sc.q0, 0.0
    ctl.warm_up(q, t, sc.obstacles(t))
    cmd = ctl.step(q, t, sc.obstacles(t))
    libc = ctypes.CDLL(ctypes.util.find_library("c"))
    ctl._usual._call.point_pack = ctypes.cast(libc.abs, ctypes.c_void_p).value  # -> nonzero
    t += sc.problem.Ts
    with pytest.raises(RuntimeError, match="choosing the obstacle slots along the plan failed"):
        ctl.step(cmd.q_next, t, sc.obstacles(t))


def test_it_is_off_where_a_step_is_not_riccati_qps():
    """The NLP backends and the exact Hessian: the Python path; SQP iterations (Np = 40's
    default) run in the call (tests/solvers/test_solvers_rti_sqp_loop.py)."""
    sc = get_scenario("mobile-path")
    long = Controller(dataclasses.replace(sc.problem, horizon=40), solver="rti")
    assert long.backend.max_iterations > 1 and long._usual.sqp is not None
    assert Controller(sc.problem, solver="rti")._usual.sqp is None
    assert Controller(sc.problem, solver="ipopt")._usual is None
    exact = Controller(sc.problem, solver="rti", solver_options={"hessian": "exact"})
    assert exact._usual is None


def test_the_guard_is_refused_where_it_was_not_built():
    ctl = Controller(get_scenario("fixed-pose").problem, solver="rti")
    q = get_scenario("fixed-pose").q0
    with pytest.raises(ValueError, match="without the guard"):
        ctl._usual(q, np.zeros(len(q)), ctl.transcription.hold(q), 0.0, check_guard=True)


def _manual_loop(off: bool, every: int, **controller_options) -> list[Command]:
    """fixed-pose-obstacles stepped by hand (the kinematic ramp), with another velocity sent
    than the command on every ``every``-th step, as a real-time loop that sent a safe one."""
    sc = get_scenario("fixed-pose-obstacles")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(CODEGEN_ENV, "1")
        if off:
            mp.setattr(usual_module, "library", lambda: None)
        ctl = Controller(sc.problem, solver="rti", **controller_options)
    assert (ctl._usual is None) is off
    q, t, v_sent, out = sc.q0.copy(), 0.0, None, []
    ctl.warm_up(q, t, sc.obstacles(t))
    for k in range(30):
        cmd = ctl.step(q, t, sc.obstacles(t), v_sent=v_sent)
        out.append(cmd)
        v_sent = 0.5 * cmd.v if k % every == every - 1 else None
        q, t = cmd.q_next, t + sc.problem.Ts
    return out


def test_a_velocity_sent_instead_of_the_command_is_planned_from_as_in_python():
    _same(_manual_loop(False, 3), _manual_loop(True, 3))


def test_a_late_step_falls_back_as_in_python():
    """A budget no step meets: each solved step is discarded for the plan's next velocity,
    then the stop, whichever path solved it."""
    fast = _manual_loop(False, 1000, max_solve_time=1e-6)
    assert {c.status for c in fast[1:]} <= {StepStatus.FALLBACK, StepStatus.STOPPING}
    _same(fast, _manual_loop(True, 1000, max_solve_time=1e-6))


def _changing_points(off: bool) -> tuple[list[Command], np.ndarray]:
    """fixed-pose-obstacles stepped by hand with its points changing in number (6 slots):
    two, five moving, none, one, eight (more than the slots: chosen along the plan), then two
    again; the commands and the last parameters."""
    sc = get_scenario("fixed-pose-obstacles")
    base = sc.obstacles(0.0).points
    far = base + np.array([0.0, 0.0, 0.4])
    moving = Obstacles(np.vstack([base, far, far[:1] + 0.1]), np.full((5, 3), 0.01))
    eight = Obstacles(np.vstack([base, far, far + 0.1, far + 0.2]))
    scenes = [Obstacles(base), moving, None, Obstacles(far[:1]), eight, Obstacles(base)]
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(CODEGEN_ENV, "1")
        if off:
            mp.setattr(usual_module, "library", lambda: None)
        ctl = Controller(sc.problem, solver="rti")
    assert (ctl._usual is None) is off
    q, t, out = sc.q0.copy(), 0.0, []
    ctl.warm_up(q, t, scenes[0])
    for k in range(30):
        cmd = ctl.step(q, t, scenes[(k // 5) % len(scenes)])
        out.append(cmd)
        q, t = cmd.q_next, t + sc.problem.Ts
    return out, ctl._p.copy()


def test_points_that_change_in_number_are_packed_as_in_python():
    """The call packs the slots of however many points there are, with or without velocities,
    and parks the rest: the same parameters and commands as pack_params."""
    (fast, p_fast), (slow, p_slow) = _changing_points(False), _changing_points(True)
    _same(fast, slow)
    assert np.array_equal(p_fast, p_slow)


def test_the_call_packs_only_what_it_can(monkeypatch):
    """A trajectory given as a callable has no spline for the C rows: Python packs its
    references; without the compiled point choice the call refuses more points than slots
    (Python chooses them)."""
    sc = get_scenario("mobile-trajectory")
    spline_task = sc.problem.task
    task = Trajectory.from_callable(spline_task.reference, spline_task.t_end)
    ctl = Controller(dataclasses.replace(sc.problem, task=task), solver="rti")
    assert ctl._usual is not None and not ctl._usual.packs
    monkeypatch.setenv(CODEGEN_ENV, "1")  # the guard's check compiled: the call is built
    monkeypatch.setattr(controller_module, "point_choice", lambda *args: None)
    ctl = Controller(get_scenario("fixed-pose-obstacles").problem, solver="rti")
    assert ctl._usual.packs and not ctl._usual.chooses_points
    q = get_scenario("fixed-pose-obstacles").q0
    many = Obstacles(np.tile(np.array([[1.0, 1.0, 1.0]]), (7, 1)))
    with pytest.raises(ValueError, match="7 obstacle points for 6 slots"):
        ctl._usual(q, np.zeros(len(q)), ctl.transcription.hold(q), 0.0, check_guard=False,
                   t=0.0, obstacles=many)  # fmt: skip
