"""Robot models: generic serial chains from DH tables or URDF files."""

from cnmpc.robot.joint import Joint, JointKind
from cnmpc.robot.model import RobotModel
from cnmpc.robot.test_point import TestPoint

__all__ = ["Joint", "JointKind", "RobotModel", "TestPoint"]
