"""The optimal control problem: its description, weights, obstacles and transcription."""

from cnmpc.ocp.obstacles import ObstacleMode, Obstacles, ObstacleSettings
from cnmpc.ocp.problem import Problem
from cnmpc.ocp.transcription import Transcription, transcribe
from cnmpc.ocp.weights import Weights

__all__ = [
    "ObstacleMode",
    "ObstacleSettings",
    "Obstacles",
    "Problem",
    "Transcription",
    "Weights",
    "transcribe",
]
