"""The real-time loop: fixed rate, deadline handling, clean stop; and the docs' example."""

from __future__ import annotations

import contextlib
import io
import re
import time
from pathlib import Path

import numpy as np
import pytest

from cnmpc import Controller, PoseTarget, Problem, robots
from cnmpc.control import Command, StepStatus
from cnmpc.control.safety import STOP_TIME, decelerate
from cnmpc.errors import InputError
from cnmpc.scenarios import get_scenario
from cnmpc.servo import ServoStream
from cnmpc.sim import KinematicPlant, simulate
from cnmpc.sim.plants import ImperfectPlant
from cnmpc.sim.realtime import DelayCompensatedController, PlantIO, run_realtime, sleep_until
from cnmpc.tasks import Pose

DOC = Path(__file__).resolve().parents[2] / "docs" / "real-robot.md"
Q0 = np.deg2rad([0.0, 30.0, 0.0, -60.0, 0.0, 60.0, 0.0])


class FakeClock:
    """A clock that advances when slept on, when a step 'computes', and 1 µs per reading."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        self.now += 1e-6
        return self.now

    def sleep(self, dt: float) -> None:
        self.now += dt


class ScriptedController:
    """Returns v = 1 and takes ``cost[k]`` seconds of the fake clock at step k."""

    def __init__(self, clock: FakeClock, cost: dict[int, float], n: int = 2) -> None:
        self.clock, self.cost, self.n, self.k = clock, cost, n, 0
        self.times: list[float] = []

    def step(
        self, q: object, t: float = 0.0, obstacles: object = None, v_sent: object = None
    ) -> Command:
        self.times.append(t)
        self.clock.now += self.cost.get(self.k, 0.001)
        self.k += 1
        v = np.ones(self.n)
        z = np.zeros((1, self.n))
        return Command(v, np.asarray(q), StepStatus.SOLVED, "ok", 1.0, 1, z, z)


def test_overrun_sends_a_decelerating_command_and_skips_missed_starts() -> None:
    clock = FakeClock()
    ctrl = ScriptedController(clock, {3: 0.025, 6: 0.045})  # [s] at a period of 20 ms
    fake_io = PlantIO(KinematicPlant(), np.zeros(2), clock=clock)
    v_max = np.array([2.0, 4.0])
    kw = {"period": 0.02, "v_max": v_max, "clock": clock, "sleep": clock.sleep}
    rep = run_realtime(ctrl, fake_io, 0.2, **kw)
    # Step 3 took 25 ms: too late, and the start at 80 ms is skipped; step 6 took 45 ms and
    # ran past the end of the 0.2 s.
    assert rep.overrun.tolist() == [False, False, False, True, False, False, True]
    assert rep.overruns == 2 and rep.missed_ticks == 3 and rep.stopped_by == "duration"
    np.testing.assert_allclose(ctrl.times, [0.0, 0.02, 0.04, 0.06, 0.1, 0.12, 0.14])
    np.testing.assert_allclose(rep.t, ctrl.times)
    np.testing.assert_allclose(rep.late_ms, 0.0, atol=0.01)  # starts stay on the grid
    np.testing.assert_allclose(rep.compute_ms[[0, 3, 6]], [1.0, 25.0, 45.0], atol=0.01)
    step_down = v_max * 0.02 / STOP_TIME
    np.testing.assert_allclose(rep.v[3], 1.0 - step_down)  # ramping towards rest, not v = 1
    np.testing.assert_allclose(rep.v[[4, 5]], 1.0)
    np.testing.assert_allclose(rep.v[6], 1.0 - step_down)
    # Exactly what was recorded was sent, and the robot was stopped at the end.
    np.testing.assert_array_equal(np.array(fake_io.sent), rep.v)
    assert fake_io.stopped and np.all(fake_io._v == 0)
    assert np.all(fake_io.read() > 0.1)  # it moved with the commands in (fake) wall time


def test_errors_and_ctrl_c_stop_the_robot() -> None:
    clock = FakeClock()
    kw = {"period": 0.1, "v_max": np.ones(2), "clock": clock, "sleep": clock.sleep}

    class Failing(ScriptedController):
        def step(
            self, q: object, t: float = 0.0, obstacles: object = None, v_sent: object = None
        ) -> Command:
            if self.k == 2:
                raise self.exc
            return super().step(q, t, obstacles)

    for exc, stopped in ((KeyboardInterrupt(), "interrupt"), (RuntimeError("driver"), None)):
        ctrl = Failing(clock, {})
        ctrl.exc = exc
        fake_io = PlantIO(KinematicPlant(), np.zeros(2), clock=clock)
        if stopped is None:
            with pytest.raises(RuntimeError, match="driver"):
                run_realtime(ctrl, fake_io, 1.0, **kw)
        else:
            rep = run_realtime(ctrl, fake_io, 1.0, **kw)
            assert rep.stopped_by == "interrupt" and rep.cycles == 2
        assert fake_io.stopped


def test_nmpc_at_50_hz_on_a_wall_clock_robot() -> None:
    robot = robots.lwr4()
    target = Pose.from_matrix(robot.fk(Q0))
    target = Pose(target.p + np.array([0.05, 0.05, 0.0]), target.R)
    # rti (about 1 ms a step): what keeps time here is the loop, not a solver that may or may
    # not fit in 20 ms on the machine at hand (IPOPT took 35–42 ms on a 2-core CI-like VM).
    ctrl = Controller(Problem(robot, PoseTarget(target), Ts=0.02, horizon=5), solver="rti")
    ctrl.step(Q0)  # the first solve is the slowest; a real application warms up too
    ctrl.reset()
    fake_io = PlantIO(KinematicPlant(), Q0)
    t0 = time.perf_counter()
    rep = run_realtime(ctrl, fake_io, 1.0)
    wall = time.perf_counter() - t0
    assert rep.period == 0.02
    assert rep.cycles + rep.missed_ticks == 50
    assert 0.98 <= wall <= 1.3  # the loop keeps the clock, it does not drift or hurry
    # Starts are on the 20 ms grid; on a loaded machine a few may be late or skipped.
    np.testing.assert_allclose(np.diff(rep.t) / 0.02, np.round(np.diff(rep.t) / 0.02))
    ok = ~rep.overrun
    assert ok.mean() > 0.25  # most cycles on an idle machine; fewer under heavy load
    assert np.all(np.abs(rep.v) <= robot.v_max + 1e-12)
    before = np.linalg.norm(robot.fk(Q0)[:3, 3] - target.p)
    after = np.linalg.norm(robot.fk(fake_io.read())[:3, 3] - target.p)
    assert after < 0.8 * before  # moved towards the target in real time
    assert fake_io.stopped


def test_sleep_until_and_bad_input() -> None:
    t0 = time.perf_counter()
    sleep_until(t0 + 0.01)
    assert 0.01 <= time.perf_counter() - t0 < 0.05
    with pytest.raises(InputError, match="period must be"):
        run_realtime(object(), PlantIO(KinematicPlant(), Q0), 1.0, period=0.0, v_max=np.ones(7))
    with pytest.raises(InputError, match="period and v_max are needed"):
        run_realtime(object(), PlantIO(KinematicPlant(), Q0), 1.0)


def test_docs_example_runs() -> None:
    code = re.search(r"```python\n(.*?)```", DOC.read_text(), re.S)
    assert code is not None
    with contextlib.redirect_stdout(io.StringIO()) as out:
        exec(compile(code.group(1), str(DOC), "exec"), {})
    assert "cycles" in out.getvalue() and "overruns" in out.getvalue()


def test_delay_compensation_recovers_the_undelayed_closed_loop() -> None:
    sc = get_scenario("fixed-pose")
    plain = Controller(sc.problem, solver_options={"sb": "yes"})
    comp = DelayCompensatedController(sc.problem, delay=1, solver_options={"sb": "yes"})
    ref = simulate(plain, sc.q0, 8)
    delayed = ImperfectPlant(KinematicPlant(), delay=1)
    log = simulate(comp, sc.q0, 8, plant=delayed)
    # On an exact model the prediction is exact: the same commands, one sample later.
    np.testing.assert_allclose(log.v, ref.v, atol=1e-6)
    np.testing.assert_allclose(log.q[1:], ref.q[:-1], atol=1e-6)
    with pytest.raises(InputError, match="delay must be an integer"):
        DelayCompensatedController(sc.problem, delay=-1)


class SleepingController:
    """Returns v = 1 and sleeps ``cost[k]`` seconds of wall time at step k."""

    def __init__(self, cost: dict[int, float], n: int = 2) -> None:
        self.cost, self.n, self.k = cost, n, 0

    def step(
        self, q: object, t: float = 0.0, obstacles: object = None, v_sent: object = None
    ) -> Command:
        time.sleep(self.cost.get(self.k, 0.001))
        self.k += 1
        z = np.zeros((1, self.n))
        return Command(np.ones(self.n), np.asarray(q), StepStatus.SOLVED, "ok", 1.0, 1, z, z)


def test_the_stream_is_sent_at_the_servo_rate_within_the_limits() -> None:
    v_max, a_max, j_max = np.array([2.0, 4.0]), np.array([20.0, 40.0]), np.full(2, 5000.0)
    stream = ServoStream(v_max, a_max, j_max, Ts=0.02)
    # Step 3 overruns (a decelerating command, through the stream); steps 6–7 take 0.15 s:
    # the stream runs out and slows down by itself meanwhile.
    ctrl = SleepingController({3: 0.025, 6: 0.15})
    fake_io = PlantIO(KinematicPlant(), np.zeros(2))
    rep = run_realtime(ctrl, fake_io, 0.5, period=0.02, v_max=v_max, servo=stream)
    assert rep.overrun[3] and rep.stopped_by == "duration" and fake_io.stopped
    for i in np.flatnonzero(rep.overrun):  # (a loaded machine may overrun more)
        np.testing.assert_allclose(rep.v[i], decelerate(rep.v[i - 1], v_max, 0.02))
    # The robot got exactly the stream, about one set point per ms (a loaded machine lags).
    np.testing.assert_array_equal(np.array(fake_io.sent), rep.v_servo)
    assert 250 <= len(rep.t_servo) + rep.missed_servo_ticks <= 520
    v = np.vstack([np.zeros((2, 2)), rep.v_servo])  # from rest
    acc = np.diff(v, axis=0) / 1e-3
    jerk = np.diff(acc, axis=0) / 1e-3
    assert np.all(np.abs(v) <= v_max) and np.all(np.abs(acc) <= a_max * (1 + 1e-9))
    assert np.all(np.abs(jerk) <= j_max * (1 + 1e-9))
    # It reached the commanded 1 before the long step, and slowed down during it.
    before = rep.v_servo[rep.t_servo < rep.t[6]]
    assert np.any(np.all(np.abs(before - 1.0) < 1e-9, axis=1))
    slow = (rep.t_servo > rep.t[6] + 0.05) & (rep.t_servo < rep.t[6] + 0.14)
    assert slow.any() and np.all(rep.v_servo[slow, 0] < 0.95)
    assert np.all(np.diff(rep.v_servo[slow, 0]) <= 1e-12)
    moved = fake_io.read()
    np.testing.assert_allclose(
        moved, np.sum(rep.v_servo[:-1] * np.diff(rep.t_servo)[:, None], axis=0), rtol=0.1
    )


def test_a_driver_error_in_the_servo_thread_stops_the_loop() -> None:
    class Broken(PlantIO):
        def send(self, v: np.ndarray) -> None:
            if len(self.sent) > 30:
                raise RuntimeError("driver gone")
            super().send(v)

    stream = ServoStream(np.ones(2), np.full(2, 10.0), np.full(2, 5000.0), Ts=0.02)
    fake_io = Broken(KinematicPlant(), np.zeros(2))
    ctrl = SleepingController({})
    with pytest.raises(RuntimeError, match="driver gone"):
        run_realtime(ctrl, fake_io, 1.0, period=0.02, v_max=np.ones(2), servo=stream)
    assert fake_io.stopped and ctrl.k < 10  # the loop ended soon after the driver failed
