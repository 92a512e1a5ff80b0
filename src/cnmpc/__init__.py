"""cnmpc: Cartesian nonlinear model predictive control of redundant manipulators around obstacles."""

from cnmpc.control import Command, Controller, StepStatus
from cnmpc.errors import CnmpcError, InputError
from cnmpc.ocp import ObstacleMode, Obstacles, ObstacleSettings, Problem, Weights
from cnmpc.robot import Joint, JointKind, RobotModel, TestPoint
from cnmpc.scenarios.files import LoadedScenario, dump_scenario, load_scenario
from cnmpc.scene import Box, HalfSpace, Scene, SphereObstacle
from cnmpc.sim import simulate
from cnmpc.tasks import Path, Pose, PoseTarget, Trajectory

__version__ = "0.1.0"

__all__ = [
    "Box",
    "CnmpcError",
    "Command",
    "Controller",
    "HalfSpace",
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
    "Scene",
    "SphereObstacle",
    "StepStatus",
    "TestPoint",
    "Trajectory",
    "Weights",
    "dump_scenario",
    "load_scenario",
    "simulate",
]
