"""Random scenes for the reliability campaign, drawn reproducibly from ``(seed, index)``.

A scene is a robot (the fixed or the mobile LWR IV; or, in the ``"panda"`` family, the Franka
Panda: :mod:`cnmpc.campaign.panda_scenes`), a start inside the joint limits, a task (pose,
trajectory or path) towards a random target, obstacle points near the tool's straight way to
the target (for the Panda: a box or a wall instead), and an obstacle mode: ``cost`` (the barrier, eq. 34-36) or ``constrained``
(the constraints (37) alone, softened by the exact-penalty slack).

Choices, and why:

* About one target in ten (:data:`FAR_FRACTION`) lies beyond the arm's reach on purpose, so
  that the campaign also exercises the "unreachable" outcome.
* Obstacle points are drawn beside the tool's straight way (:data:`OBSTACLE_GAP` beyond a
  minimum distance) and rejected when they lie within :data:`START_MARGIN` of any
  test point's minimum distance at the start configuration (a collision at step 0 would be
  the scene's, not the controller's) or at the configuration the target was drawn from (so
  that a collision-free way to the target's end configuration exists at least at its end).
  An obstacle may still lie across the way; the scene then reports ``blocked``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from cnmpc import robots
from cnmpc.campaign.panda_scenes import WEIGHTS as PANDA_WEIGHTS
from cnmpc.campaign.panda_scenes import draw_panda, panda_bodies
from cnmpc.errors import InputError
from cnmpc.ocp import ObstacleMode, ObstacleSettings, Problem, Weights
from cnmpc.robot import RobotModel
from cnmpc.scenarios.paper import MOBILE_Q0, MOBILE_WEIGHTS
from cnmpc.scenarios.scenario import Scenario, static_obstacles
from cnmpc.scene import Scene
from cnmpc.scene.scene import Primitive
from cnmpc.sim.clearance import clearance
from cnmpc.tasks import Path, Pose, PoseTarget, Trajectory

TS, NP = 0.1, 10  # [s], steps: the paper's 1 s horizon
MODES = ("cost", "constrained")
TASKS = ("pose", "trajectory", "path")
#: Scene families: the paper's robots (``"lwr4"``: fixed and mobile LWR IV, obstacle points),
#: or the Panda with its own shape and primitives (``"panda"``).
FAMILIES = ("lwr4", "panda")
MOBILE_FRACTION = 0.3
FAR_FRACTION = 0.1
START_MARGIN = 0.05  # [m] obstacles at least this far outside every d_min at the start
OBSTACLE_GAP = (0.05, 0.35)  # [m] beyond d_min, beside the tool's way
PATH_PROGRESS = 100.0  # q_θ (and r_θ = 10 q_θ) of path tasks [1/m²]
SHOULDER = np.array([0.0, 0.0, 0.3105])  # LWR IV axis 2 in its base frame [m]
REACH = 0.4 + 0.39 + 0.078  # LWR IV shoulder to flange, stretched [m]
ARM_STEP = 0.6  # [rad] largest joint offset of the target configuration from the start
SPEED = 0.15  # [m/s] of the tool along trajectories
POSITION_TOL, ORIENTATION_TOL = 1e-2, 5e-2  # [m], [rad] counted as reached
BARRIER_SCALE = 0.1
_MODE = {"cost": ObstacleMode.COST, "constrained": ObstacleMode.CONSTRAINT}


@dataclass(frozen=True, eq=False)
class SceneSpec:
    """A drawn scene, as plain data (picklable, printable).

    Attributes:
        index: scene number within the campaign.
        robot: ``"fixed"`` (7-DoF LWR IV), ``"mobile"`` (10-DoF, omnidirectional base) or
            ``"panda"`` (7-DoF Franka Panda, self-collision and a primitive).
        task: ``"pose"``, ``"trajectory"`` or ``"path"``.
        mode: ``"cost"`` or ``"constrained"``.
        q0: start configuration [rad, m].
        start: start tool pose (4×4) [m].
        target: target tool pose (4×4) [m].
        far: the target was drawn beyond the arm's reach on purpose.
        obstacles: obstacle points (m, 3) [m].
        duration: simulated time [s].
        primitives: the scene's primitives (Panda scenes: a box or a wall).
        near: the target was drawn near the robot's own body (Panda scenes).
    """

    index: int
    robot: str
    task: str
    mode: str
    q0: np.ndarray
    start: np.ndarray
    target: np.ndarray
    far: bool
    obstacles: np.ndarray
    duration: float
    primitives: tuple[Primitive, ...] = ()
    near: bool = False

    @property
    def steps(self) -> int:
        return round(self.duration / TS)


def make_robot(kind: str) -> RobotModel:
    """The campaign's robots: ``"fixed"``, ``"mobile"`` or ``"panda"``."""
    if kind == "panda":
        return robots.panda()
    return robots.mobile_lwr4() if kind == "mobile" else robots.lwr4()


def scene_solver(spec: SceneSpec) -> str:
    """The backend a scene runs with: ipopt, the paper's, for the LWR IV; rti for the Panda,
    as its shipped scenarios (IPOPT's plans can hold a sphere pair at its boundary and the
    guard's step tolerance let it creep µm inside: docs/collision.md)."""
    return "rti" if spec.robot == "panda" else "ipopt"


def check_family(family: str) -> str:
    """``family`` if it is one of :data:`FAMILIES`, else an :class:`InputError`."""
    if family not in FAMILIES:
        raise InputError(f"scene family must be one of {', '.join(FAMILIES)}, got {family!r}")
    return family


def draw_scene(seed: int, index: int, family: str = "lwr4") -> SceneSpec:
    """Scene ``index`` of the campaign with ``seed`` in ``family`` (:data:`FAMILIES`); the
    same triple gives the same scene."""
    if check_family(family) == "panda":
        return _draw_panda_scene(seed, index)
    rng = np.random.default_rng([seed, index])
    kind = "mobile" if rng.random() < MOBILE_FRACTION else "fixed"
    task = TASKS[rng.integers(len(TASKS))]
    mode = MODES[index % 2]  # alternate, so both modes get the same number of scenes
    robot = make_robot(kind)
    q0 = _draw_start(rng, robot, kind)
    start = robot.fk(q0)
    far = bool(rng.random() < FAR_FRACTION)
    target, q_goal = _draw_target(rng, robot, q0, start, kind, far)
    dist = float(np.linalg.norm(target[:3, 3] - start[:3, 3]))
    duration = round(float(np.clip(dist / SPEED, 2.0, 12.0)) + 3.0, 1)
    keep_free = [q0] if q_goal is None else [q0, q_goal]
    obstacles = _draw_obstacles(rng, robot, keep_free, start[:3, 3], target[:3, 3])
    return SceneSpec(index, kind, task, mode, q0, start, target, far, obstacles, duration)


def _draw_panda_scene(seed: int, index: int) -> SceneSpec:
    """A Panda scene (:mod:`cnmpc.campaign.panda_scenes`); its own stream of draws."""
    rng = np.random.default_rng([seed, index, 1])
    task = TASKS[rng.integers(len(TASKS))]
    mode = MODES[index % 2]
    robot = make_robot("panda")
    d = draw_panda(rng, robot, panda_bodies(robot), START_MARGIN)
    start, target = robot.fk(d.q0), robot.fk(d.q_goal)
    dist = float(np.linalg.norm(target[:3, 3] - start[:3, 3]))
    duration = round(float(np.clip(dist / SPEED, 2.0, 12.0)) + 3.0, 1)
    return SceneSpec(
        index, "panda", task, mode, d.q0, start, target, False, np.zeros((0, 3)), duration,
        d.primitives, d.near,
    )  # fmt: skip


def build_scenario(spec: SceneSpec, mode: str | None = None) -> Scenario:
    """The :class:`Scenario` of a scene; ``mode="none"`` drops the obstacles (the free-space
    reference run that tells "unreachable" from "blocked")."""
    mode = spec.mode if mode is None else mode
    robot = make_robot(spec.robot)
    obs_mode = ObstacleMode.NONE if mode == "none" else _MODE[mode]
    free = obs_mode is ObstacleMode.NONE
    if spec.robot == "panda":
        weights, settings = _panda_setup(obs_mode)
        scene, source = Scene(() if free else spec.primitives), None
    else:
        weights, settings = _lwr4_setup(spec, robot, obs_mode)
        scene, source = Scene(), None if free else static_obstacles(spec.obstacles)
    if spec.task == "path":  # short paths: progress must weigh like the pose error
        weights = replace(weights, q_theta=PATH_PROGRESS, r_theta=10 * PATH_PROGRESS)
    pb = Problem(
        robot,
        _task(spec),
        Ts=TS,
        horizon=NP,
        weights=weights,
        obstacles=settings,
        scene=scene,
    )
    return Scenario(
        name=f"scene-{spec.index}",
        description=f"{spec.robot} {spec.task} {mode}",
        problem=pb,
        q0=spec.q0,
        duration=spec.duration,
        obstacles=source,
        position_tol=POSITION_TOL,
        orientation_tol=ORIENTATION_TOL,
    )


def _lwr4_setup(
    spec: SceneSpec, robot: RobotModel, obs_mode: ObstacleMode
) -> tuple[Weights, ObstacleSettings]:
    """The LWR IV scenes' weights and obstacle settings: the fixed-pose-obstacles tuning, in
    both modes (and the free-space reference run): barrier weights c / 10 and pose weights
    × 10; with the VI-B values the barrier holds the tool 5-15 cm short. In constrained mode
    these pose weights outweigh the slack's exact penalty (1e4), and the clearance guard is
    what keeps clear (docs/reliability.md)."""
    weights = MOBILE_WEIGHTS if spec.robot == "mobile" else Weights()
    weights = replace(weights, Qe=10 * np.asarray(weights.Qe), Re=10 * np.asarray(weights.Re))
    points = tuple(replace(tp, c=BARRIER_SCALE * tp.c) for tp in robot.test_points)
    return weights, ObstacleSettings(mode=obs_mode, test_points=points)


def _panda_setup(obs_mode: ObstacleMode) -> tuple[Weights, ObstacleSettings]:
    """The Panda scenes' weights and obstacle settings: self-collision on in every mode, the
    exact penalty of ``panda-table`` (1e6) and the default barrier weight (``panda-table``'s
    weaker 0.001 let the cost mode cut 2-3 cm into a box: measured)."""
    return PANDA_WEIGHTS, ObstacleSettings(mode=obs_mode, slack_weight=1e6)


# -- drawing ----------------------------------------------------------------------------------
def _draw_start(rng: np.random.Generator, robot: RobotModel, kind: str) -> np.ndarray:
    if kind == "mobile":
        q0 = MOBILE_Q0.copy()
        q0[2] = rng.uniform(-np.pi, np.pi)
        q0[3:] += rng.uniform(-0.3, 0.3, 7)
        return np.clip(q0, 0.9 * robot.q_min, 0.9 * robot.q_max)
    return rng.uniform(0.7 * robot.q_min, 0.7 * robot.q_max)


def _draw_target(
    rng: np.random.Generator,
    robot: RobotModel,
    q0: np.ndarray,
    start: np.ndarray,
    kind: str,
    far: bool,
) -> tuple[np.ndarray, np.ndarray | None]:
    """The tool pose of a random configuration near ``q0`` (so reachable) and that
    configuration, or, when ``far``, a position beyond the reach of the arm and ``None``."""
    q = q0 + rng.uniform(-ARM_STEP, ARM_STEP, robot.n_joints)
    if kind == "mobile":
        q[:2] = q0[:2] + rng.uniform(-1.5, 1.5, 2)
        q[2] = q0[2] + rng.uniform(-np.pi / 2, np.pi / 2)
    q = np.clip(q, 0.9 * robot.q_min, 0.9 * robot.q_max)
    T = robot.fk(q)
    if far and kind == "mobile":
        T[2, 3] = 2.5  # a tool height no arm on the platform reaches (at most ≈ 1.9 m)
    elif far:
        T[:3, 3] = SHOULDER + _unit(rng) * rng.uniform(1.1, 1.4) * REACH
    return T, None if far else q


def _draw_obstacles(
    rng: np.random.Generator,
    robot: RobotModel,
    keep_free: list[np.ndarray],
    a: np.ndarray,
    b: np.ndarray,
) -> np.ndarray:
    """1–3 points beside the straight way from ``a`` to ``b`` [m], each at least
    START_MARGIN outside every minimum distance at the configurations ``keep_free``."""
    points = robot.test_points
    d_tool = points[-1].d_min
    way = b - a
    pts: list[np.ndarray] = []
    for _ in range(int(rng.integers(1, 4))):
        for _attempt in range(50):
            side = _unit(rng)
            side -= side @ way / max(way @ way, 1e-12) * way  # across the way
            if np.linalg.norm(side) < 1e-6:
                continue
            side /= np.linalg.norm(side)
            o = a + rng.uniform(0.2, 0.8) * way + side * (d_tool + rng.uniform(*OBSTACLE_GAP))
            if all(clearance(robot, q, points, o[None]) >= START_MARGIN for q in keep_free):
                pts.append(o)
                break
    return np.array(pts).reshape(-1, 3)


def _task(spec: SceneSpec) -> PoseTarget | Trajectory | Path:
    start, target = Pose.from_matrix(spec.start), Pose.from_matrix(spec.target)
    if spec.task == "pose":
        return PoseTarget(target)
    T_move = spec.duration - 3.0
    s = np.linspace(0.0, 1.0, 7)
    law = 10 * s**3 - 15 * s**4 + 6 * s**5  # quintic: at rest at both ends
    slerp = Slerp([0.0, 1.0], Rotation.from_matrix([start.R, target.R]))
    poses = [Pose(start.p + u * (target.p - start.p), slerp(u).as_matrix()) for u in law]
    if spec.task == "trajectory":
        return Trajectory.from_poses(list(s * T_move), poses)
    return Path.from_poses([poses[0], *poses[2:-2], poses[-1]])


def _unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)
