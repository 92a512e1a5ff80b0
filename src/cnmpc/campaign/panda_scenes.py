"""Random Panda scenes for the campaign: its own shape and primitives instead of points.

The Franka Panda (27 fitted spheres, 114 SRDF pairs; self-collision on, as by default) starts
from a random configuration and goes to the tool pose of another, past one primitive: a box
beside the tool's straight way or a wall (a vertical half-space) just beyond the arm's reach
at both ends.

Choices, and why:

* About two targets in five (:data:`NEAR_FRACTION`) are drawn near the robot's own body
  (the tool within :data:`NEAR_RADIUS` of the base column), where the way there may pass
  through its own links (as in the ``panda-self-collision`` scenario).
* Start and goal configurations keep every sphere pair :data:`SELF_MARGIN` beyond its
  ``r_a + r_b + self_margin`` and every sphere above the base's mounting plane (z = 0), so a
  collision at step 0 or an unreachable goal would be the scene's, not the controller's.
* Primitives are placed :data:`~cnmpc.campaign.scenes.START_MARGIN` or more outside every
  sphere's ``r + scene_d_min`` at the start and at the goal configuration.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from cnmpc.ocp import ObstacleSettings, Problem, Weights
from cnmpc.ocp.collision_bodies import Bodies, collision_bodies
from cnmpc.robot import RobotModel
from cnmpc.scene import Box, HalfSpace, signed_distance
from cnmpc.scene.scene import Primitive
from cnmpc.tasks import Pose, PoseTarget

NEAR_FRACTION = 0.4
NEAR_RADIUS = 0.35  # [m] from the base's z axis: "near its body"
NEAR_HEIGHT = (0.05, 0.7)  # [m] tool heights of near targets
SELF_MARGIN = 0.01  # [m] beyond every pair's required distance at start and goal
ARM_STEP = 0.8  # [rad] largest joint offset of a (not near) goal from the start
BOX_HALF = (0.03, 0.12)  # [m] range of a box's half extents
BOX_GAP = (0.05, 0.25)  # [m] beyond the box's half diagonal, beside the tool's way
WALL_GAP = (0.0, 0.1)  # [m] beyond the farthest sphere's R at start and goal
#: The Panda scenarios' weights (panda-table, panda-self-collision).
WEIGHTS = Weights(Qv=1.0, Qq=0.01, Qe=1000.0, Re=10000.0)
ATTEMPTS = 200


class PandaDraw(NamedTuple):
    """What :func:`draw_panda` drew.

    Attributes:
        q0: start configuration [rad].
        q_goal: configuration whose tool pose is the target [rad].
        near: the target was drawn near the robot's body.
        primitives: the scene (one box or one wall; empty if none could be placed).
    """

    q0: np.ndarray
    q_goal: np.ndarray
    near: bool
    primitives: tuple[Primitive, ...]


def panda_bodies(robot: RobotModel) -> Bodies:
    """The Panda's spheres and pairs as the OCP's checks see them (default margins)."""
    problem = Problem(robot, PoseTarget(Pose.from_matrix(np.eye(4))), obstacles=ObstacleSettings())
    return collision_bodies(problem)


def draw_panda(
    rng: np.random.Generator, robot: RobotModel, bodies: Bodies, start_margin: float
) -> PandaDraw:
    """A start, a goal configuration (near the body with probability :data:`NEAR_FRACTION`)
    and one primitive, clear by ``start_margin`` [m] at both ends."""

    def start() -> np.ndarray:
        return rng.uniform(0.7 * robot.q_min, 0.7 * robot.q_max)

    def step() -> np.ndarray:
        dq = rng.uniform(-ARM_STEP, ARM_STEP, robot.n_joints)
        return np.clip(q0 + dq, 0.9 * robot.q_min, 0.9 * robot.q_max)

    q0 = _draw_clear(robot, bodies, start)
    near = bool(rng.random() < NEAR_FRACTION)
    q_goal = _draw_near(rng, robot, bodies) if near else _draw_clear(robot, bodies, step)
    a, b = robot.fk(q0)[:3, 3], robot.fk(q_goal)[:3, 3]
    if rng.random() < 0.5:
        prim = _draw_box(rng, bodies, [q0, q_goal], a, b, start_margin)
    else:
        prim = _draw_wall(rng, bodies, [q0, q_goal], start_margin)
    return PandaDraw(q0, q_goal, near, () if prim is None else (prim,))


def is_clear(robot: RobotModel, bodies: Bodies, q: np.ndarray) -> bool:
    """Every pair :data:`SELF_MARGIN` beyond its required distance and every moving sphere
    above z = 0 at ``q``."""
    C = bodies.centres(q)
    idx = bodies.scene_bodies
    above = C[idx, 2] > robot.collision.radii()[idx]
    return bool(bodies.self_clearances(C).min() >= SELF_MARGIN and above.all())


def _draw_clear(robot: RobotModel, bodies: Bodies, draw: Callable[[], np.ndarray]) -> np.ndarray:
    """``draw()`` until :func:`is_clear` (the last draw, clipped to the limits, if none is)."""
    for _ in range(ATTEMPTS):
        q = draw()
        if is_clear(robot, bodies, q):
            return q
    return np.clip(draw(), robot.q_min, robot.q_max)


def _draw_near(rng: np.random.Generator, robot: RobotModel, bodies: Bodies) -> np.ndarray:
    """A clear configuration whose tool is within :data:`NEAR_RADIUS` of the base column."""

    def near() -> np.ndarray:
        for _ in range(ATTEMPTS):
            q = rng.uniform(0.9 * robot.q_min, 0.9 * robot.q_max)
            p = robot.fk(q)[:3, 3]
            if np.hypot(p[0], p[1]) < NEAR_RADIUS and NEAR_HEIGHT[0] < p[2] < NEAR_HEIGHT[1]:
                return q
        return q

    return _draw_clear(robot, bodies, near)


def _scene_clear(bodies: Bodies, prim: Primitive, Q: list[np.ndarray], margin: float) -> bool:
    idx = bodies.scene_bodies
    for q in Q:
        C = bodies.centres(q)[idx]
        if (signed_distance(prim, C) - bodies.scene_R[idx]).min() < margin:
            return False
    return True


def _draw_box(
    rng: np.random.Generator,
    bodies: Bodies,
    Q: list[np.ndarray],
    a: np.ndarray,
    b: np.ndarray,
    margin: float,
) -> Box | None:
    """An axis-aligned box beside the tool's straight way from ``a`` to ``b`` [m]."""
    way = b - a
    for _ in range(50):
        half = rng.uniform(*BOX_HALF, 3)
        side = rng.normal(size=3)
        side -= side @ way / max(way @ way, 1e-12) * way  # across the way
        if np.linalg.norm(side) < 1e-6:
            continue
        side /= np.linalg.norm(side)
        gap = np.linalg.norm(half) + rng.uniform(*BOX_GAP)
        box = Box(a + rng.uniform(0.2, 0.8) * way + gap * side, half)
        if _scene_clear(bodies, box, Q, margin):
            return box
    return None


def _draw_wall(
    rng: np.random.Generator, bodies: Bodies, Q: list[np.ndarray], margin: float
) -> HalfSpace:
    """A vertical wall just beyond the farthest sphere, in a random horizontal direction u,
    at the configurations ``Q``: the solid ``u·x ≥ D``."""
    yaw = rng.uniform(-np.pi, np.pi)
    u = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    idx = bodies.scene_bodies
    reach = max(float((bodies.centres(q)[idx] @ u + bodies.scene_R[idx]).max()) for q in Q)
    D = reach + margin + rng.uniform(*WALL_GAP)
    return HalfSpace(-u, -D)  # normal into free space: −u·x ≥ −D
