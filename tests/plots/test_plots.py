"""Figures from short real closed-loop runs: files exist, are PNGs, and show what they should."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

from cnmpc.control import Controller
from cnmpc.plots import plot_compute_times, plot_path_velocity, plot_run, plot_scene, plot_yz
from cnmpc.plots.scene3d import platform_box, robot_polyline
from cnmpc.scenarios import Scenario, get_scenario
from cnmpc.servo import ServoStream
from cnmpc.sim import simulate
from cnmpc.sim.log import RunLog

STEPS = 15


def _run(name: str) -> tuple[RunLog, Scenario]:
    sc = get_scenario(name)
    c = Controller(sc.problem, solver_options={"sb": "yes"})
    return simulate(c, sc.q0, STEPS, obstacles=sc.obstacles), sc


@pytest.fixture(scope="module")
def fixed() -> tuple[RunLog, Scenario]:
    return _run("fixed-pose-obstacles")


@pytest.fixture(scope="module")
def mobile() -> tuple[RunLog, Scenario]:
    return _run("mobile-trajectory-cost")


def _as_path_run(log: RunLog) -> RunLog:
    """The same log with a path parameter and speed filled in, as a path run would have."""
    v = np.linspace(0.0, 0.2, len(log.t))
    return replace(log, theta=np.cumsum(v) * 0.1, v_theta=v)


def _check_png(path: Path, min_bytes: int = 8_000) -> np.ndarray:
    assert path.is_file(), path
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert path.stat().st_size > min_bytes
    img = imread(path)
    assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 300
    assert img[..., :3].std() > 0.02  # not a blank canvas
    return img


def _count(img: np.ndarray, kind: str) -> int:
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    blue = (b > r + 0.08) & (b > g + 0.02)
    green = (g > r + 0.15) & (g > b + 0.15)
    return int((blue if kind == "blue" else green).sum())


def test_plot_run_fixed_with_obstacles(fixed: tuple[RunLog, Scenario], tmp_path: Path) -> None:
    log, sc = fixed
    paths = plot_run(log, sc, tmp_path / "run")
    names = [p.name for p in paths]
    assert names == [
        "position.png",
        "errors.png",
        "compute_time.png",
        "clearance.png",
        "servo.png",
        "scene.png",
    ]
    for p in paths:
        assert p.parent == tmp_path / "run"
        _check_png(p)


def test_plot_run_mobile_and_path(mobile: tuple[RunLog, Scenario], tmp_path: Path) -> None:
    log, sc = mobile
    paths = plot_run(_as_path_run(log), sc, tmp_path)
    assert {p.name for p in paths} == {
        "position.png",
        "errors.png",
        "compute_time.png",
        "clearance.png",
        "path_velocity.png",
        "servo.png",
        "scene.png",
    }
    for p in paths:
        _check_png(p)


def test_no_clearance_plot_without_obstacles(
    mobile: tuple[RunLog, Scenario], tmp_path: Path
) -> None:
    log, sc = mobile
    bare = replace(
        log, clearance=np.full_like(log.clearance, np.inf), obstacles=np.zeros((len(log.t), 0, 3))
    )
    names = [p.name for p in plot_run(bare, sc, tmp_path)]
    assert "clearance.png" not in names and "path_velocity.png" not in names


@pytest.mark.parametrize("which", ["fixed", "mobile"])
def test_scene_shows_spheres_and_obstacles(
    which: str, request: pytest.FixtureRequest, tmp_path: Path
) -> None:
    log, sc = request.getfixturevalue(which)
    pb = sc.problem
    out = plot_scene(
        pb.robot,
        [log.q[0], log.q[-1]],
        ["start", "end"],
        pb.test_points,
        log.obstacles[0],
        tmp_path / "scene.png",
        reference=log.ref_p,
    )
    img = _check_png(out)
    assert _count(img, "blue") > 2_000  # translucent test-point spheres
    assert _count(img, "green") > 50  # obstacle points


def test_robot_geometry_helpers(mobile: tuple[RunLog, Scenario]) -> None:
    log, sc = mobile
    robot = sc.problem.robot
    line, joints = robot_polyline(robot, log.q[0])
    assert len(joints) == robot.n_joints - robot.n_platform
    np.testing.assert_allclose(line[-1], robot.fk(log.q[0])[:3, 3])
    assert line[0][2] == pytest.approx(0.7)  # the arm stands on the 0.7 m high platform
    box = platform_box(robot, log.q[0])
    assert box.shape == (6, 4, 3)
    assert box[..., 2].min() == pytest.approx(0.0) and box[..., 2].max() == pytest.approx(0.7)


def test_paper_figures(
    fixed: tuple[RunLog, Scenario], mobile: tuple[RunLog, Scenario], tmp_path: Path
) -> None:
    log = mobile[0]
    cases = {"case 1": log, "case 2": _as_path_run(log), "case 3": fixed[0]}
    for fn, name in [
        (plot_yz, "yz.png"),
        (plot_compute_times, "ct.png"),
        (plot_path_velocity, "pv.png"),
    ]:
        out = fn(cases, tmp_path / "paper" / name, "test")
        assert out == tmp_path / "paper" / name
        _check_png(out, min_bytes=5_000)
    img = imread(tmp_path / "paper" / "yz.png")
    assert _count(img, "green") > 50  # case 2 in green
    with pytest.raises(ValueError):
        plot_yz({}, tmp_path / "empty.png", "none")


def test_plot_run_shows_the_servo_stream_against_its_limits(tmp_path: Path) -> None:
    sc = get_scenario("fixed-pose")
    robot = sc.problem.robot
    stream = ServoStream(robot.v_max, robot.a_max, robot.j_max, sc.problem.Ts, rate=500.0)
    c = Controller(sc.problem, solver_options={"sb": "yes"})
    log = simulate(c, sc.q0, STEPS, servo=stream)
    paths = plot_run(log, sc, tmp_path)
    assert [p.name for p in paths][-2:] == ["servo.png", "scene.png"]
    _check_png(tmp_path / "servo.png")
    # A log from before the stream: no stream figure.
    empty = np.zeros((0, 7))
    old = replace(log, t_servo=np.zeros(0), v_servo=empty, a_servo=empty)
    assert "servo.png" not in [p.name for p in plot_run(old, sc, tmp_path / "old")]
