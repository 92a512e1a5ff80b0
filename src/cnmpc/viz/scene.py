"""What the viewer draws, independent of the 3-D library: rigid bodies fixed in link frames
(URDF meshes, or capsules along the links),
test-point spheres, obstacles, the reference and the predicted end-effector path.

A :class:`Scene` is the static part (shapes, radii, the reference line); a :class:`Frame` is
one control step (link poses, sphere centres, obstacles, prediction). A :class:`Replay` is a
scene with the frames of a whole run, built from a :class:`~cnmpc.sim.log.RunLog`.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from cnmpc.errors import InputError
from cnmpc.ocp.problem import Problem
from cnmpc.robot import RobotModel, TestPoint
from cnmpc.robot.joint import JointKind
from cnmpc.sim.log import RunLog
from cnmpc.tasks import Path as PathTask
from cnmpc.tasks import PoseTarget, Trajectory
from cnmpc.viz import style
from cnmpc.viz.bodies import Body, Box, Capsule, Mesh

_MIN_SEGMENT = 1e-3  # shorter link segments are not drawn [m]
_REFERENCE_SAMPLES = 300

__all__ = [
    "Body",
    "Box",
    "Capsule",
    "Frame",
    "Mesh",
    "Replay",
    "Scene",
    "build_scene",
    "frame_at",
    "link_capsules",
    "platform_box",
    "reference_points",
    "replay_from_log",
]


@dataclass(frozen=True, eq=False)
class Scene:
    """The static part of a view.

    Attributes:
        title: shown in the viewer.
        bodies: the robot's shapes.
        radii: test-point sphere radii d_min (P,) [m].
        reference: the reference path (M, 3) [m]: a line, or one point for a pose target.
        target: the target pose (4×4) of a pose task, else None.
        trace: the end effector's actual path over the run (k, 3) [m], or empty.
    """

    title: str
    bodies: tuple[Body, ...]
    radii: np.ndarray
    reference: np.ndarray
    target: np.ndarray | None = None
    trace: np.ndarray | None = None


class Frame(NamedTuple):
    """One control step.

    Attributes:
        t: time [s].
        links: world poses of every link frame (n + 2, 4, 4) [m].
        points: test-point centres (P, 3) [m].
        obstacles: obstacle points (m, 3) [m].
        predicted: predicted end-effector positions over the horizon (Np + 1, 3) [m].
    """

    t: float
    links: np.ndarray
    points: np.ndarray
    obstacles: np.ndarray
    predicted: np.ndarray


@dataclass(frozen=True, eq=False)
class Replay:
    """A scene and the frames of one run; ``dt`` is the step [s]."""

    scene: Scene
    frames: tuple[Frame, ...]
    dt: float


def _along_z(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """4×4 pose at the midpoint of a→b whose z axis points from a to b."""
    z = (b - a) / np.linalg.norm(b - a)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    T[:3, 3] = (a + b) / 2.0
    return T


def link_capsules(
    robot: RobotModel, q: np.ndarray, radius: float = style.LINK_RADIUS, skip: Sequence[int] = ()
) -> tuple[Capsule, ...]:
    """Capsules along the chain between successive joint origins and link frame origins.

    Joint i's segments run from its origin (parent frame · placement) to its link frame and on
    to the next joint's origin (or the tool); both are rigid in link i's frame for a revolute
    joint, so each capsule is fixed there (computed at ``q`` [rad or m]). The sliding segment of
    a prismatic joint is not drawn, nor are the platform joints (the platform is a box), nor the
    links in ``skip`` (frame indices that have meshes).
    """
    frames = robot.frames(q)
    n = robot.n_joints
    caps: list[Capsule] = []
    for i in range(robot.n_platform, n):
        link = i + 1
        if link in skip:
            continue
        origin = (frames[i] @ robot.joints[i].placement)[:3, 3]
        after = (frames[link] @ robot.joints[i + 1].placement)[:3, 3] if i + 1 < n else None
        ends = [frames[link][:3, 3], after if after is not None else frames[n + 1][:3, 3]]
        if robot.joints[i].kind is JointKind.REVOLUTE:
            ends.insert(0, origin)
        inv = np.linalg.inv(frames[link])
        for a, b in itertools.pairwise(ends):
            length = float(np.linalg.norm(b - a))
            if length < _MIN_SEGMENT:
                continue
            pose = inv @ _along_z(a, b)
            caps.append(Capsule(f"link{link}_{len(caps)}", link, pose, length, radius))
    return tuple(caps)


def platform_box(robot: RobotModel) -> tuple[Box, ...]:
    """The mobile platform's box (``robots.PLATFORM_SIZE``) standing on the floor in its frame,
    or nothing for a fixed robot."""
    if robot.n_platform != 3:
        return ()
    from cnmpc.robots import PLATFORM_SIZE

    pose = np.eye(4)
    pose[2, 3] = PLATFORM_SIZE[2] / 2.0
    return (Box("platform", robot.link_index("platform"), pose, PLATFORM_SIZE),)


def reference_points(problem: Problem, t_end: float) -> np.ndarray:
    """The task's reference positions (M, 3) [m]: the whole path, the trajectory over
    [0, ``t_end``] [s], or the target point."""
    task = problem.task
    if isinstance(task, PathTask):
        return task.sample(_REFERENCE_SAMPLES)[1]
    if isinstance(task, Trajectory):
        ts = np.linspace(task.t_start, max(task.t_end, t_end), _REFERENCE_SAMPLES)
        return np.array([task.reference(t).p for t in ts])
    if isinstance(task, PoseTarget):
        return task.target.p.reshape(1, 3)
    raise TypeError(f"no reference for task {type(task).__name__}")  # Problem checks the type


def build_scene(
    problem: Problem,
    title: str,
    q: np.ndarray,
    t_end: float = 0.0,
    meshes: Sequence[Mesh] | None = None,
    trace: np.ndarray | None = None,
) -> Scene:
    """The static scene of ``problem``: the robot's URDF visuals (``meshes``: default
    :func:`~cnmpc.viz.meshes.visual_meshes`), capsules (computed at ``q``) for links without
    any, the platform box, sphere radii, the reference and a pose target."""
    robot = problem.robot
    if meshes is None:
        from cnmpc.viz.meshes import visual_meshes

        meshes = visual_meshes(robot)[0]
    target = problem.task.target.matrix() if isinstance(problem.task, PoseTarget) else None
    bodies = (
        *link_capsules(robot, q, skip={m.link for m in meshes}),
        *platform_box(robot),
        *meshes,
    )
    radii = np.array([p.d_min for p in problem.test_points])
    return Scene(title, bodies, radii, reference_points(problem, t_end), target, trace)


def frame_at(
    robot: RobotModel,
    points: Sequence[TestPoint],
    t: float,
    q: np.ndarray,
    q_pred: np.ndarray,
    obstacles: np.ndarray,
) -> Frame:
    """The frame at time ``t`` [s] for joints ``q``, predicted joints ``q_pred`` (Np + 1, n)
    and obstacle points (m, 3) [m] (rows with NaN are dropped)."""
    links = np.array(robot.frames(q))
    obs = np.asarray(obstacles, dtype=float).reshape(-1, 3)
    pred = np.array([robot.fk(qk)[:3, 3] for qk in np.asarray(q_pred).reshape(-1, robot.n_joints)])
    return Frame(
        float(t),
        links,
        robot.test_point_positions(q, points),
        obs[np.all(np.isfinite(obs), axis=1)],
        pred.reshape(-1, 3),
    )


def replay_from_log(
    problem: Problem, log: RunLog, title: str, meshes: Sequence[Mesh] | None = None
) -> Replay:
    """Every step of ``log`` (a run of ``problem``) as frames, with its scene."""
    if log.q.ndim != 2 or log.q.shape[1] != problem.robot.n_joints or len(log.t) == 0:
        raise InputError(
            f"the log has joint data of shape {log.q.shape}, but robot "
            f"{problem.robot.name!r} has {problem.robot.n_joints} joints"
        )
    robot, points = problem.robot, problem.test_points
    frames = tuple(
        frame_at(robot, points, log.t[k], log.q[k], log.q_pred[k], log.obstacles[k])
        for k in range(len(log.t))
    )
    scene = build_scene(problem, title, log.q[0], float(log.t[-1]), meshes, log.ee_p)
    return Replay(scene, frames, problem.Ts)
