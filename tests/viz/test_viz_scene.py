"""What the viewer draws, checked against the robot's own kinematics and the plots' skeleton."""

from __future__ import annotations

import numpy as np
import pytest

from cnmpc import robots
from cnmpc.errors import InputError, ScenarioError
from cnmpc.plots.scene3d import robot_polyline
from cnmpc.scenarios import get_scenario
from cnmpc.sim.log import RunLog
from cnmpc.viz.scene import Capsule, build_scene, frame_at, link_capsules, replay_from_log
from cnmpc.viz.source import load_run


def _world_ends(frames: list[np.ndarray], cap: Capsule) -> np.ndarray:
    T = frames[cap.link] @ cap.pose
    half = T[:3, 2] * cap.length / 2.0
    return np.array([T[:3, 3] - half, T[:3, 3] + half])


@pytest.mark.parametrize("robot", [robots.lwr4(), robots.mobile_lwr4()], ids=lambda r: r.name)
def test_capsules_follow_the_skeleton_at_another_configuration(robot: object) -> None:
    rng = np.random.default_rng(1)
    q_build = robot.home
    caps = link_capsules(robot, q_build)
    q = q_build + rng.uniform(-0.8, 0.8, robot.n_joints)  # rigid in their links: still on it
    frames = robot.frames(q)
    line, _ = robot_polyline(robot, q)  # plots/scene3d.py: an independent construction
    ends = np.vstack([_world_ends(frames, c) for c in caps])
    np.testing.assert_allclose(ends[0], line[0], atol=1e-9)
    np.testing.assert_allclose(ends[-1], line[-1], atol=1e-9)
    # Successive capsules meet, and every skeleton point is a capsule end.
    np.testing.assert_allclose(ends[1:-1:2], ends[2::2], atol=1e-9)
    for p in line:
        assert np.min(np.linalg.norm(ends - p, axis=1)) < 1e-9


def test_mobile_scene_has_the_platform_box_on_the_floor() -> None:
    sc = get_scenario("mobile-trajectory")
    scene = build_scene(sc.problem, sc.name, sc.q0, sc.duration)
    box = next(b for b in scene.bodies if b.name == "platform")
    q = sc.q0.copy()
    q[:3] = [0.5, 2.0, 0.3]
    T = sc.problem.robot.frames(q)[box.link] @ box.pose
    np.testing.assert_allclose(T[:3, 3], [0.5, 2.0, robots.PLATFORM_SIZE[2] / 2], atol=1e-12)
    assert box.size == robots.PLATFORM_SIZE
    assert len(scene.reference) > 100  # the 4 m trajectory as a line
    assert np.ptp(scene.reference[:, 1]) == pytest.approx(4.0, abs=1e-3)


def test_frame_has_predicted_tool_path_and_finite_obstacles() -> None:
    sc = get_scenario("fixed-pose-obstacles")
    robot, pts = sc.problem.robot, sc.problem.test_points
    q_pred = sc.q0 + np.linspace(0, 0.3, 11)[:, None]
    obs = np.array([[0.1, 0.2, 0.3], [np.nan, np.nan, np.nan]])
    f = frame_at(robot, pts, 0.5, sc.q0, q_pred, obs)
    np.testing.assert_allclose(f.predicted[-1], robot.fk(q_pred[-1])[:3, 3])
    np.testing.assert_allclose(f.obstacles, obs[:1])
    np.testing.assert_allclose(f.points, robot.test_point_positions(sc.q0, pts))
    np.testing.assert_allclose(f.links[-1], robot.fk(sc.q0))


def test_replay_checks_the_log_against_the_robot(make_log: object) -> None:
    log = make_log(get_scenario("mobile-path"), 3)  # 10 joints
    with pytest.raises(InputError, match="7 joints"):
        replay_from_log(get_scenario("fixed-pose").problem, log, "x")


def test_log_keeps_the_scenario_and_old_logs_still_load(make_log: object, tmp_path) -> None:
    sc = get_scenario("fixed-pose")
    log = make_log(sc, 3)
    log.save(tmp_path / "log.npz")
    scenario, back = load_run(tmp_path / "log.npz")
    assert back.scenario == "fixed-pose" and scenario.name == "fixed-pose"
    np.testing.assert_array_equal(back.q, log.q)
    with np.load(tmp_path / "log.npz") as data:  # a log from before the field existed
        np.savez(tmp_path / "old.npz", **{k: data[k] for k in data.files if k != "scenario"})
    assert RunLog.load(tmp_path / "old.npz").scenario == ""
    with pytest.raises(ScenarioError, match="--scenario"):
        load_run(tmp_path / "old.npz")
    assert load_run(tmp_path / "old.npz", "fixed-pose")[0].name == "fixed-pose"
