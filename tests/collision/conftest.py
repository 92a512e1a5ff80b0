"""Fixtures of the collision tests: the example-robot-data arms and their URDF chains."""

from __future__ import annotations

from typing import NamedTuple

import pytest

from cnmpc import robots
from cnmpc.collision.geometry import LinkGeometry, link_geometry
from cnmpc.robot.example_data import example_robot_urdf
from cnmpc.robot.urdf_read import UrdfChain, read_chain


class Arm(NamedTuple):
    chain: UrdfChain
    geometry: tuple[LinkGeometry, ...]


def _arm(urdf: str, tip: str) -> Arm:
    chain = read_chain(example_robot_urdf(urdf), tip)
    return Arm(chain, link_geometry(chain))


@pytest.fixture(scope="session")
def panda_arm() -> Arm:
    return _arm(robots.PANDA_URDF, "panda_hand_tcp")


@pytest.fixture(scope="session")
def xarm_arm() -> Arm:
    return _arm(robots.XARM7_URDF, "link7")
