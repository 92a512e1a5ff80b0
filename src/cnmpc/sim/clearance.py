"""Clearance between the robot's test points and obstacle points."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cnmpc.robot import RobotModel, TestPoint


def clearances(
    robot: RobotModel, q: np.ndarray, points: Sequence[TestPoint], obstacles: np.ndarray
) -> np.ndarray:
    """``d_ij − d_min,i`` (nR, m) [m] for every test point i and obstacle point j at ``q``."""
    if len(points) == 0 or len(obstacles) == 0:
        return np.zeros((len(points), len(obstacles)))
    P = robot.test_point_positions(q, points)
    d = np.linalg.norm(P[:, None, :] - obstacles[None, :, :], axis=-1)
    return d - np.array([p.d_min for p in points])[:, None]


def clearance(
    robot: RobotModel, q: np.ndarray, points: Sequence[TestPoint], obstacles: np.ndarray
) -> float:
    """The smallest ``d − d_min`` [m] at ``q``; +inf when there is nothing to compare."""
    c = clearances(robot, q, points, obstacles)
    return float(c.min()) if c.size else float("inf")
