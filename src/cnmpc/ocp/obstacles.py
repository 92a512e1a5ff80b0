"""Obstacle points and how the OCP uses them (paper V-C, eq. 32–37)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from cnmpc import limits
from cnmpc._validate import as_array, in_range, int_in_range
from cnmpc.errors import InputError
from cnmpc.ocp.point_distances import nearest_k
from cnmpc.robot.test_point import TestPoint

#: Extra distances kept around the robot's spheres (self_margin, scene_d_min) [m].
CLEARANCE = limits.Range(0.0, 100.0, "m")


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
            0: no obstacle points (a scene of primitives only, or self-collision alone): the
            NLP has no point rows, and a step given points is an error.
        barrier_margin: below ``s0 = barrier_margin·d_min²`` the barrier ``c/s``
            (``s = d² − d_min²``) continues as its 2nd-order Taylor polynomial at s0: C², finite,
            and still pushing outward inside the minimum distance.
        slack_weight: exact-penalty weight of the constraint slack [1/m²]; the constraints (37)
            are softened by one slack per stage so that the NLP stays feasible when the robot is
            already too close. With a large weight the slack is zero whenever (37) can hold.
        self_collision: keep the robot's collision spheres apart, ``‖c_a − c_b‖ ≥ r_a + r_b +
            self_margin`` for the pairs of its collision model, as constraints in every mode
            (no barrier); no effect on a robot without a model.
        self_margin: extra distance between the surfaces of two spheres of a pair [m].
        self_slots: sphere pairs per stage in the NLP: each step the ones that come nearest
            over the predicted motion (as ``slots``, ``ocp/collision_bodies.py``).
        scene_d_min: minimum distance from a collision sphere's surface to a scene primitive
            [m] (test points, on robots without a collision model, keep their own d_min).
        scene_slots: robot spheres per primitive and stage in the NLP, the nearest ones.
        collision_c: weight of the barrier terms of the scene's primitives [m²] (cost modes).
    """

    mode: ObstacleMode = ObstacleMode.NONE
    test_points: tuple[TestPoint, ...] | None = None
    slots: int = 6
    barrier_margin: float = 0.05
    slack_weight: float = 1e4
    self_collision: bool = True
    self_margin: float = 0.01
    self_slots: int = 8
    scene_d_min: float = 0.05
    scene_slots: int = 4
    collision_c: float = 0.01

    def __post_init__(self) -> None:
        object.__setattr__(self, "mode", ObstacleMode.parse(self.mode))
        if not isinstance(self.self_collision, bool):
            raise InputError(
                f"obstacles.self_collision must be true or false, got {self.self_collision!r}"
            )
        in_range("obstacles.self_margin", self.self_margin, CLEARANCE)
        int_in_range("obstacles.self_slots", self.self_slots, limits.SLOTS)
        in_range("obstacles.scene_d_min", self.scene_d_min, CLEARANCE)
        int_in_range("obstacles.scene_slots", self.scene_slots, limits.SLOTS)
        in_range("obstacles.collision_c", self.collision_c, limits.POSITIVE_WEIGHT)
        int_in_range("obstacles.slots", self.slots, limits.POINT_SLOTS)
        in_range("obstacles.barrier_margin", self.barrier_margin, limits.BARRIER_MARGIN)
        in_range("obstacles.slack_weight", self.slack_weight, limits.POSITIVE_WEIGHT)
        if self.test_points is not None:
            if not isinstance(self.test_points, list | tuple):
                raise InputError(
                    "obstacles.test_points must be a sequence of cnmpc.TestPoint or None, "
                    f"got {type(self.test_points).__name__}"
                )
            for tp in self.test_points:
                if not isinstance(tp, TestPoint):
                    raise InputError(
                        f"obstacles.test_points must hold cnmpc.TestPoint, got {type(tp).__name__}"
                    )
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
        if value is None:  # one shared instance: checking a new one cost 13 µs a control step
            return _NONE
        if isinstance(value, Obstacles):
            return value
        return cls(np.asarray(value, dtype=float) if _numeric(value) else value)

    def __post_init__(self) -> None:
        pts = np.asarray(self.points, dtype=float) if _numeric(self.points) else self.points
        if isinstance(pts, np.ndarray) and pts.size == 0:
            pts = np.zeros((0, 3))
        pts = as_array("obstacles", pts, (None, 3), limits.COORDINATE)
        object.__setattr__(self, "points", pts)
        if self.velocities is not None:
            vel = (
                np.asarray(self.velocities, dtype=float)
                if _numeric(self.velocities)
                else self.velocities
            )
            if isinstance(vel, np.ndarray) and vel.size == 0:
                vel = np.zeros((0, 3))
            vel = as_array("obstacle velocities", vel, (None, 3), limits.VELOCITY_COMPONENT)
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


#: No obstacle points (its arrays hold nothing to change).
_NONE = Obstacles(np.zeros((0, 3)))


def nearest_slots(
    robot_points: np.ndarray | None,
    obstacles: Obstacles,
    k: int,
    n_points: int | None = None,
    dt: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Choose, for each test point, its ``k`` nearest obstacle points over the predicted motion.

    Soundness: with ``D_ij = min_s ‖p_i(s) − o_j(s)‖`` over the stages s = 0..h−1 of the
    predicted motion (obstacles moved by their velocities), test point i gets the k points of
    smallest ``D_ij``. Any point j left out has ``D_ij ≥ D_i(k)`` (the k-th smallest), so at
    *every* stage it is at least as far from the test point as the k-th chosen point is at its
    closest: no point outside the slots is nearer than the slots' farthest at any stage of the
    predicted motion. The guarantee is about the predicted motion (the shifted last plan, whose
    stage 0 is the measurement); the choice is made again every step, from the new measurement
    and plan, so a plan that swerves towards a left-out point has it chosen next step.

    Cost: O(h·nR·m) in NumPy, every pair differenced at every stage (measured faster than a
    ``scipy.spatial.cKDTree`` up to ~1000 points and h ≈ 80, docs/benchmarks.md); O(nR·m)
    plus the pairs that can be chosen in C, for clouds (:func:`nearest_k`).

    Args:
        robot_points: test-point positions (h, nR, 3) [m] over the predicted horizon, stage 0
            first. Only needed when there are more than k obstacle points.
        obstacles: the measured obstacle points.
        k: slots per test point.
        n_points: number of test points nR when ``robot_points`` is ``None``.
        dt: time between predicted stages [s], to move obstacle points by their velocities.

    Returns:
        positions (nR, k, 3) [m], velocities (nR, k, 3) [m/s] and an activity mask (nR, k);
        unused slots are inactive. A test point's slots go nearest first (ties by the
        points' order).
    """
    n_r = robot_points.shape[1] if robot_points is not None else n_points
    if n_r is None:
        raise ValueError("nearest_slots needs robot_points or n_points")
    slots = np.empty((n_r, k, 7))
    write_slots(slots, robot_points, obstacles, dt, far=0.0)
    return slots[..., 0:3], slots[..., 3:6], slots[..., 6]


def write_slots(
    slots: np.ndarray,
    robot_points: np.ndarray | None,
    obstacles: Obstacles,
    dt: float = 0.0,
    far: float = 0.0,
) -> None:
    """:func:`nearest_slots` written into ``slots`` (nR, k, 7) in place: each slot's position
    [m], velocity [m/s] and activity (1.0 or 0.0); an unused slot's position is ``far`` in
    every coordinate [m] (the parameter vector parks them far away). In place, and with the
    usual scene's few points copied to every test point at once, as the controller packs its
    parameters each step: fixed-pose-obstacles' packing took 9.0 µs with the arrays of
    :func:`nearest_slots`, 4.8 µs so (3.0 of them here)."""
    k, m = slots.shape[1], len(obstacles)
    vel = obstacles.velocities
    if m <= k:  # every point in every test point's slots, in order
        slots[:, :m, 0:3] = obstacles.points
        slots[:, :m, 3:6] = 0.0 if vel is None else vel
        slots[:, :m, 6] = 1.0
        slots[:, m:, 0:3] = far
        slots[:, m:, 3:] = 0.0
        return
    if robot_points is None:
        raise ValueError(f"{m} obstacle points for {k} slots: robot_points are needed to choose")
    idx = nearest_k(np.asarray(robot_points, dtype=float), obstacles, dt, k)  # nearest first
    slots[..., 0:3] = obstacles.points[idx]
    slots[..., 3:6] = 0.0 if vel is None else vel[idx]
    slots[..., 6] = 1.0


def slot_clearances(
    robot_points: np.ndarray, slots: np.ndarray, d_min: np.ndarray, dt: float
) -> np.ndarray:
    """Each test point's clearance ``‖p_i(s) − o(s)‖ − d_min,i`` (h, nR, K) [m] from each of
    its obstacle slots over the stages s = 0..h−1 of a plan, the points moved by ``s·dt``
    times their velocities, as the OCP's rows (37) see them.

    Args:
        robot_points: test-point positions (h, nR, 3) [m] along the plan, stage 0 first.
        slots: the packed slot block (nR, K, 7): position [m], velocity [m/s], activity.
        d_min: the test points' minimum distances (nR,) [m].
        dt: time between stages [s].
    """
    s = dt * np.arange(len(robot_points))[:, None, None, None]
    o = slots[None, :, :, 0:3] + s * slots[None, :, :, 3:6]  # (h, nR, K, 3)
    return np.linalg.norm(robot_points[:, :, None, :] - o, axis=-1) - d_min[None, :, None]
