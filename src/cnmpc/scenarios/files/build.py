"""From a checked scenario document to cnmpc objects; errors name the key they come from."""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from cnmpc.collision import CollisionModel, CollisionSphere
from cnmpc.errors import CnmpcError, ScenarioError
from cnmpc.ocp import ObstacleSettings, Weights
from cnmpc.ocp.obstacles import Obstacles
from cnmpc.robot import RobotModel, TestPoint
from cnmpc.robot.example_data import PREFIX, example_robot_urdf
from cnmpc.robots import PLATFORM_LIMITS
from cnmpc.scenarios.files.loaded import LoadedScenario
from cnmpc.scenarios.files.schema import OMNI_BASE, RUN, SECTIONS, TEST_POINT, Where
from cnmpc.scenarios.files.settings import ControllerSettings, RunSettings
from cnmpc.scene import Box, HalfSpace, Scene, SphereObstacle
from cnmpc.servo import servo_samples
from cnmpc.tasks import Path as PathTask
from cnmpc.tasks import Pose, PoseTarget, Task, Trajectory

ROBOT_SOURCES = ("preset", "dh", "urdf")


@contextmanager
def at(where: Where) -> Iterator[None]:
    """Re-raise a cnmpc error from inside as a :class:`ScenarioError` naming ``where``."""
    try:
        yield
    except ScenarioError:
        raise
    except CnmpcError as exc:
        raise where.error(str(exc)) from None


def _defaults(section: str, doc: Mapping[str, Any]) -> dict[str, Any]:
    """A section's values with the schema's defaults filled in."""
    keys = SECTIONS[section]
    return {k: doc.get(k, key.default) for k, key in keys.items()}


def build_scenario(doc: Mapping[str, Any], where: Where, base_dir: Path) -> LoadedScenario:
    """The :class:`LoadedScenario` of a document checked by :func:`schema.check_document`."""
    robot_w, task_w = where.key("robot"), where.key("task")
    robot = build_robot(doc["robot"], robot_w, base_dir)
    q0 = check_q0(robot, doc["robot"]["q0"], robot_w.key("q0"))
    task = build_task(doc["task"], task_w)
    obs_doc = _defaults("obstacles", doc.get("obstacles", {}))
    obstacles, settings = build_obstacles(obs_doc, robot, where.key("obstacles"))
    settings = replace(settings, self_collision=doc["robot"].get("self_collision", True))
    scene = build_scene(doc.get("scene", {}), where.key("scene"))
    weights = build_weights(doc.get("weights", {}), robot.n_joints, where.key("weights"))
    ctrl = _defaults("controller", doc.get("controller", {}))
    ctrl_w = where.key("controller")
    if ctrl["solver_options"] is None:
        ctrl["solver_options"] = {}
    check_solver(ctrl["solver"], ctrl_w.key("solver"))
    if ctrl["v_theta_min"] > ctrl["v_theta_max"]:
        raise ctrl_w.key("v_theta_min").error(
            f"expected ≤ v_theta_max ({ctrl['v_theta_max']:g}), got {ctrl['v_theta_min']:g}"
        )
    with at(ctrl_w):
        controller = ControllerSettings(**ctrl)
    run = RunSettings(**{k: doc["run"].get(k, RUN[k].default) for k in RUN})
    with at(where.key("run").key("servo_rate")):
        servo_samples(controller.Ts, run.servo_rate)
    name = doc.get("name") or Path(where.source).stem
    loaded = LoadedScenario(
        name=name,
        robot=robot,
        q0=q0,
        task=task,
        obstacles=obstacles,
        obstacle_settings=settings,
        scene=scene,
        weights=weights,
        controller=controller,
        run=run,
        description=doc.get("description", ""),
        paper=doc.get("paper", ""),
        robot_doc={k: v for k, v in doc["robot"].items() if k not in ("q0", "self_collision")},
        task_doc=dict(doc["task"]),
    )
    with at(where):  # whatever only the whole problem can tell
        loaded.problem()
    return loaded


# -- robot --------------------------------------------------------------------------------------
def build_robot(doc: Mapping[str, Any], where: Where, base_dir: Path) -> RobotModel:
    """The robot of a ``[robot]`` table: a preset, DH table or URDF, maybe on an omni base."""
    given = [k for k in ROBOT_SOURCES if k in doc]
    if len(given) != 1:
        got = "none" if not given else " and ".join(map(repr, given))
        raise where.error(f"give exactly one of 'preset', 'dh' or 'urdf', got {got}")
    if "preset" in doc:
        robot = _preset(doc["preset"], where.key("preset"))
    elif "dh" in doc:
        robot = _dh(doc["dh"], where.key("dh"))
    else:
        robot = _urdf(doc["urdf"], where.key("urdf"), base_dir)
    if "omni_base" in doc:
        robot = _omni(robot, doc["omni_base"], where.key("omni_base"))
    for key in ("a_max", "j_max"):
        value = doc.get(key)
        if isinstance(value, list):
            _joint_vector(robot, value, where.key(key))
        if value is not None:
            with at(where.key(key)):
                robot = robot.with_limits(**{key: value})
    if "name" in doc:
        robot = replace(robot, name=doc["name"])
    if "home" in doc:
        home = _joint_vector(robot, doc["home"], where.key("home"))
        with at(where.key("home")):
            robot = replace(robot, home=home)
    if doc.get("spheres") is not None:
        robot = replace(
            robot,
            collision=sphere_model(
                robot, doc["spheres"], doc.get("pair_gap", 2), where.key("spheres")
            ),
        )
    elif "pair_gap" in doc:
        raise where.key("pair_gap").error("only with [[robot.spheres]] (it pairs those spheres)")
    return robot


def sphere_model(
    robot: RobotModel, items: list[Mapping[str, Any]], gap: int, where: Where
) -> CollisionModel:
    """The collision model of ``[[robot.spheres]]``: every two spheres whose links are at least
    ``gap`` frames apart along the chain are a pair."""
    spheres = []
    for i, item in enumerate(items):
        with at(where.item(i).key("link")):
            robot.link_index(item["link"])
        with at(where.item(i)):
            spheres.append(
                CollisionSphere(
                    item["link"], np.array(item.get("centre", [0.0] * 3)), item["radius"]
                )
            )
    frame = [robot.link_index(s.link) for s in spheres]
    pairs = tuple(
        (i, j)
        for i in range(len(spheres))
        for j in range(i + 1, len(spheres))
        if abs(frame[i] - frame[j]) >= gap
    )
    return CollisionModel(tuple(spheres), pairs)


def _preset(name: str, where: Where) -> RobotModel:
    from cnmpc.robots import PRESETS

    if name not in PRESETS:
        raise where.error(f"expected one of {', '.join(map(repr, PRESETS))}, got {name!r}")
    with at(where):
        return PRESETS[name]()


def _dh(doc: Mapping[str, Any], where: Where) -> RobotModel:
    rows = doc["rows"]
    n = len(rows)
    for key in ("kinds", "q_min", "q_max"):
        if key in doc and len(doc[key]) != n:
            raise where.key(key).error(
                f"expected {n} entries (one per DH row), got {len(doc[key])}"
            )
    v_max = doc.get("v_max", 1.0)
    if isinstance(v_max, list) and len(v_max) != n:
        raise where.key("v_max").error(
            f"expected a number or {n} numbers (one per DH row), got {len(v_max)}"
        )
    with at(where.key("rows")):
        return RobotModel.from_dh(
            rows,
            kinds=doc.get("kinds"),
            q_min=doc.get("q_min"),
            q_max=doc.get("q_max"),
            v_max=v_max,
        )


def resolve_urdf(path: str, base_dir: Path) -> Path:
    """A URDF path of a scenario file: ``example-robot-data:REL`` or relative to the file."""
    if path.startswith(PREFIX):
        return example_robot_urdf(path.removeprefix(PREFIX))
    p = Path(path).expanduser()
    return p if p.is_absolute() else base_dir / p


def _urdf(doc: Mapping[str, Any], where: Where, base_dir: Path) -> RobotModel:
    with at(where.key("path")):
        path = resolve_urdf(doc["path"], base_dir)
    # Pinocchio's messages name the argument; point at the key that is wrong.
    try:
        return RobotModel.from_urdf(
            path,
            doc["tip_link"],
            doc.get("base_link"),
            v_max_default=doc.get("v_max_default", 1.0),
        )
    except CnmpcError as exc:
        msg = str(exc)
        key = next((k for k in ("base_link", "tip_link") if msg.startswith(k)), "path")
        raise where.key(key).error(msg) from None


def _omni(robot: RobotModel, doc: Mapping[str, Any], where: Where) -> RobotModel:
    mount = np.eye(4)
    mount[:3, :3] = Rotation.from_euler(
        "xyz", doc.get("mount_rpy_deg", [0.0] * 3), degrees=True
    ).as_matrix()
    mount[:3, 3] = doc.get("mount_xyz", [0.0] * 3)
    with at(where):
        limits = {k: doc.get(k, OMNI_BASE[k].default) for k in PLATFORM_LIMITS}
        return robot.with_omni_base(mount, name=robot.name, **limits)


def _joint_vector(robot: RobotModel, values: list[float], where: Where) -> np.ndarray:
    n = robot.n_joints
    if len(values) != n:
        names = ", ".join(j.name for j in robot.joints)
        raise where.error(f"expected {n} numbers (one per joint: {names}), got {len(values)}")
    return np.array(values, dtype=float)


def check_q0(robot: RobotModel, values: list[float], where: Where) -> np.ndarray:
    """The start configuration: one value per joint, within the joint limits."""
    q0 = _joint_vector(robot, values, where)
    for i, (j, q) in enumerate(zip(robot.joints, q0, strict=True)):
        if not j.lower - 1e-9 <= q <= j.upper + 1e-9:
            unit = "rad" if j.kind.value == "revolute" else "m"
            raise where.item(i).error(
                f"{q:g} is outside the limits of joint {j.name!r}: [{j.lower:g}, {j.upper:g}] {unit}"
            )
    return q0


# -- task ---------------------------------------------------------------------------------------
def pose_of(doc: Mapping[str, Any], where: Where) -> Pose:
    """A pose table: ``position`` and exactly one of ``quat_wxyz`` or ``rpy_deg``."""
    given = [k for k in ("quat_wxyz", "rpy_deg") if k in doc]
    if len(given) != 1:
        got = "none" if not given else "both"
        raise where.error(
            f"give the orientation as exactly one of 'quat_wxyz' or 'rpy_deg', got {got}"
        )
    with at(where.key(given[0])):
        if given[0] == "quat_wxyz":
            return Pose.from_quat(doc["position"], doc["quat_wxyz"])
        return Pose.from_rpy(doc["position"], doc["rpy_deg"], degrees=True)


def build_task(doc: Mapping[str, Any], where: Where) -> Task:
    """The task of a ``[task]`` table."""
    kind = doc["kind"]
    need, other = ("pose", "poses") if kind == "pose" else ("poses", "pose")
    if need not in doc:
        raise where.key(need).error(f"missing: kind = {kind!r} needs {need!r}")
    if other in doc:
        raise where.key(other).error(f"not allowed with kind = {kind!r} (it takes {need!r})")
    if "rotation_length" in doc and kind != "path":
        raise where.key("rotation_length").error(f"only for kind = 'path', got kind = {kind!r}")
    if kind == "pose":
        return PoseTarget(pose_of(doc["pose"], where.key("pose")))
    items = doc["poses"]
    if len(items) < 2:
        raise where.key("poses").error(f"expected at least 2 poses, got {len(items)}")
    poses = [pose_of(p, where.key("poses").item(i)) for i, p in enumerate(items)]
    if kind == "path":
        for i, p in enumerate(items):
            if "t" in p:
                raise (
                    where.key("poses")
                    .item(i)
                    .key("t")
                    .error("not allowed in a path (it has no timing); use kind = 'trajectory'")
                )
        with at(where.key("poses")):
            return PathTask.from_poses(poses, rotation_length=doc.get("rotation_length", 0.1))
    times = _times(items, where.key("poses"))
    with at(where.key("poses")):
        return Trajectory.from_poses(times, poses)


def _times(items: list[Mapping[str, Any]], where: Where) -> list[float]:
    times: list[float] = []
    for i, p in enumerate(items):
        w = where.item(i).key("t")
        if "t" not in p:
            raise w.error("missing: every pose of a trajectory needs a time stamp [s]")
        if times and p["t"] <= times[-1]:
            raise w.error(
                f"expected a time > {times[-1]:g} s (the previous pose's), got {p['t']:g}"
            )
        times.append(p["t"])
    return times


# -- obstacles, weights, solver -----------------------------------------------------------------
def build_obstacles(
    doc: Mapping[str, Any], robot: RobotModel, where: Where
) -> tuple[Obstacles, ObstacleSettings]:
    """Obstacle points (with velocities if any is given) and the obstacle settings."""
    points = doc["points"] or []
    pos = np.array([p["position"] for p in points], dtype=float).reshape(-1, 3)
    moving = any("velocity" in p for p in points)
    vel = (
        np.array([p.get("velocity", [0.0] * 3) for p in points], dtype=float).reshape(-1, 3)
        if moving
        else None
    )
    test_points = None
    if doc["test_points"] is not None:
        test_points = tuple(
            _test_point(robot, tp, where.key("test_points").item(i))
            for i, tp in enumerate(doc["test_points"])
        )
    mode_w = where.key("mode")
    has_points = robot.test_points if test_points is None else test_points
    if doc["mode"] != "none" and not has_points and robot.collision is None:
        raise mode_w.error(
            f"mode {doc['mode']!r} needs test points: robot {robot.name!r} has none; "
            "add [[obstacles.test_points]]"
        )
    if doc["mode"] != "none" and points and doc["slots"] == 0:
        raise where.key("slots").error(
            f"0 takes no obstacle points, but the file gives {len(points)}; "
            "set slots ≥ 1 or remove [[obstacles.points]]"
        )
    with at(where):
        settings = ObstacleSettings(
            mode=doc["mode"],
            test_points=test_points,
            slots=doc["slots"],
            barrier_margin=doc["barrier_margin"],
            slack_weight=doc["slack_weight"],
            self_margin=doc["self_margin"],
            self_slots=doc["self_slots"],
            scene_d_min=doc["scene_d_min"],
            scene_slots=doc["scene_slots"],
            collision_c=doc["collision_c"],
        )
    return Obstacles(pos, vel), settings


def build_scene(doc: Mapping[str, Any], where: Where) -> Scene:
    """The primitives of a ``[scene]`` table, in the order half-spaces, boxes, spheres."""
    prims: list[Any] = []
    for i, item in enumerate(doc.get("halfspaces") or []):
        with at(where.key("halfspaces").item(i)):
            prims.append(HalfSpace(np.array(item["normal"]), item.get("offset", 0.0)))
    for i, item in enumerate(doc.get("boxes") or []):
        with at(where.key("boxes").item(i)):
            R = Rotation.from_euler("xyz", item.get("rpy_deg", [0.0] * 3), degrees=True)
            prims.append(
                Box(np.array(item["centre"]), np.array(item["half_extents"]), R.as_matrix())
            )
    for i, item in enumerate(doc.get("spheres") or []):
        with at(where.key("spheres").item(i)):
            prims.append(SphereObstacle(np.array(item["centre"]), item["radius"]))
    return Scene(tuple(prims))


def _test_point(robot: RobotModel, doc: Mapping[str, Any], where: Where) -> TestPoint:
    with at(where.key("link")):
        robot.link_index(doc["link"])
    return TestPoint(
        doc["link"],
        np.array(doc.get("offset", [0.0] * 3)),
        doc["d_min"],
        doc.get("c", TEST_POINT["c"].default),
    )


def build_weights(doc: Mapping[str, Any], n: int, where: Where) -> Weights:
    """Weights; a per-joint list needs n entries and a pose list 6."""
    for key, size, per in (
        ("Qv", n, "joint"),
        ("Qa", n, "joint"),
        ("Qq", n, "joint"),
        ("Rq", n, "joint"),
        ("Qe", 6, "pose axis x, y, z, rx, ry, rz"),
        ("Re", 6, "pose axis x, y, z, rx, ry, rz"),
    ):
        value = doc.get(key)
        if isinstance(value, list) and len(value) != size:
            raise where.key(key).error(
                f"expected a number or {size} numbers (one per {per}), got {len(value)}"
            )
    vals = _defaults("weights", doc)
    return Weights(**{k: np.array(v) if isinstance(v, list) else v for k, v in vals.items()})


def check_solver(name: str, where: Where) -> None:
    """The solver is one of the registered backends."""
    from cnmpc.solvers import available_backends

    names = available_backends()
    if name not in names:
        raise where.error(f"expected one of {', '.join(map(repr, names))}, got {name!r}")
