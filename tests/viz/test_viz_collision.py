"""The viewer draws the collision spheres (hidden until toggled) and the scene's primitives."""

from __future__ import annotations

import numpy as np
import pytest

from cnmpc.sim import simulate
from cnmpc.viz.collision_draw import sphere_centres, sphere_layout

pytest.importorskip("viser", reason="needs the viz extra")


def test_sphere_centres_follow_the_links(collision_problem) -> None:
    pb = collision_problem()
    links, centres, radii = sphere_layout(pb.robot)
    q = np.array([0.4, -0.7, 1.1])
    got = sphere_centres(links, centres, np.array(pb.robot.frames(q)))
    frames = pb.robot.frames(q)
    want = [
        frames[pb.robot.link_index(s.link)][:3, :3] @ s.centre
        + frames[pb.robot.link_index(s.link)][:3, 3]
        for s in pb.robot.collision.spheres
    ]
    np.testing.assert_allclose(got, want, atol=1e-12)
    np.testing.assert_array_equal(radii, pb.robot.collision.radii())


def test_replay_holds_the_spheres_and_primitives(collision_problem, recording) -> None:
    from cnmpc import Controller
    from cnmpc.viz.html import replay_html
    from cnmpc.viz.scene import replay_from_log

    pb = collision_problem(mode="constraint")
    log = simulate(Controller(pb, solver="rti"), np.array([0.3, 1.0, 1.0]), 3)
    html = replay_html(replay_from_log(pb, log, "planar"))
    text = repr(recording(html))
    n_spheres = len(pb.robot.collision.spheres)
    for i in range(n_spheres):
        assert f"/collision/{i}" in text
    for j in range(len(pb.scene)):
        assert f"/scene/{j}" in text


def test_logs_without_self_clearance_still_load(make_log, tmp_path) -> None:
    from cnmpc.scenarios import get_scenario
    from cnmpc.sim.log import RunLog

    log = make_log(get_scenario("fixed-pose"), 3)
    log.save(tmp_path / "log.npz")
    with np.load(tmp_path / "log.npz") as data:  # a log from before the field existed
        np.savez(tmp_path / "old.npz", **{k: data[k] for k in data.files if k != "self_clearance"})
    old = RunLog.load(tmp_path / "old.npz")
    assert old.self_clearance.shape == (3,) and np.all(np.isinf(old.self_clearance))


def test_live_viewer_toggles_the_collision_spheres(collision_problem) -> None:
    from cnmpc.viz.live import LiveViewer
    from cnmpc.viz.scene import build_scene, frame_at

    pb = collision_problem(mode="constraint")
    q = np.array([0.3, 1.0, 1.0])
    scene = build_scene(pb, "planar", q)
    with LiveViewer(scene, pb.Ts, port=None, quiet=True) as viewer:
        frame = frame_at(pb.robot, pb.test_points, 0.0, q, np.tile(q, (2, 1)), np.zeros((0, 3)))
        viewer.add(frame)
        nodes = viewer._view._collision
        assert len(nodes) == len(pb.robot.collision.spheres)
        assert not any(n.visible for n in nodes)  # hidden until asked for
        viewer._view.show_collision_spheres(True)
        assert all(n.visible for n in nodes)
        links, centres, _ = sphere_layout(pb.robot)
        want = sphere_centres(links, centres, np.array(pb.robot.frames(q)))
        np.testing.assert_allclose([n.position for n in nodes], want, atol=1e-6)
