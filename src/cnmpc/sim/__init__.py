"""Closed-loop simulation: plants, the runner and its log."""

from cnmpc.sim.log import RunLog
from cnmpc.sim.plant import KinematicPlant, Plant
from cnmpc.sim.plants import PlantSpec, available_plants, make_plant
from cnmpc.sim.realtime import (
    DelayCompensatedController,
    PlantIO,
    RealtimeReport,
    RobotIO,
    run_realtime,
)
from cnmpc.sim.runner import simulate

__all__ = [
    "DelayCompensatedController",
    "KinematicPlant",
    "Plant",
    "PlantIO",
    "PlantSpec",
    "RealtimeReport",
    "RobotIO",
    "RunLog",
    "available_plants",
    "make_plant",
    "run_realtime",
    "simulate",
]
