"""The last stage of every step: the command clamped to the limits and through the guard.

:class:`StepGuard` is what the controller's commands pass, whichever path solved them: the
clamp (within the velocity limits, and within ``dv_max`` of the command before), then the
clearance guard (constraint modes: no test point enters a minimum distance during the next
sample, :mod:`.clearance_guard`; self-collision and primitives whenever the OCP has them,
:mod:`.collision_guard`). It carries what the guard needs from one step to the next: where
the last command leads the robot, and the margin kept for the plant's tracking, learned from
the shortfalls the guard measures. Its usual decision is compiled (:mod:`.guard_first`) and
runs inside the usual step's C call too (:meth:`StepGuard.arm`, :meth:`StepGuard.finish`).
"""

from __future__ import annotations

import numpy as np

from cnmpc.control import kernels
from cnmpc.control.clearance_guard import Check, Motion, guard_velocity, scale_by_check
from cnmpc.control.collision_guard import checked_columns, collision_clearances
from cnmpc.control.guard_first import Extra, GuardFirst, guard_first
from cnmpc.control.guard_motion import brake_times
from cnmpc.native_clock import NativeClock
from cnmpc.ocp.collision_bodies import ClearanceMap
from cnmpc.ocp.obstacles import Obstacles
from cnmpc.ocp.problem import Problem
from cnmpc.ocp.transcription import Transcription
from cnmpc.robot.point_map import PointMap
from cnmpc.servo.ramp import RampTimes
from cnmpc.solvers.codegen_entry import CodegenEntry

#: Instants per sample at which the guard checks the motion between two samples.
GUARD_INSTANTS = 4
#: The guard's tracking margin forgets a shortfall by this factor per step (the largest of the
#: last steps, fading): a plant that lagged 0.06 mm near a table (MuJoCo, docs/limits.md) keeps
#: that room while it moves and drops it within about 20 steps once it tracks again.
TRACKING_DECAY = 0.8
#: Samples of braking to rest checked after the command's own (more are not needed: at most
#: ``v_max/dv_max`` samples, about 5 for the presets at 10 Hz).
BRAKE_SAMPLES = 8


class StepGuard:
    """The clamp and the clearance guard of one controller, with their state between steps.

    Args:
        problem: the problem as planned (its minimum distances with the tracking room).
        transcription: its transcription (``dv_max``, the collision slots).
        positions: the test points' positions at configurations, ``Q (m, n) -> (m, nR, 3)``
            [m] (the controller's, which chooses the obstacle slots with it too).
        d_min: the test points' minimum distances (nR,) [m].
        spheres: the sphere clearances at configurations (self-collision, primitives), or
            ``None`` (interpreted ones are built where the OCP constrains pairs).
        points_entry: the test points' compiled kinematics, or ``None``.
        spheres_entry: the sphere clearances' compiled entry, or ``None``.
        clock: times the compiled kernels.
    """

    def __init__(
        self,
        problem: Problem,
        transcription: Transcription,
        positions: PointMap,
        d_min: np.ndarray,
        spheres: ClearanceMap | None,
        points_entry: CodegenEntry | None,
        spheres_entry: CodegenEntry | None,
        clock: NativeClock,
    ) -> None:
        self._positions, self._d_min, self._Ts = positions, d_min, problem.Ts
        self._tr = transcription
        self._constraint = problem.obstacles.mode.constraint  # a property: read once
        self._points_checked = self._constraint and len(d_min) > 0
        self._pairs = collision_clearances(transcription, spheres)
        self._no_obstacles = Obstacles.coerce(None)  # what the guard checks in cost modes
        # The guard's motion and the clamp, compiled (NumPy without a compiler: the same bits).
        robot, dv_max, lib = problem.robot, transcription.dv_max, kernels.library()
        times = brake_times(problem.Ts, GUARD_INSTANTS, BRAKE_SAMPLES)
        ramp = RampTimes.at(robot.j_max, problem.Ts, times[0])
        self._ramp_brake = kernels.RampBrake(ramp, dv_max, robot.v_max, times, lib, clock)
        self.clamp = kernels.Clamp(
            robot.q_min, robot.q_max, robot.v_max, problem.Ts, dv_max, lib, clock
        )
        #: The usual step's check in one C call, or ``None`` (see :meth:`_compiled_first`).
        self.first = self._compiled_first(points_entry, spheres_entry, clock)
        self.reset()

    def _compiled_first(
        self, points: CodegenEntry | None, spheres: CodegenEntry | None, clock: NativeClock
    ) -> GuardFirst | None:
        """The guard's usual step in one C call, where what it checks is compiled (the test
        points' kinematics in the constraint modes, the sphere clearances with self-collision
        or primitives): the same decision, and fixed-pose-obstacles' Python per step
        120 → 69 µs (docs/solvers-history.md, session 18). ``None`` where not."""
        if self._points_checked and points is None:
            return None
        columns = checked_columns(self._tr)
        extra = None
        if columns is not None:
            if spheres is None:
                return None
            size = self._tr.collision.bodies.clearances_fun.nnz_out(0)
            extra = Extra(spheres, size, columns)
        fk = points if self._points_checked else None
        return guard_first(self._ramp_brake.entry, fk, self._d_min, extra, clock)

    @property
    def may_check(self) -> bool:
        """Whether the guard has anything to check on some step: test points in a constraint
        mode (on the steps with obstacle points), or sphere pairs (on every step)."""
        return self._pairs is not None or self._points_checked

    @property
    def track_margin(self) -> float:
        """The room kept for the plant's tracking [m]: the largest shortfall of the last
        steps, fading by :data:`TRACKING_DECAY` a step."""
        return self._track_margin

    @property
    def expected(self) -> tuple[float, np.ndarray] | None:
        """``(t [s], q)``: where the last command leads the robot by the next step, or
        ``None``."""
        return self._expected

    def reset(self) -> None:
        """Forget the last command and the margin learned (a new start)."""
        self._expected: tuple[float, np.ndarray] | None = None
        self._track_margin = 0.0

    def forget_expected(self) -> None:
        """Another command than the last one moved the robot: no shortfall to measure."""
        self._expected = None

    def sent(self, t_next: float, q_next: np.ndarray) -> None:
        """The command sent leads the robot to ``q_next`` [rad or m] by ``t_next`` [s]."""
        self._expected = (t_next, q_next)

    def checks(self, obs: Obstacles) -> bool:
        """Whether the guard checks anything this step (else it passes the command)."""
        return self._pairs is not None or bool(self._constraint and len(obs))

    def expected_q(self, t: float) -> np.ndarray | None:
        """Where the last command should have taken the robot by ``t`` [s] (the stream's ramp,
        exactly), if it was the last step's; the guard keeps room for how much nearer than
        there the measured q is to anything it checks (the plant's tracking), the largest of
        the last steps, fading by :data:`TRACKING_DECAY`: 0 for a plant that follows the
        stream (the kinematic one)."""
        expected = self._expected
        if expected is None or abs(t - expected[0]) > 0.5 * self._Ts:
            return None
        return expected[1]

    def motion(self, q: np.ndarray, v_last: np.ndarray) -> Motion:
        """What the guard checks for a command ``v``: the servo stream's ramp from ``v_last``
        to ``v`` over the sample, then the hardest braking to rest the limits allow (so that
        braking stays a safe choice at the next step), at a few instants per sample."""
        return self._ramp_brake.motion(q, v_last)

    def arm(self, obs: Obstacles, t: float) -> bool:
        """Arm the compiled check for the usual step's call at ``t`` [s], as :meth:`__call__`
        would run it; whether it checks anything (else it is left as it was)."""
        if self._pairs is None and not (self._constraint and len(obs)):  # checks(), inline
            return False
        checked = obs if self._constraint else self._no_obstacles
        margin = TRACKING_DECAY * self._track_margin
        self.first.arm(self.expected_q(t), checked.points, margin, checked.velocities)
        return True

    def finish(self, checked: bool, ok: int, t_next: float, q_next: np.ndarray) -> None:
        """The usual step's call ended with a command: the margin after its check (where it
        checked, ``checked``, with ``ok`` its flag that every pair is clear), and where the
        command leads the robot by ``t_next`` [s] (``q_next`` [rad or m], as :meth:`sent`).
        One call: a step's Python is counted in µs."""
        margin = TRACKING_DECAY * self._track_margin
        self._track_margin = self.first.finish(ok) if checked else margin
        self._expected = (t_next, q_next)

    def __call__(
        self, v: np.ndarray, q: np.ndarray, last: np.ndarray, obs: Obstacles, t: float
    ) -> tuple[np.ndarray, float]:
        """The command ``v`` [rad/s or m/s] clamped and through the clearance guard, at the
        measured ``q`` after the command ``last``, among the obstacles ``obs`` at ``t`` [s];
        and the scale it applied. Keeps the guard's tracking margin. The braking stop too:
        α = 0 is the hardest braking."""
        v = self.clamp(v, q, last)
        margin, expected = TRACKING_DECAY * self._track_margin, self.expected_q(t)
        if not self.checks(obs):  # nothing to check
            self._track_margin = margin
            return v, 1.0
        first, checked = self.first, obs if self._constraint else self._no_obstacles
        check: Check | None = None

        def family(alpha: float) -> np.ndarray:  # the scaled command, clamped
            return self.clamp(alpha * v, q, last)

        if first is not None:
            quick = first(q, last, v, expected, checked.points, margin, checked.velocities)
            if quick is not None:  # the usual step: every pair clear now and along the motion
                self._track_margin = quick
                return v, 1.0
            check = _scaled_check(first, q, last, expected, checked, margin)
            clear_margin = first.clear_now
            if clear_margin is not None:  # clear now, not along v's motion: scale by C alone
                scaled = scale_by_check(family, check, clear_margin)
                if scaled is not None:
                    self._track_margin = scaled.margin
                    return scaled.v, scaled.scale
        guarded = guard_velocity(
            self._positions,
            self._d_min,
            checked,
            q,
            v,
            self._Ts,
            motion=self.motion(q, last),
            family=family,
            extra=self._pairs,
            margin=margin,
            expected=expected,
            check=check,
        )
        self._track_margin = guarded.margin
        return guarded.v, guarded.scale


def _scaled_check(
    first: GuardFirst,
    q: np.ndarray,
    last: np.ndarray,
    expected: np.ndarray | None,
    checked: Obstacles,
    margin: float,
) -> Check:
    """The guard's compiled first check as ``guard_velocity``'s ``check``: whether a scaled
    command's motion keeps every pair clear, from the same state (q, the last command, where
    the robot was expected, the points and the margin [m])."""
    points, velocities = checked.points, checked.velocities

    def check(u: np.ndarray) -> bool:
        return first(q, last, u, expected, points, margin, velocities, stop_early=True) is not None

    return check
