"""The objects a scenario file describes, ready to change in Python and to run."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cnmpc.control import Controller
from cnmpc.ocp import ObstacleSettings, Problem, Weights
from cnmpc.ocp.obstacles import Obstacles
from cnmpc.robot import RobotModel
from cnmpc.scenarios.files.settings import ControllerSettings, RunSettings
from cnmpc.scenarios.scenario import Scenario, moving_obstacles, static_obstacles
from cnmpc.scene import Scene
from cnmpc.tasks import Task


@dataclass(frozen=True, eq=False)
class LoadedScenario:
    """A scenario file as cnmpc objects. Change one with :func:`dataclasses.replace`.

    Attributes:
        name: scenario name.
        robot: the kinematic chain (with an omnidirectional base if the file gives one).
        q0: start configuration [rad or m].
        task: a :class:`~cnmpc.PoseTarget`, :class:`~cnmpc.Trajectory` or :class:`~cnmpc.Path`.
        obstacles: obstacle points at t = 0 [m] and their velocities [m/s] (``None``: static).
        obstacle_settings: mode, test points (``None``: the robot's), slots, barrier margin,
            self-collision.
        scene: obstacle primitives (half-spaces, boxes, spheres).
        weights: cost weights.
        controller: Ts, Np, solver, solver options, path speed bounds.
        run: duration and tolerances.
        description: one line.
        paper: what the paper reports (built-in scenarios).
        robot_doc, task_doc: the file's ``[robot]`` (without ``q0``) and ``[task]`` tables, which
            :func:`~cnmpc.scenarios.files.dump_scenario` writes back: a robot or task object
            has no file form of its own, so replace these along with ``robot`` or ``task``.
    """

    name: str
    robot: RobotModel
    q0: np.ndarray
    task: Task
    obstacles: Obstacles
    obstacle_settings: ObstacleSettings
    weights: Weights
    controller: ControllerSettings
    run: RunSettings
    scene: Scene = field(default_factory=Scene)
    description: str = ""
    paper: str = ""
    robot_doc: Mapping[str, Any] = field(default_factory=dict, repr=False)
    task_doc: Mapping[str, Any] = field(default_factory=dict, repr=False)

    @property
    def steps(self) -> int:
        """Control steps in the run's duration."""
        return round(self.run.duration / self.controller.Ts)

    def problem(self) -> Problem:
        """The control problem."""
        c = self.controller
        return Problem(
            self.robot,
            self.task,
            Ts=c.Ts,
            horizon=c.Np,
            weights=self.weights,
            obstacles=self.obstacle_settings,
            v_theta_min=c.v_theta_min,
            v_theta_max=c.v_theta_max,
            scene=self.scene,
        )

    def obstacle_source(self) -> Callable[[float], Obstacles] | None:
        """``f(t) -> Obstacles`` for :func:`cnmpc.simulate`; ``None`` without obstacles."""
        obs = self.obstacles
        if len(obs) == 0 or self.obstacle_settings.mode.value == "none":
            return None
        if obs.velocities is None:
            return static_obstacles(obs.points)
        return moving_obstacles(obs.points, obs.velocities)

    def build_controller(self) -> Controller:
        """A controller for :meth:`problem` with the file's solver and options."""
        c = self.controller
        return Controller(
            self.problem(),
            solver=c.solver,
            solver_options=dict(c.solver_options),
            max_solve_time=c.max_solve_time,
            tracking_margin=c.tracking_margin or 0.0,
        )

    def scenario(self) -> Scenario:
        """The :class:`~cnmpc.scenarios.Scenario` that ``cnmpc run`` and ``run_scenario`` take."""
        return Scenario(
            self.name,
            self.description,
            self.problem(),
            np.asarray(self.q0, dtype=float),
            duration=self.run.duration,
            obstacles=self.obstacle_source(),
            position_tol=self.run.position_tol,
            orientation_tol=self.run.orientation_tol,
            servo_rate=self.run.servo_rate,
            solver=self.controller.solver,
            solver_options=dict(self.controller.solver_options),
            max_solve_time=self.controller.max_solve_time,
            tracking_margin=self.controller.tracking_margin,
            paper=self.paper,
        )
