"""What one control step returns."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np


class StepStatus(StrEnum):
    """How the command of a step was obtained."""

    SOLVED = "solved"  # the solver converged
    FALLBACK = "fallback"  # solver failed or was late: next velocity of the previous plan
    STOPPING = "stopping"  # no valid plan left: decelerating to a stop
    GUARDED = "guarded"  # solved, but scaled down so that no test point enters a d_min


@dataclass(frozen=True, eq=False)
class Command:
    """The receding-horizon output of :meth:`Controller.step`.

    Attributes:
        v: joint velocities to apply now, ``v*(0)`` [rad/s or m/s], finite and within limits.
        q_next: predicted joint positions after one sample, ``q(1) = q + Ts·(v_last + v)/2``
            (the servo stream ramps from the last command to this one over the sample).
        status: see :class:`StepStatus`.
        solver_status: the backend's own status text.
        solve_time_ms: wall time of the whole step [ms]: ``Controller.step()`` from entry to
            return (input checks, warm start, parameters, solver, command).
        iterations: solver iterations.
        q_pred: predicted joint trajectory (Np+1, n), ``q(0..Np)``.
        v_pred: predicted velocities (Np, n).
        theta, v_theta: path parameter θ(0) and its velocity v_θ(0) (path tasks, else None).
        platform_velocity: for a mobile robot, (v_x, v_y, v_yaw) in the platform frame (38).
        feedback_time_ms: for a backend split into preparation and feedback (``rti``), the part
            of the step that needs the measured state [ms]: bounds from q, the QP, the command.
            The preparation (linearisation at the shifted guess) needs only the previous plan,
            the time and the obstacles, so a real-time loop runs it before the measurement:
            this is the measurement-to-command latency. ``None`` for other backends.
        compiled_time_ms: for ``rti``, the part of the step inside its linearisations' and
            QPs' calls [ms]. ``None`` for other backends.
        kernel_time_ms: the part inside the controller's and the backend's small compiled
            kernels [ms]: the bounds, the clamp, the guard's chain and motions, the reference
            rows, the kinematics along a plan, the obstacle-row screening, and the rest of
            the usual step's one C call (``control/usual_step.c``). What is left of
            ``solve_time_ms`` after both is Python (with a few C routines called among the
            NumPy: the dense clouds' point distances).
    """

    v: np.ndarray
    q_next: np.ndarray
    status: StepStatus
    solver_status: str
    solve_time_ms: float
    iterations: int
    q_pred: np.ndarray
    v_pred: np.ndarray
    theta: float | None = None
    v_theta: float | None = None
    platform_velocity: np.ndarray | None = None
    feedback_time_ms: float | None = None
    compiled_time_ms: float | None = None
    kernel_time_ms: float = 0.0

    @property
    def ok(self) -> bool:
        """True when the solver produced this command (possibly scaled by the guard)."""
        return self.status in (StepStatus.SOLVED, StepStatus.GUARDED)
