"""Clearance between the robot's test points and obstacle points, between its collision
spheres, and between its spheres and the scene's primitives."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cnmpc.ocp.collision_bodies import Bodies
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


def collision_clearance(bodies: Bodies, q: np.ndarray) -> tuple[float, float]:
    """The smallest self clearance ``‖c_a − c_b‖ − R_ab`` over every pair of the collision
    model, and the smallest ``d(c_i, primitive) − R_i`` over the scene, at ``q`` [m]; +inf
    when there is nothing to compare."""
    if not len(bodies.pairs) and not len(bodies.scene):
        return float("inf"), float("inf")
    C = bodies.centres(q)
    own, scene = bodies.self_clearances(C), bodies.scene_clearances(C)
    return (
        float(own.min()) if own.size else float("inf"),
        float(scene.min()) if scene.size else float("inf"),
    )
