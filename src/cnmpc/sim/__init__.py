"""Closed-loop simulation: plants, the runner and its log."""

from cnmpc.sim.log import RunLog
from cnmpc.sim.plant import KinematicPlant, Plant
from cnmpc.sim.runner import simulate

__all__ = ["KinematicPlant", "Plant", "RunLog", "simulate"]
