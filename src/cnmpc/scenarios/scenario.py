"""A scenario: a problem, a start, a duration and what counts as success."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cnmpc.ocp.obstacles import Obstacles
from cnmpc.ocp.problem import Problem
from cnmpc.servo import SERVO_RATE


@dataclass(frozen=True, eq=False)
class Scenario:
    """Everything a closed-loop run needs.

    Attributes:
        name: registry name, e.g. ``"fixed-pose"``.
        description: one line for ``cnmpc scenarios``.
        problem: the control problem.
        q0: start configuration [rad or m].
        duration: simulated time [s].
        obstacles: ``f(t) -> Obstacles`` [m]; ``None`` for none.
        position_tol: final position error counted as reached [m].
        orientation_tol: final orientation error counted as reached [rad].
        solver: default backend.
        solver_options: options for that backend (merged over the runner's defaults).
        max_solve_time: time budget per step [ms] for the controller; ``None`` or
            ``math.inf``: none (:mod:`cnmpc.control.budget`).
        servo_rate: rate of the set-point stream that carries each command to the plant [Hz].
        tracking_margin: room for the plant's tracking error [m] for the controller
            (``Controller(tracking_margin=…)``); ``None``: the plant's own.
        paper: what the paper reports for it (for ``cnmpc reproduce``).
    """

    name: str
    description: str
    problem: Problem
    q0: np.ndarray
    duration: float
    obstacles: Callable[[float], Obstacles] | None = None
    position_tol: float = 1e-3
    orientation_tol: float = 1e-2
    solver: str = "ipopt"
    solver_options: Mapping[str, Any] = field(default_factory=dict)
    max_solve_time: float | None = None
    paper: str = ""
    notes: tuple[str, ...] = field(default_factory=tuple)
    servo_rate: float = SERVO_RATE
    tracking_margin: float | None = None

    @property
    def steps(self) -> int:
        """Control steps in ``duration``."""
        return round(self.duration / self.problem.Ts)


def static_obstacles(points: np.ndarray) -> Callable[[float], Obstacles]:
    """An obstacle source that returns the same points (m, 3) [m] at every time."""
    obs = Obstacles(np.asarray(points, dtype=float))
    return lambda t: obs


def moving_obstacles(points: np.ndarray, velocities: np.ndarray) -> Callable[[float], Obstacles]:
    """An obstacle source for points (m, 3) [m] at t = 0 moving at constant velocities
    (m, 3) [m/s]: at time t they are at ``points + t·velocities``."""
    p0 = Obstacles(np.asarray(points, dtype=float), np.asarray(velocities, dtype=float))
    return lambda t: Obstacles(p0.points + t * p0.velocities, p0.velocities)
