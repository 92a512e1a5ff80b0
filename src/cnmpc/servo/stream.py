"""The servo-rate command stream: a jerk-limited velocity ramp between two controller samples.

The controller sends one velocity per sample ``Ts``; a robot's joint-velocity interface wants
a set point every servo period (1 ms) that respects its acceleration and jerk limits. Each
sample, :class:`ServoStream` plans ruckig's jerk-limited ramp (velocity interface) from the
stream's current velocity and acceleration to the new command with zero acceleration, and
samples it at the servo period. For a change within
:func:`~cnmpc.servo.ramp.max_velocity_change` (the controller's commands, from rest
acceleration) each joint's acceleration limit for that ramp is lowered to the peak ``A`` of
the symmetric profile that lasts exactly one sample (``|Δv| = A·(Ts − A/j)``, ``A ≤ a_max``):
ruckig's time-optimal ramp is then that profile, point-symmetric about ``Ts/2``, covering
``Ts·(v0 + v1)/2``. That is the OCP's model, so the kinematic plant driven by the stream moves
exactly as planned (:func:`~cnmpc.servo.ramp.ramp_displacement` is the same profile in closed
form). (ruckig's ``minimum_duration`` alone does not do this: it may reach the target early
and hold it.) A ramp
longer than ``Ts`` (a larger change) is cut at ``Ts`` and the next sample starts from where it
was: the stream is continuous in velocity and acceleration across samples, so its limits hold
everywhere.
"""

from __future__ import annotations

from itertools import chain
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import ruckig

from cnmpc._validate import as_vector, positive
from cnmpc.errors import InputError, ServoError

if TYPE_CHECKING:
    from cnmpc.robot import RobotModel

#: Ts must be a whole number of servo periods within this relative tolerance.
PERIOD_TOL = 1e-9


class ServoSegment(NamedTuple):
    """The stream over one controller sample, m servo instants long (n joints).

    Attributes:
        t: servo instants from the segment's start, in (0, Ts] (m,) [s].
        v: velocity set points (m, n) [rad/s or m/s].
        a: accelerations (m, n) [rad/s² or m/s²].
        dq: displacement from the segment's start (m, n) [rad or m].
    """

    t: np.ndarray
    v: np.ndarray
    a: np.ndarray
    dq: np.ndarray


def _limits(name: str, value: object, n: int) -> np.ndarray:
    arr = as_vector(name, value, n)
    if np.any(arr <= 0):
        raise InputError(f"{name} must be > 0 per joint, got {arr}")
    return arr


def servo_samples(Ts: float, rate: float) -> int:
    """How many servo periods ``1/rate`` [s] make one controller sample ``Ts`` [s]."""
    Ts, rate = positive("Ts", Ts), positive("servo rate", rate)
    m = round(Ts * rate)
    if m < 1 or abs(m / rate - Ts) > PERIOD_TOL * Ts:
        raise InputError(
            f"Ts ({Ts:g} s) must be a whole number ≥ 1 of servo periods (1/{rate:g} Hz = "
            f"{1 / rate:g} s)"
        )
    return m


class ServoStream:
    """The jerk-limited set-point stream of n joints (see the module's docstring).

    Args:
        v_max: velocity limits (n,) [rad/s or m/s]; targets are clipped to them.
        a_max: acceleration limits (n,) [rad/s² or m/s²].
        j_max: jerk limits (n,) [rad/s³ or m/s³].
        Ts: controller sample time [s], a whole number of servo periods.
        rate: servo rate [Hz].
    """

    def __init__(
        self,
        v_max: np.ndarray,
        a_max: np.ndarray,
        j_max: np.ndarray,
        Ts: float,
        rate: float = 1000.0,
    ) -> None:
        n = len(np.atleast_1d(v_max))
        if n < 1:
            raise InputError("v_max must have at least one joint")
        self.v_max = _limits("v_max", v_max, n)
        self.a_max = _limits("a_max", a_max, n)
        self.j_max = _limits("j_max", j_max, n)
        self.m = servo_samples(Ts, rate)
        self.Ts, self.rate = float(Ts), float(rate)
        self.n = n
        self.t = np.arange(1, self.m + 1) / self.rate
        self.t[-1] = self.Ts  # the last instant is the next controller sample, exactly
        self._times = self.t.tolist()
        self._ruckig = ruckig.Ruckig(n)
        self._traj = ruckig.Trajectory(n)
        self._inp = ruckig.InputParameter(n)
        inp = self._inp
        inp.control_interface = ruckig.ControlInterface.Velocity
        # Each joint on its own: one that cannot get there within Ts slows no other down.
        inp.synchronization = ruckig.Synchronization.No
        inp.max_velocity = self.v_max.tolist()
        inp.max_acceleration = self.a_max.tolist()
        inp.max_jerk = self.j_max.tolist()
        inp.current_position = [0.0] * n
        inp.target_acceleration = [0.0] * n
        self.reset()

    @property
    def period(self) -> float:
        """The servo period [s]."""
        return 1.0 / self.rate

    @property
    def velocity(self) -> np.ndarray:
        """The stream's current velocity (n,) [rad/s or m/s]."""
        return self._v.copy()

    @property
    def acceleration(self) -> np.ndarray:
        """The stream's current acceleration (n,) [rad/s² or m/s²]."""
        return self._a.copy()

    def reset(self, v0: object = None, a0: object = None) -> None:
        """Start from velocity ``v0`` [rad/s or m/s] and acceleration ``a0`` [rad/s² or
        m/s²] (at rest by default), each within its limit."""
        v = np.zeros(self.n) if v0 is None else as_vector("v0", v0, self.n)
        a = np.zeros(self.n) if a0 is None else as_vector("a0", a0, self.n)
        if np.any(np.abs(v) > self.v_max * (1 + PERIOD_TOL)):
            raise InputError(f"v0 must be within ±v_max {self.v_max}, got {v}")
        if np.any(np.abs(a) > self.a_max * (1 + PERIOD_TOL)):
            raise InputError(f"a0 must be within ±a_max {self.a_max}, got {a}")
        self._v = np.clip(v, -self.v_max, self.v_max)
        self._a = np.clip(a, -self.a_max, self.a_max)

    def preview(self, v_target: object) -> ServoSegment:
        """The segment towards ``v_target`` (n,) [rad/s or m/s], without advancing the
        stream (e.g. to check the positions of the interpolated motion)."""
        target = np.clip(as_vector("v_target", v_target, self.n), -self.v_max, self.v_max)
        inp = self._inp
        inp.current_velocity = self._v.tolist()
        inp.current_acceleration = self._a.tolist()
        inp.target_velocity = target.tolist()
        inp.max_acceleration = self._one_sample_acceleration(target).tolist()
        result = self._ruckig.calculate(inp, self._traj)
        if result not in (ruckig.Result.Working, ruckig.Result.Finished):
            raise ServoError(
                f"ruckig could not plan the ramp from v {self._v}, a {self._a} to {target}: "
                f"{result}"
            )
        # (m, 3, n): position, velocity, acceleration; fromiter is ~2× faster than np.array.
        flat = chain.from_iterable(chain.from_iterable(map(self._traj.at_time, self._times)))
        samples = np.fromiter(flat, float, self.m * 3 * self.n).reshape(self.m, 3, self.n)
        if not np.all(np.isfinite(samples)):
            raise ServoError(f"ruckig returned a non-finite ramp towards {target}")
        # Rounding can put a sample a few ulp past a limit that the ramp only touches.
        v = np.clip(samples[:, 1], -self.v_max, self.v_max)
        a = np.clip(samples[:, 2], -self.a_max, self.a_max)
        # A joint whose ramp ends at the next sample: rounding in its duration may leave
        # ~1e-9 of the ramp, which would keep the next one from starting at rest acceleration.
        done = (np.abs(v[-1] - target) <= 1e-9 * self.v_max) & (
            np.abs(a[-1]) <= 1e-8 * self.j_max * self.Ts
        )
        v[-1, done], a[-1, done] = target[done], 0.0
        return ServoSegment(self.t.copy(), v, a, samples[:, 0])

    def _one_sample_acceleration(self, target: np.ndarray) -> np.ndarray:
        """Per joint, the peak acceleration of the symmetric ramp to ``target`` that lasts
        exactly ``Ts`` where one exists (from rest acceleration, ``|Δv| ≤ j·Ts²/4``), else
        ``a_max``."""
        j, Ts = self.j_max, self.Ts
        mag = np.abs(target - self._v)
        disc = (j * Ts) ** 2 - 4.0 * j * mag
        peak = 0.5 * (j * Ts - np.sqrt(np.maximum(disc, 0.0)))
        ok = (self._a == 0.0) & (disc >= 0.0) & (peak <= self.a_max * (1 + PERIOD_TOL))
        # A change of zero needs no ramp; ruckig still wants a positive limit.
        return np.where(ok, np.clip(peak, 1e-12 * self.a_max, self.a_max), self.a_max)

    def segment(self, v_target: object) -> ServoSegment:
        """The segment towards ``v_target`` (n,) [rad/s or m/s]; the stream moves on to its
        end (``Ts`` later)."""
        seg = self.preview(v_target)
        self._v, self._a = seg.v[-1].copy(), seg.a[-1].copy()
        return seg


#: The default servo rate [Hz]: a robot's joint-velocity interface at 1 kHz.
SERVO_RATE = 1000.0


def robot_stream(robot: RobotModel, Ts: float, rate: float = SERVO_RATE) -> ServoStream | None:
    """The stream with ``robot``'s velocity, acceleration and jerk limits (``v_max``,
    ``a_max``, ``j_max``) at ``rate`` [Hz] for samples of ``Ts`` [s]; None for a robot model
    without acceleration and jerk limits (its commands are held over each sample)."""
    servo_samples(Ts, rate)  # a bad rate is an error for every robot
    if not robot.has_dynamic_limits:
        return None
    return ServoStream(robot.v_max, robot.a_max, robot.j_max, Ts, rate)
