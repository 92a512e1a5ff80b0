"""Scenario files: what a file builds, the Python workflow and the command line."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import cnmpc
from cnmpc import robots
from cnmpc.cli import main
from cnmpc.ocp import ObstacleMode
from cnmpc.robot.urdf import bundled_urdf
from cnmpc.scenarios import builtin_names, get_scenario, resolve_scenario
from cnmpc.scenarios.files import builtin_path, load_scenario, loads_scenario
from cnmpc.scenarios.files.schema import SECTIONS, TOP, Table, TableArray

DOCS = Path(__file__).resolve().parents[2] / "docs" / "scenario-files.md"

SCENE = """\
name = "scene"
description = "a test scene"

[robot]
preset = "lwr4"
q0 = [0.0, 0.5236, 0.0, -1.0472, 0.0, 1.0472, 0.0]

[task]
kind = "trajectory"

[[task.poses]]
t = 0.0
position = [0.5, 0.0, 0.5]
rpy_deg = [180.0, 0.0, 90.0]

[[task.poses]]
t = 2.0
position = [0.5, 0.2, 0.5]
quat_wxyz = [0.0, 0.7071067811865476, 0.7071067811865476, 0.0]

[obstacles]
mode = "cost"

[[obstacles.points]]
position = [0.3, 0.3, 0.3]
velocity = [0.0, 0.1, 0.0]

[[obstacles.points]]
position = [-0.3, 0.3, 0.3]

[weights]
Qq = [0.0, 0.01, 0.02, 0.03, 0.04, 0.05, 0.06]

[controller]
Ts = 0.05
Np = 8
solver_options = { max_iter = 50 }

[run]
duration = 3.0
"""


def test_a_file_builds_the_objects_it_describes() -> None:
    sc = loads_scenario(SCENE)
    assert (sc.name, sc.description, sc.robot.name, sc.steps) == (
        "scene",
        "a test scene",
        "lwr4",
        60,
    )
    np.testing.assert_allclose(sc.q0, [0.0, 0.5236, 0.0, -1.0472, 0.0, 1.0472, 0.0])
    # rpy_deg: roll, pitch, yaw about fixed x, y, z, R = Rz(yaw) Ry(pitch) Rx(roll).
    r0 = sc.task.reference(0.0)
    Rz, Rx = Rotation.from_euler("z", 90, degrees=True), Rotation.from_euler("x", 180, degrees=True)
    np.testing.assert_allclose(r0.R, (Rz * Rx).as_matrix(), atol=1e-12)
    # quat_wxyz (0, √½, √½, 0): 180° about (1, 1, 0)/√2, the same rotation as rpy (180, 0, 90).
    np.testing.assert_allclose(sc.task.reference(2.0).R, r0.R, atol=1e-12)
    np.testing.assert_allclose(sc.task.reference(2.0).p, [0.5, 0.2, 0.5])
    # A static point gets velocity 0 once any point moves; the source moves them linearly.
    src = sc.obstacle_source()
    np.testing.assert_allclose(src(2.0).points, [[0.3, 0.5, 0.3], [-0.3, 0.3, 0.3]])
    np.testing.assert_allclose(src(2.0).velocities, [[0.0, 0.1, 0.0], [0.0, 0.0, 0.0]])
    assert sc.obstacle_settings.mode is ObstacleMode.COST
    assert sc.obstacle_settings.test_points is None  # the preset's eight
    # Defaults where the file says nothing.
    assert (sc.weights.Qv, sc.weights.Qa, sc.weights.Qe, sc.weights.Re) == (1.0, 0.0, 100.0, 1e3)
    for limit in ("a_max", "j_max"):  # the preset's own
        np.testing.assert_array_equal(getattr(sc.robot, limit), getattr(robots.lwr4(), limit))
    np.testing.assert_allclose(sc.weights.Qq, [0.0, 0.01, 0.02, 0.03, 0.04, 0.05, 0.06])
    c = sc.controller
    assert (c.Ts, c.Np, c.solver, dict(c.solver_options)) == (0.05, 8, "ipopt", {"max_iter": 50})
    assert (sc.run.position_tol, sc.run.orientation_tol) == (1e-3, 1e-2)
    scenario = sc.scenario()
    assert scenario.solver_options == {"max_iter": 50} and scenario.problem.horizon == 8


def test_python_workflow_change_objects_and_simulate() -> None:
    sc = cnmpc.load_scenario(builtin_path("fixed-pose"))
    far = cnmpc.Obstacles(np.array([[2.0, 2.0, 2.0]]), np.array([[0.0, 0.0, -0.5]]))
    sc = dataclasses.replace(
        sc,
        obstacles=far,
        obstacle_settings=cnmpc.ObstacleSettings(mode="cost"),
        weights=dataclasses.replace(sc.weights, Qe=500.0),
    )
    assert sc.problem().weights.Qe == 500.0
    log = cnmpc.simulate(sc.build_controller(), sc.q0, 4, obstacles=sc.obstacle_source())
    assert log.q.shape == (4, 7) and set(log.status) == {"solved"}
    np.testing.assert_allclose(log.obstacles[3, 0], [2.0, 2.0, 2.0 - 0.5 * 3 * 0.1])
    # The tool moves towards the target.
    target = sc.task.reference(0.0).p
    assert np.linalg.norm(log.ee_p[-1] - target) < np.linalg.norm(log.ee_p[0] - target) - 0.01


def test_urdf_robot_with_relative_path_and_omni_base(tmp_path: Path) -> None:
    shutil.copy(bundled_urdf("lwr4"), tmp_path / "arm.urdf")
    text = (
        SCENE.replace(
            'preset = "lwr4"\nq0 = [',
            'urdf = { path = "arm.urdf", tip_link = "link7", base_link = "base_link" }\n'
            "omni_base = { mount_xyz = [0.35, 0.0, 0.7] }\n"
            # A URDF has no acceleration or jerk limits: one per joint, the platform's first.
            "a_max = [1.0, 1.0, 1.5, 7.5, 7.5, 7.5, 7.5, 7.5, 7.5, 7.5]\n"
            "j_max = [20.0, 20.0, 30.0, 3750.0, 3750.0, 3750.0, 3750.0, 3750.0, 3750.0, 3750.0]\n"
            "q0 = [0.1, -0.2, 0.3, ",
        )
        .replace('mode = "cost"', 'mode = "none"')
        .replace("Qq = [", "Qq = [0.0, 0.0, 0.0, ")
    )
    (tmp_path / "scene.toml").write_text(text)
    sc = load_scenario(tmp_path / "scene.toml")
    ref = robots.mobile_lwr4()
    assert sc.robot.n_joints == 10 and sc.robot.n_platform == 3
    for limit in ("v_max", "a_max", "j_max"):
        np.testing.assert_array_equal(getattr(sc.robot, limit), getattr(ref, limit), limit)
    rng = np.random.default_rng(1)
    for q in rng.uniform(-1.0, 1.0, (5, 10)):
        np.testing.assert_allclose(sc.robot.fk(q), ref.fk(q), atol=1e-9)


def test_acceleration_and_jerk_limits_of_a_preset_and_its_platform() -> None:
    text = SCENE.replace(
        'preset = "lwr4"\nq0 = [',
        'preset = "lwr4"\n'
        "omni_base = { mount_xyz = [0.35, 0.0, 0.7], a_xy = 2.0, a_yaw = 3.0, j_xy = 40.0 }\n"
        "q0 = [0.1, -0.2, 0.3, ",
    ).replace("Qq = [", "Qa = 0.5\nQq = [0.0, 0.0, 0.0, ")
    sc = loads_scenario(text)
    arm = robots.lwr4()
    # The platform's from the file, j_yaw its default; the arm keeps the preset's.
    np.testing.assert_array_equal(sc.robot.a_max, [2.0, 2.0, 3.0, *arm.a_max])
    np.testing.assert_array_equal(
        sc.robot.j_max, [40.0, 40.0, robots.PLATFORM_LIMITS["j_yaw"], *arm.j_max]
    )
    assert sc.weights.Qa == 0.5
    # [robot] a_max / j_max replace a preset's, one for all joints or one per joint.
    sc = loads_scenario(SCENE.replace('preset = "lwr4"', 'preset = "lwr4"\na_max = 3.0'))
    np.testing.assert_array_equal(sc.robot.a_max, np.full(7, 3.0))
    np.testing.assert_array_equal(sc.robot.j_max, arm.j_max)
    per_joint = [1000.0, 1100.0, 1200.0, 1300.0, 1400.0, 1500.0, 1600.0]
    sc = loads_scenario(SCENE.replace('preset = "lwr4"', f'preset = "lwr4"\nj_max = {per_joint}'))
    np.testing.assert_array_equal(sc.robot.j_max, per_joint)


def test_dh_robot_from_a_file_matches_the_preset() -> None:
    rows = ", ".join(f"[{a!r}, {al!r}, {d!r}, {th!r}]" for a, al, d, th in robots.LWR4_DH)
    text = SCENE.replace(
        'preset = "lwr4"',
        f"dh = {{ rows = [{rows}], q_min = {(-robots.LWR4_Q_MAX).tolist()}, "
        f"q_max = {robots.LWR4_Q_MAX.tolist()}, v_max = {robots.LWR4_V_MAX.tolist()} }}\n"
        f"a_max = {robots.LWR4_A_MAX.tolist()}\n"  # one per joint
        f"j_max = {robots.LWR4_J_MAX[0]}\n"  # one for all
        'name = "my-arm"',
    ).replace('mode = "cost"', 'mode = "none"')
    sc, ref = loads_scenario(text), robots.lwr4()
    assert sc.robot.name == "my-arm"
    for limit in ("q_min", "q_max", "v_max", "a_max", "j_max"):
        np.testing.assert_array_equal(getattr(sc.robot, limit), getattr(ref, limit), limit)
    for q in np.random.default_rng(2).uniform(-1.5, 1.5, (5, 7)):
        np.testing.assert_allclose(sc.robot.fk(q), ref.fk(q), atol=1e-12)


def test_registry_lists_paper_scenarios_first_and_resolves_files(tmp_path: Path) -> None:
    names = builtin_names()
    assert names[:2] == ["fixed-pose", "fixed-pose-obstacles"]
    assert {"panda-pose-obstacles", "mobile-panda-trajectory"} <= set(names)
    assert get_scenario("panda-pose-obstacles").problem.robot.name == "panda"
    (tmp_path / "s.toml").write_text(SCENE)
    assert resolve_scenario(str(tmp_path / "s.toml")).name == "scene"


def test_cli_runs_a_file(tmp_path: Path) -> None:
    (tmp_path / "s.toml").write_text(SCENE)
    out = tmp_path / "out"
    assert main(["run", str(tmp_path / "s.toml"), "--steps", "3", "--out", str(out)]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert (m["scenario"], m["steps"], m["Ts"], m["horizon"]) == ("scene", 3, 0.05, 8)


def test_cli_show_prints_the_shipped_file(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["scenarios"]) == 0
    listing = capsys.readouterr().out
    for name in builtin_names():
        assert name in listing
    assert main(["scenarios", "--show", "panda-pose-obstacles"]) == 0
    assert capsys.readouterr().out == builtin_path("panda-pose-obstacles").read_text()
    assert main(["scenarios", "--show", "nope"]) == 2
    assert "unknown scenario 'nope'; built-in scenarios: fixed-pose" in capsys.readouterr().err


def test_cli_init_copies_byte_for_byte(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    dst = tmp_path / "mine.toml"
    for name in builtin_names():
        assert main(["init", name, str(dst), "--force"]) == 0
        assert dst.read_bytes() == builtin_path(name).read_bytes()
    capsys.readouterr()
    assert main(["init", "fixed-pose", str(dst)]) == 2
    assert "exists; use --force" in capsys.readouterr().err
    assert main(["init", "fixed-pose", str(tmp_path / "mine.txt")]) == 2
    assert main(["init", "nope", str(tmp_path / "x.toml")]) == 2
    assert "unknown scenario 'nope'" in capsys.readouterr().err


def _keys(section: str, keys: dict) -> list[str]:
    out = []
    for name, key in keys.items():
        out.append(f"{section}.{name}" if section else name)
        if isinstance(key.kind, Table | TableArray):
            out += _keys(f"{section}.{name}" if section else name, key.kind.keys)
    return out


def test_docs_name_every_key() -> None:
    docs = DOCS.read_text()
    keys = [k for k in _keys("", TOP) if k not in SECTIONS]
    missing = [k for k in keys if f"`{k.rsplit('.', 1)[-1]}`" not in docs]
    assert not missing, f"docs/scenario-files.md does not describe {missing}"
    for section in SECTIONS:
        assert f"## [{section}]" in docs
