"""The shipped Panda scenarios in closed loop (URDF robots of example-robot-data)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cnmpc.experiment import run_scenario
from cnmpc.ocp import ObstacleSettings
from cnmpc.scenarios.files import builtin_path, load_scenario
from cnmpc.sim.clearance import clearance


def test_panda_pose_obstacles_reaches_its_target_without_collision() -> None:
    sc = load_scenario(builtin_path("panda-pose-obstacles"))
    m = run_scenario(sc.scenario()).metrics
    assert m["reached"] and m["position_error_m"]["final"] < 1e-2
    assert m["collision_steps"] == 0 and m["min_clearance_m"] >= 0.0
    assert m["solver_failures"] == 0
    assert not any(m["limit_violation"].values())  # 0.0, or None: no stream to check
    # The obstacles matter: without them the arm's motion passes inside d_min of both points.
    free = dataclasses.replace(sc, obstacle_settings=ObstacleSettings(), run=sc.run)
    log = run_scenario(free.scenario(), steps=25).log
    robot, pts = sc.robot, sc.obstacles.points
    tps = sc.obstacle_settings.test_points
    for p in pts:
        assert min(clearance(robot, q, tps, p[None]) for q in log.q) < -0.02


def test_panda_pose_obstacles_with_ipopt_stays_clear() -> None:
    """IPOPT ends in a local minimum short of the pose here (the scenario file says why), but
    safely: no collision, no limit exceeded, every step solved."""
    sc = load_scenario(builtin_path("panda-pose-obstacles")).scenario()
    m = run_scenario(sc, solver="ipopt").metrics
    assert m["collision_steps"] == 0 and m["solver_failures"] == 0
    assert not any(m["limit_violation"].values())


def test_mobile_panda_tracks_its_trajectory_and_sees_the_moving_point() -> None:
    sc = load_scenario(builtin_path("mobile-panda-trajectory"))
    assert sc.robot.n_joints == 10 and sc.obstacles.velocities is not None
    res = run_scenario(sc.scenario(), steps=40)
    m, log = res.metrics, res.log
    assert m["position_error_m"]["max"] < 0.01 and m["collision_steps"] == 0
    assert m["solver_failures"] == 0
    # The logged point moved with its velocity: 5 cm/s along −x over 3.9 s.
    np.testing.assert_allclose(log.obstacles[-1, 0] - log.obstacles[0, 0], [-0.195, 0.0, 0.0])
    assert log.ee_p[-1, 1] > 0.2  # 0.23 m along y by t = 3.9 s


def test_panda_table_reaches_below_the_top_and_coal_finds_it_clear() -> None:
    coal = pytest.importorskip("coal")
    sc = load_scenario(builtin_path("panda-table"))
    res = run_scenario(dataclasses.replace(sc.scenario(), solver="rti"))
    m, log = res.metrics, res.log
    assert m["reached"] and m["collision_steps"] == 0 and m["solver_failures"] == 0
    (box,) = sc.scene.primitives
    assert log.ee_p[-1, 2] < box.centre[2] + box.half_extents[2]  # below the table top
    # Independently: coal's distance from every test point (or sphere) to the box, each step.
    shape = coal.Box(*(2 * box.half_extents))
    pose = coal.Transform3s(box.rotation, box.centre)
    bodies = sc.robot.collision
    if bodies is None:
        spheres = [(tp.link, tp.offset, 0.0, tp.d_min) for tp in sc.robot.test_points]
    else:
        d = sc.obstacle_settings.scene_d_min
        spheres = [(s.link, s.centre, s.radius, s.radius + d) for s in bodies.spheres]
    worst = np.inf
    for q in log.q:
        frames = sc.robot.frames(q)
        for link, offset, _, need in spheres:
            T = frames[sc.robot.link_index(link)]
            res_ = coal.DistanceResult()
            coal.distance(
                coal.Sphere(1e-6),
                coal.Transform3s(np.eye(3), T[:3, :3] @ offset + T[:3, 3]),
                shape,
                pose,
                coal.DistanceRequest(),
                res_,
            )
            worst = min(worst, res_.min_distance - need)
    assert worst > -1e-5
