"""Cartesian tasks: a pose target, a trajectory y_t(t), a path y_p(θ)."""

from cnmpc.tasks.path import Path
from cnmpc.tasks.pose import Pose
from cnmpc.tasks.pose_target import PoseTarget
from cnmpc.tasks.trajectory import Trajectory

Task = PoseTarget | Trajectory | Path

__all__ = ["Path", "Pose", "PoseTarget", "Task", "Trajectory"]
