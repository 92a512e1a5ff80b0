"""Driving a real robot: a fixed-rate loop around :meth:`Controller.step` with a deadline.

A robot's driver implements :class:`RobotIO` (read joint positions, send joint velocities,
stop); :func:`run_realtime` calls the controller once per period, sends its command, and when
a step misses its deadline sends a safe, decelerating command instead and counts the overrun.
:class:`PlantIO` turns any simulated :class:`~cnmpc.sim.plant.Plant` into a RobotIO that moves
in wall-clock time, to try the loop without hardware.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from cnmpc._validate import positive
from cnmpc.control import Command, Controller
from cnmpc.control.safety import decelerate
from cnmpc.errors import InputError
from cnmpc.ocp.obstacles import Obstacles
from cnmpc.servo import SERVO_RATE, ServoStream, robot_stream
from cnmpc.sim.plant import Plant
from cnmpc.sim.servo_thread import ServoThread
from cnmpc.sim.waiting import sleep_until

LOG = logging.getLogger("cnmpc.realtime")


class RobotIO(Protocol):
    """What a robot's driver provides to the loop (all calls must return quickly; with a
    servo stream, ``send`` is called from the servo thread while the loop reads)."""

    def read(self) -> np.ndarray:
        """The latest measured joint positions (n,) [rad or m]."""
        ...

    def send(self, v: np.ndarray) -> None:
        """Command joint velocities (n,) [rad/s or m/s], held until the next send."""
        ...

    def stop(self) -> None:
        """Bring the robot to rest (zero velocity, brakes); called once when the loop ends."""
        ...


class StepController(Protocol):
    """What the loop needs of a controller (:class:`~cnmpc.control.Controller` is one)."""

    def step(
        self, q: object, t: float = 0.0, obstacles: object = None, v_sent: object = None
    ) -> Command: ...


@dataclass(frozen=True, eq=False)
class RealtimeReport:
    """What happened in a real-time run of K cycles.

    Attributes:
        period: the cycle period [s].
        t: scheduled start of each cycle, from the loop's start (K,) [s].
        q: measured joint positions (K, n).
        v: velocities sent (K, n).
        compute_ms: time from the cycle's start to the command being ready (K,) [ms].
        late_ms: how late each cycle started after its scheduled time (K,) [ms].
        overrun: True where the step missed the deadline and the safe command was sent (K,).
        missed_ticks: periods skipped entirely because a step ran past the next start.
        stopped_by: ``"duration"``, ``"interrupt"`` (Ctrl-C) or ``"error"``.
        t_servo: when each servo set point was sent, from the loop's start (S,) [s]; empty
            when the commands were sent once per cycle (no stream).
        v_servo: the servo set points sent (S, n) [rad/s or m/s].
        missed_servo_ticks: servo periods that passed without a set point (the servo thread
            was held up).
    """

    period: float
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    compute_ms: np.ndarray
    late_ms: np.ndarray
    overrun: np.ndarray
    missed_ticks: int
    stopped_by: str
    t_servo: np.ndarray = field(default_factory=lambda: np.zeros(0))
    v_servo: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    missed_servo_ticks: int = 0

    @property
    def cycles(self) -> int:
        """Number of cycles run."""
        return len(self.t)

    @property
    def overruns(self) -> int:
        """Number of cycles whose step missed the deadline."""
        return int(self.overrun.sum())


def run_realtime(
    controller: StepController,
    io: RobotIO,
    duration: float,
    *,
    period: float | None = None,
    v_max: np.ndarray | None = None,
    deadline: float | None = None,
    obstacles: Callable[[float], Obstacles] | None = None,
    clock: Callable[[], float] = time.perf_counter,
    sleep: Callable[[float], None] = time.sleep,
    servo_rate: float = SERVO_RATE,
    servo: ServoStream | None = None,
) -> RealtimeReport:
    """Run ``controller`` on ``io`` at a fixed rate for ``duration`` [s], then stop the robot.

    The controller's ``warm_up`` (if it has one) solves the first problem before the clock
    starts. Each cycle k starts at ``k·period``: read q,
    ``controller.step(q, t_k, obstacles(t_k), v_sent=v_{k−1})``, send its velocity. A step that
    is not done within ``deadline`` of the cycle's start is
    discarded and a decelerating command (towards rest at ``v_max/0.5 s``, within the
    controller's acceleration limits) is sent instead, and the next step plans from it; a
    step that runs past later starts skips them (counted in ``missed_ticks``). With a servo
    stream, the commands (the decelerating ones too) go through it and a
    :class:`~cnmpc.sim.servo_thread.ServoThread` sends its set points every servo period;
    when no command comes for a whole period it slows down by itself. Ctrl-C or an
    error in the controller or the driver ends the loop, ``io.stop()`` is called in every case,
    and an error is raised again after it.

    Args:
        controller: e.g. a :class:`~cnmpc.control.Controller` (built before the loop).
        io: the robot's driver.
        duration: run time [s].
        period: cycle period [s]; the controller's ``problem.Ts`` by default.
        v_max: velocity limits for the safe command (n,) [rad/s or m/s]; the controller's
            ``robot.v_max`` by default.
        deadline: time after a cycle's start by which the command must be ready [s];
            ``period`` by default.
        obstacles: obstacle points at time t [s], or None.
        clock, sleep: monotonic clock [s] and sleep function (tests inject fake ones).
        servo_rate: rate of the stream built from the controller's robot limits [Hz]
            (:func:`cnmpc.servo.robot_stream`; none for a robot without acceleration and
            jerk limits, or a controller without a ``.problem``: one send per cycle).
        servo: the stream to send instead (its ``Ts`` the period).
    """
    if period is None or v_max is None:
        problem = getattr(controller, "problem", None)
        if problem is None:
            raise InputError("period and v_max are needed for a controller without a .problem")
        period = problem.Ts if period is None else period
        v_max = problem.robot.v_max if v_max is None else v_max
    period = positive("period", period)
    duration = positive("duration", duration)
    stream = _loop_stream(servo, controller, period, servo_rate)
    deadline = period if deadline is None else positive("deadline", deadline)
    v_max = np.asarray(v_max, dtype=float)
    n_cycles = max(1, math.floor(duration / period + 1e-9))
    rec: dict[str, list] = {k: [] for k in ("t", "q", "v", "ms", "late", "over")}
    v_last = np.zeros_like(v_max)
    missed, stopped_by, k = 0, "duration", 0
    warm_up = getattr(controller, "warm_up", None)
    if callable(warm_up):  # the first problem, which takes longest, before the clock starts
        warm_up(np.asarray(io.read(), dtype=float), 0.0, obstacles(0.0) if obstacles else None)
    dv_max = _dv_max(controller)
    start = clock()
    sender = None if stream is None else ServoThread(stream, io.send, clock, sleep)
    send = io.send if sender is None else sender.submit
    if sender is not None:
        sender.start(start)
    try:
        while k < n_cycles:
            if sender is not None and sender.error is not None:
                stopped_by = "error"  # the driver failed in the servo thread: stop() raises it
                break
            tick = start + k * period
            sleep_until(tick, clock, sleep)
            now = clock()
            q = np.asarray(io.read(), dtype=float)
            t = k * period
            obs = obstacles(t) if obstacles is not None else None
            cmd = controller.step(q, t, obs, v_sent=v_last)
            done = clock()
            late = done - tick > deadline
            if late:
                v = decelerate(v_last, v_max, period, dv_max)
                LOG.warning(
                    "cycle %d overran: command ready %.1f ms after the start, deadline %.1f ms",
                    k,
                    1e3 * (done - tick),
                    1e3 * deadline,
                )
            else:
                v = np.asarray(cmd.v, dtype=float)
            send(v)
            v_last = v
            for key, val in zip(
                rec, (t, q, v, 1e3 * (done - tick), 1e3 * (now - tick), late), strict=True
            ):
                rec[key].append(val)
            # The next start still ahead; starts already past are skipped, not caught up.
            nxt = max(k + 1, math.ceil((clock() - start) / period - 1e-9))
            missed += max(0, min(nxt, n_cycles) - (k + 1))
            k = nxt
    except KeyboardInterrupt:
        stopped_by = "interrupt"
    except BaseException:
        stopped_by = "error"
        raise
    finally:
        try:
            if sender is not None:
                sender.stop()  # raises an error of the driver's send
        finally:
            io.stop()
        if stopped_by != "duration":
            LOG.warning("real-time loop stopped by %s after %d cycles", stopped_by, len(rec["t"]))
    n = len(v_max)
    return RealtimeReport(
        period=period,
        t=np.array(rec["t"]),
        q=np.array(rec["q"]).reshape(-1, n),
        v=np.array(rec["v"]).reshape(-1, n),
        compute_ms=np.array(rec["ms"]),
        late_ms=np.array(rec["late"]),
        overrun=np.array(rec["over"], dtype=bool),
        missed_ticks=missed,
        stopped_by=stopped_by,
        **_servo_report(sender, n),
    )


def _dv_max(controller: StepController) -> np.ndarray | None:
    """The controller's largest velocity change per sample (its transcription's), if any."""
    transcription = getattr(controller, "transcription", None)
    return None if transcription is None else transcription.dv_max


def _loop_stream(
    servo: ServoStream | None, controller: StepController, period: float, rate: float
) -> ServoStream | None:
    if servo is not None:
        if not isinstance(servo, ServoStream) or abs(servo.Ts - period) > 1e-12:
            raise InputError(f"servo must be a cnmpc.servo.ServoStream with Ts = period {period}")
        return servo
    problem = getattr(controller, "problem", None)
    return None if problem is None else robot_stream(problem.robot, period, rate)


def _servo_report(sender: ServoThread | None, n: int) -> dict[str, Any]:
    if sender is None:
        return {"v_servo": np.zeros((0, n))}
    return {
        "t_servo": np.array(sender.t),
        "v_servo": np.array(sender.v).reshape(-1, n),
        "missed_servo_ticks": sender.missed_ticks,
    }


class DelayCompensatedController(Controller):
    """A :class:`~cnmpc.control.Controller` for a robot whose commands arrive ``delay``
    samples late: it plans from where the robot will be when its command takes effect,
    ``q̂ = q + Σ Δq`` over the commands still on their way, for the reference at
    ``t + delay·Ts`` (a Smith-predictor-like step). ``Δq`` is what each command moves the
    robot: the displacement of its servo-stream segment (a copy of the stream that carries
    the commands, :func:`cnmpc.servo.robot_stream` at ``servo_rate`` [Hz]), or ``Ts·v`` for a
    robot without acceleration and jerk limits.

    Without it the NMPC plans from a stale state; with stiff pose weights a one-sample delay
    makes it oscillate about the target, and the joint-limit clamp acts on the wrong position
    (measured in ``docs/physics.md``).
    """

    def __init__(
        self, *args: Any, delay: int = 1, servo_rate: float = SERVO_RATE, **kwargs: Any
    ) -> None:
        if isinstance(delay, bool) or not isinstance(delay, int) or delay < 0:
            raise InputError(f"delay must be an integer ≥ 0 (samples), got {delay!r}")
        self.delay = delay
        self.servo_rate = servo_rate
        super().__init__(*args, **kwargs)

    def reset(self, theta0: float | None = None, v0: object = None) -> None:
        super().reset(theta0, v0)
        self._clear_pending()

    def warm_up(
        self, q0: object, t: float = 0.0, obstacles: object = None, v0: object = None
    ) -> Command:
        cmd = super().warm_up(q0, t, obstacles, v0)
        self._clear_pending()  # the warm-up's command was not sent
        self._guess_t += self.delay * self.problem.Ts  # its plan is for when commands act
        return cmd

    def _clear_pending(self) -> None:
        """No command on its way: the displacements still to come are zero, the stream copy
        is where the robot is (moving with the last command)."""
        self._pending: deque[np.ndarray] = deque(
            (np.zeros(self.robot.n_joints) for _ in range(self.delay)), maxlen=self.delay
        )
        self._stream = robot_stream(self.robot, self.problem.Ts, self.servo_rate)
        if self._stream is not None:
            self._stream.reset(self._last_v)

    def step(
        self, q: object, t: float = 0.0, obstacles: object = None, v_sent: object = None
    ) -> Command:
        q = self.robot.check_q(q)
        Ts = self.problem.Ts
        q_hat = q + sum(self._pending, np.zeros_like(q))
        # Plan from when it acts.
        cmd = super().step(q_hat, t + self.delay * Ts, obstacles, v_sent)
        if self.delay:
            moved = Ts * cmd.v if self._stream is None else self._stream.segment(cmd.v).dq[-1]
            self._pending.append(moved)
        return cmd


class PlantIO:
    """A :class:`RobotIO` over a simulated plant that moves in wall-clock time.

    Between calls the plant integrates the last sent velocity over the elapsed time, in whole
    steps of ``step`` [s] when given (1 ms for :class:`~cnmpc.sim.mujoco_plant.MujocoPlant`).
    """

    def __init__(
        self,
        plant: Plant,
        q0: np.ndarray,
        *,
        step: float | None = None,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        self.plant = plant
        self.step = None if step is None else positive("step", step)
        self._clock = clock
        plant.reset(q0)
        self._v = np.zeros(len(np.atleast_1d(q0)))
        self._t = clock()
        self._pending = 0.0  # elapsed time not yet simulated [s]
        self.sent: list[np.ndarray] = []
        self.stopped = False
        self._lock = threading.Lock()  # the servo thread sends while the loop reads

    def _advance(self) -> None:
        now = self._clock()
        self._pending += now - self._t
        self._t = now
        if self.step is None:
            if self._pending > 0:
                self.plant.apply(self._v, self._pending)
            self._pending = 0.0
            return
        n = math.floor(self._pending / self.step + 1e-9)
        if n > 0:
            self.plant.apply(self._v, n * self.step)
            self._pending -= n * self.step

    def read(self) -> np.ndarray:
        with self._lock:
            self._advance()
            return self.plant.read()

    def send(self, v: np.ndarray) -> None:
        with self._lock:
            self._advance()
            self._v = np.array(v, dtype=float)
            self.sent.append(self._v)

    def stop(self) -> None:
        with self._lock:
            self._advance()
            self._v = np.zeros_like(self._v)
            self.stopped = True
