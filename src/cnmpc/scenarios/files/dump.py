"""Writing a scenario back to TOML, from its objects."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w
from scipy.spatial.transform import Rotation

from cnmpc.ocp import Weights
from cnmpc.robot.example_data import PREFIX
from cnmpc.scenarios.files.loaded import LoadedScenario
from cnmpc.scene import Box, HalfSpace, Scene, SphereObstacle


def _plain(value: Any) -> Any:
    """NumPy scalars and arrays as TOML-writable floats and lists."""
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items() if v is not None}
    if isinstance(value, list | tuple | np.ndarray):
        return [_plain(v) for v in value]
    if isinstance(value, bool | str | int):
        return value
    return float(value)


def _robot(sc: LoadedScenario, base_dir: Path | None) -> dict[str, Any]:
    doc = dict(sc.robot_doc)
    if "dh" in doc or "urdf" in doc:
        # A DH table or a URDF has no acceleration or jerk limits: write the robot's own, one
        # per joint (platform first), which is also what they become after an omni_base.
        doc["a_max"], doc["j_max"] = sc.robot.a_max, sc.robot.j_max
    urdf = doc.get("urdf")
    if urdf is not None and not urdf["path"].startswith(PREFIX) and base_dir is not None:
        # A relative path was relative to the file it came from: write it absolute.
        doc["urdf"] = {**urdf, "path": str((base_dir / urdf["path"]).resolve())}
    return {
        **doc,
        "q0": np.asarray(sc.q0, dtype=float),
        "self_collision": sc.obstacle_settings.self_collision,
    }


def _weights(w: Weights) -> dict[str, Any]:
    names = ("Qv", "Qa", "Qq", "Qe", "Rq", "Re", "q_vtheta", "q_theta", "r_theta", "r_O")
    return {k: getattr(w, k) if np.ndim(getattr(w, k)) == 0 else list(getattr(w, k)) for k in names}


def _obstacles(sc: LoadedScenario) -> dict[str, Any]:
    s, obs = sc.obstacle_settings, sc.obstacles
    points = [{"position": p} for p in obs.points]
    if obs.velocities is not None:
        for item, v in zip(points, obs.velocities, strict=True):
            item["velocity"] = v
    doc: dict[str, Any] = {
        "mode": s.mode.value,
        "slots": s.slots,
        "barrier_margin": s.barrier_margin,
        "slack_weight": s.slack_weight,
        "self_margin": s.self_margin,
        "self_slots": s.self_slots,
        "scene_d_min": s.scene_d_min,
        "scene_slots": s.scene_slots,
        "collision_c": s.collision_c,
    }
    if points:
        doc["points"] = points
    if s.test_points is not None:
        doc["test_points"] = [
            {"link": p.link, "offset": p.offset, "d_min": p.d_min, "c": p.c} for p in s.test_points
        ]
    return doc


def _scene(scene: Scene) -> dict[str, Any]:
    doc: dict[str, list[dict[str, Any]]] = {}
    for p in scene.of_type(HalfSpace):
        doc.setdefault("halfspaces", []).append({"normal": p.normal, "offset": p.offset})
    for p in scene.of_type(Box):
        rpy = Rotation.from_matrix(p.rotation).as_euler("xyz", degrees=True)
        doc.setdefault("boxes", []).append(
            {"centre": p.centre, "half_extents": p.half_extents, "rpy_deg": rpy}
        )
    for p in scene.of_type(SphereObstacle):
        doc.setdefault("spheres", []).append({"centre": p.centre, "radius": p.radius})
    return doc


def scenario_document(sc: LoadedScenario, base_dir: Path | None = None) -> dict[str, Any]:
    """The TOML document of ``sc``: every value written out, defaults included.

    ``base_dir`` is the folder of the file ``sc`` was read from, to write a relative URDF path
    as an absolute one.
    """
    c, r = sc.controller, sc.run
    doc = {
        "name": sc.name,
        "description": sc.description,
        "paper": sc.paper,
        "robot": _robot(sc, base_dir),
        "task": dict(sc.task_doc),
        "obstacles": _obstacles(sc),
        "scene": _scene(sc.scene),
        "weights": _weights(sc.weights),
        "controller": {
            "Ts": c.Ts,
            "Np": c.Np,
            "solver": c.solver,
            "v_theta_min": c.v_theta_min,
            "v_theta_max": c.v_theta_max,
            "solver_options": dict(c.solver_options),
            **({} if c.max_solve_time is None else {"max_solve_time": c.max_solve_time}),
            **({} if c.tracking_margin is None else {"tracking_margin": c.tracking_margin}),
        },
        "run": {
            "duration": r.duration,
            "position_tol": r.position_tol,
            "orientation_tol": r.orientation_tol,
            "servo_rate": r.servo_rate,
        },
    }
    return _plain(doc)


def dump_scenario(sc: LoadedScenario, base_dir: Path | None = None) -> str:
    """``sc`` as TOML text that :func:`loads_scenario` reads back to the same objects."""
    return tomli_w.dumps(scenario_document(sc, base_dir))
