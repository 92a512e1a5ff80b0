"""cnmpc: Cartesian nonlinear model predictive control of redundant manipulators around obstacles."""

from cnmpc.control import Command, Controller, StepStatus
from cnmpc.errors import CnmpcError, InputError
from cnmpc.ocp import ObstacleMode, Obstacles, ObstacleSettings, Problem, Weights
from cnmpc.robot import Joint, JointKind, RobotModel, TestPoint
from cnmpc.scenarios.files import LoadedScenario, dump_scenario, load_scenario
from cnmpc.sim import simulate
from cnmpc.tasks import Path, Pose, PoseTarget, Trajectory

__version__ = "0.1.0"

__all__ = [
    "CnmpcError",
    "Command",
    "Controller",
    "InputError",
    "Joint",
    "JointKind",
    "LoadedScenario",
    "ObstacleMode",
    "ObstacleSettings",
    "Obstacles",
    "Path",
    "Pose",
    "PoseTarget",
    "Problem",
    "RobotModel",
    "StepStatus",
    "TestPoint",
    "Trajectory",
    "Weights",
    "dump_scenario",
    "load_scenario",
    "simulate",
]
