"""Controller and run settings of a scenario file, as typed objects."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from cnmpc import limits
from cnmpc._validate import in_range, int_in_range
from cnmpc.errors import InputError
from cnmpc.servo import SERVO_RATE


@dataclass(frozen=True)
class ControllerSettings:
    """How the MPC is set up.

    Attributes:
        Ts: sample time [s].
        Np: prediction horizon [steps].
        solver: backend name.
        solver_options: options passed to the backend (read-only mapping).
        v_theta_min, v_theta_max: path speed bounds [m/s] (path tasks).
        max_solve_time: time budget per step [ms] (``Controller(max_solve_time=…)``); ``None``
            or ``inf``: none.
        tracking_margin: room for the plant's tracking error [m]
            (``Controller(tracking_margin=…)``); ``None``: the plant's own (0 for a robot
            built by :meth:`~cnmpc.scenarios.files.loaded.LoadedScenario.build_controller`).
    """

    Ts: float = 0.1
    Np: int = 10
    solver: str = "ipopt"
    solver_options: Mapping[str, Any] = field(default_factory=dict)
    v_theta_min: float = 0.0
    v_theta_max: float = 0.5
    max_solve_time: float | None = None
    tracking_margin: float | None = None

    def __post_init__(self) -> None:
        in_range("controller.Ts", self.Ts, limits.SAMPLE_TIME)
        int_in_range("controller.Np", self.Np, limits.HORIZON)
        if not isinstance(self.solver, str):
            raise InputError(f"controller.solver must be a string, got {self.solver!r}")
        in_range("controller.v_theta_min", self.v_theta_min, limits.SPEED)
        in_range("controller.v_theta_max", self.v_theta_max, limits.VELOCITY)
        if self.max_solve_time is not None:
            in_range("controller.max_solve_time", self.max_solve_time, limits.SOLVE_BUDGET)
        if self.tracking_margin is not None:
            in_range("controller.tracking_margin", self.tracking_margin, limits.ROOM)
        object.__setattr__(self, "solver_options", MappingProxyType(dict(self.solver_options)))


@dataclass(frozen=True)
class RunSettings:
    """The closed-loop run and what counts as success.

    Attributes:
        duration: simulated time [s].
        position_tol: final position error counted as reached [m].
        orientation_tol: final orientation error counted as reached [rad].
        servo_rate: rate of the set-point stream that carries each command to the plant [Hz].
    """

    duration: float
    position_tol: float = 1e-3
    orientation_tol: float = 1e-2
    servo_rate: float = SERVO_RATE

    def __post_init__(self) -> None:
        in_range("run.duration", self.duration, limits.DURATION)
        in_range("run.position_tol", self.position_tol, limits.TOLERANCE)
        in_range("run.orientation_tol", self.orientation_tol, limits.TOLERANCE)
        in_range("run.servo_rate", self.servo_rate, limits.SERVO_RATE)
