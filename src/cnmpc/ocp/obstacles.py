"""Obstacle points and how the OCP uses them (paper V-C, eq. 32–37)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from cnmpc._validate import as_array, positive, positive_int
from cnmpc.errors import InputError
from cnmpc.robot.test_point import TestPoint


class ObstacleMode(StrEnum):
    """How obstacles enter the OCP: not at all, as a barrier cost (34–36), as constraints (37),
    or both."""

    NONE = "none"
    COST = "cost"
    CONSTRAINT = "constraint"
    BOTH = "both"

    @property
    def cost(self) -> bool:
        return self in (ObstacleMode.COST, ObstacleMode.BOTH)

    @property
    def constraint(self) -> bool:
        return self in (ObstacleMode.CONSTRAINT, ObstacleMode.BOTH)

    @classmethod
    def parse(cls, value: str | ObstacleMode) -> ObstacleMode:
        try:
            return cls(value)
        except ValueError:
            raise InputError(
                f"obstacle mode must be one of {[m.value for m in cls]}, got {value!r}"
            ) from None


@dataclass(frozen=True, eq=False)
class ObstacleSettings:
    """Obstacle handling in the OCP.

    Attributes:
        mode: see :class:`ObstacleMode`.
        test_points: points on the robot; ``None`` takes the robot's defaults.
        slots: obstacle points per test point (K). Each step the K nearest obstacle points of
            each test point are passed to the solver, so the NLP keeps its size whatever the
            number of obstacles. With no more than K obstacles every pair is used, as in (35).
        barrier_margin: below ``s0 = barrier_margin·d_min²`` the barrier ``c/s``
            (``s = d² − d_min²``) continues as its 2nd-order Taylor polynomial at s0: C², finite,
            and still pushing outward inside the minimum distance.
        slack_weight: exact-penalty weight of the constraint slack [1/m²]; the constraints (37)
            are softened by one slack per stage so that the NLP stays feasible when the robot is
            already too close. With a large weight the slack is zero whenever (37) can hold.
    """

    mode: ObstacleMode = ObstacleMode.NONE
    test_points: tuple[TestPoint, ...] | None = None
    slots: int = 6
    barrier_margin: float = 0.05
    slack_weight: float = 1e4

    def __post_init__(self) -> None:
        object.__setattr__(self, "mode", ObstacleMode.parse(self.mode))
        positive_int("obstacles.slots", self.slots)
        positive("obstacles.barrier_margin", self.barrier_margin)
        positive("obstacles.slack_weight", self.slack_weight)
        if self.test_points is not None:
            object.__setattr__(self, "test_points", tuple(self.test_points))


@dataclass(frozen=True, eq=False)
class Obstacles:
    """Obstacle points measured at one instant.

    Attributes:
        points: positions (m, 3) [m] in the world frame; m may be 0.
        velocities: velocities (m, 3) [m/s], or ``None`` for static points. A moving point is
            predicted linearly over the horizon; a static one is held, as in the paper.
    """

    points: np.ndarray
    velocities: np.ndarray | None = None

    @classmethod
    def coerce(cls, value: object) -> Obstacles:
        """Accept an :class:`Obstacles`, an (m, 3) array-like, or ``None`` (no obstacles)."""
        if value is None:
            return cls(np.zeros((0, 3)))
        if isinstance(value, Obstacles):
            return value
        return cls(np.asarray(value, dtype=float) if _numeric(value) else value)

    def __post_init__(self) -> None:
        pts = np.asarray(self.points, dtype=float) if _numeric(self.points) else self.points
        if isinstance(pts, np.ndarray) and pts.size == 0:
            pts = np.zeros((0, 3))
        pts = as_array("obstacles", pts, (None, 3))
        object.__setattr__(self, "points", pts)
        if self.velocities is not None:
            vel = (
                np.asarray(self.velocities, dtype=float)
                if _numeric(self.velocities)
                else self.velocities
            )
            if isinstance(vel, np.ndarray) and vel.size == 0:
                vel = np.zeros((0, 3))
            vel = as_array("obstacle velocities", vel, (None, 3))
            if len(vel) != len(pts):
                raise InputError(
                    f"obstacle velocities must have one row per point ({len(pts)}), got {len(vel)}"
                )
            object.__setattr__(self, "velocities", vel)

    def __len__(self) -> int:
        return len(self.points)

    def at(self, dt: float) -> np.ndarray:
        """Predicted positions (m, 3) [m] after ``dt`` [s]."""
        return self.points if self.velocities is None else self.points + dt * self.velocities


def _numeric(value: object) -> bool:
    try:
        np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return False
    return True


def nearest_slots(
    robot_points: np.ndarray | None, obstacles: Obstacles, k: int, n_points: int | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Choose, for each test point, its ``k`` nearest obstacle points.

    Args:
        robot_points: test-point positions (h, nR, 3) [m] over the predicted horizon; distance is
            the minimum over those h instants, so a point the plan approaches is not missed.
            Only needed when there are more than k obstacle points.
        obstacles: the measured obstacle points.
        k: slots per test point.

    Returns:
        positions (nR, k, 3) [m], velocities (nR, k, 3) [m/s] and an activity mask (nR, k);
        unused slots are inactive.
    """
    n_r = robot_points.shape[1] if robot_points is not None else n_points
    if n_r is None:
        raise ValueError("nearest_slots needs robot_points or n_points")
    pos = np.zeros((n_r, k, 3))
    vel = np.zeros((n_r, k, 3))
    active = np.zeros((n_r, k))
    m = len(obstacles)
    if m == 0:
        return pos, vel, active
    v_all = np.zeros((m, 3)) if obstacles.velocities is None else obstacles.velocities
    if m <= k:
        pos[:, :m], vel[:, :m], active[:, :m] = obstacles.points, v_all, 1.0
        return pos, vel, active
    if robot_points is None:
        raise ValueError(f"{m} obstacle points for {k} slots: robot_points are needed to choose")
    # (h, nR, m) squared distances, minimum over the horizon.
    d2 = ((robot_points[:, :, None, :] - obstacles.points[None, None, :, :]) ** 2).sum(-1).min(0)
    idx = np.argpartition(d2, k - 1, axis=1)[:, :k]
    pos[:] = obstacles.points[idx]
    vel[:] = v_all[idx]
    active[:] = 1.0
    return pos, vel, active
