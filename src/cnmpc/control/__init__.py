"""The receding-horizon controller and its output."""

from cnmpc.control.command import Command, StepStatus
from cnmpc.control.controller import Controller

__all__ = ["Command", "Controller", "StepStatus"]
