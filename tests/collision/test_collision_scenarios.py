"""The collision scenarios in closed loop, checked independently: coal on the Panda's URDF
collision meshes (pairs as in Franka's SRDF), the exact box of the mobile LWR IV's platform."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cnmpc import robots
from cnmpc.campaign.scenes import build_scenario, draw_scene, scene_solver
from cnmpc.control import Controller
from cnmpc.experiment import run_scenario
from cnmpc.robot import RobotModel
from cnmpc.scenarios.files import builtin_path, load_scenario
from cnmpc.sim import simulate
from cnmpc.sim.metrics import compute_metrics

pytest.importorskip("coal")


@pytest.fixture(scope="module")
def panda_meshes():
    return robots.mesh_reference("panda")


def _run(name: str, self_collision: bool = True):
    sc = load_scenario(builtin_path(name))
    if not self_collision:
        off = dataclasses.replace(sc.obstacle_settings, self_collision=False)
        sc = dataclasses.replace(sc, obstacle_settings=off)
    res = run_scenario(sc.scenario())
    return sc, res.metrics, np.vstack([res.log.q, res.log.q_end[None]])


def _safe_and_reached(m: dict) -> None:
    assert m["reached"] and m["solver_failures"] == 0
    assert m["self_collision_steps"] == 0 and m["min_self_clearance_m"] > -1e-6
    assert m["collision_steps"] == 0  # the scene: a floor, a table, a wall


def test_panda_self_collision_passes_through_itself_only_without_the_model(panda_meshes) -> None:
    _, m, Q = _run("panda-self-collision")
    _safe_and_reached(m)
    assert panda_meshes.min_along(Q)[0].distance > 0.01  # measured 15.6 mm
    _, m_off, Q_off = _run("panda-self-collision", self_collision=False)
    assert m_off["reached"] and m_off["self_collision_steps"] > 0
    worst, _ = panda_meshes.min_along(Q_off)
    assert worst.distance < 0.0  # measured −4.3 mm: the right finger in panda_link1
    assert {worst.link1, worst.link2} == {"panda_link1", "panda_rightfinger"}


def test_panda_table_keeps_its_meshes_apart(panda_meshes) -> None:
    sc = load_scenario(builtin_path("panda-table"))
    res = run_scenario(dataclasses.replace(sc.scenario(), solver="rti"))
    _safe_and_reached(res.metrics)
    assert res.metrics["collision_steps"] == 0
    Q = np.vstack([res.log.q, res.log.q_end[None]])
    assert panda_meshes.min_along(Q)[0].distance > 0.0


def _box_depth(robot: RobotModel, q: np.ndarray) -> float:
    """Smallest exact distance [m] from the OmniRob box (not its spheres) to an arm sphere's
    surface (spheres on the platform and the arm's first link left out, as in the model)."""
    half = np.array(robots.PLATFORM_SIZE) / 2
    centre = np.array([0.0, 0.0, half[2]])
    frames = robot.frames(q)
    P = frames[robot.link_index("platform")]
    worst = np.inf
    for s in robot.collision.spheres:
        if s.link in ("platform", "link1"):
            continue
        T = frames[robot.link_index(s.link)]
        p = np.abs(P[:3, :3].T @ (T[:3, :3] @ s.centre + T[:3, 3] - P[:3, 3]) - centre) - half
        d = np.linalg.norm(np.maximum(p, 0.0)) + min(p.max(), 0.0)
        worst = min(worst, d - s.radius)
    return float(worst)


def _wall_clearance(robot: RobotModel, q: np.ndarray, wall_x: float) -> float:
    """Smallest distance [m] from the wall x ≤ ``wall_x`` to a sphere's surface (every sphere,
    the platform's too)."""
    frames = robot.frames(q)
    return min(
        float((frames[robot.link_index(s.link)] @ np.append(s.centre, 1.0))[0] - wall_x - s.radius)
        for s in robot.collision.spheres
    )


def test_mobile_lwr4_platform_keeps_the_arm_out_of_its_platform() -> None:
    sc, m, Q = _run("mobile-lwr4-platform")
    _safe_and_reached(m)
    assert min(_box_depth(sc.robot, q) for q in Q) > 0.01  # measured 25.5 mm
    # The wall behind it holds the platform back: its minimum distance (scene_d_min) is
    # reached, not entered.
    d_min = sc.obstacle_settings.scene_d_min
    wall = min(_wall_clearance(sc.robot, q, -1.3) for q in Q) - d_min
    assert -1e-6 < wall < 0.01
    assert wall == pytest.approx(m["min_clearance_m"], abs=1e-6)
    sc, m_off, Q_off = _run("mobile-lwr4-platform", self_collision=False)
    assert m_off["reached"] and m_off["self_collision_steps"] > 0
    assert min(_box_depth(sc.robot, q) for q in Q_off) < -0.03  # measured −55.8 mm


def test_box_depth_is_coals_sphere_to_box_distance() -> None:
    """The reference above against coal (sphere against box), at random configurations."""
    coal = pytest.importorskip("coal")
    robot = robots.mobile_lwr4()
    half = np.array(robots.PLATFORM_SIZE) / 2
    rng = np.random.default_rng(0)
    for _ in range(10):
        q = rng.uniform(np.maximum(robot.q_min, -2.0), np.minimum(robot.q_max, 2.0))
        frames = robot.frames(q)
        P = frames[robot.link_index("platform")]
        box_pose = coal.Transform3s(P[:3, :3], P[:3, :3] @ [0.0, 0.0, half[2]] + P[:3, 3])
        ref = np.inf
        for s in robot.collision.spheres:
            if s.link in ("platform", "link1"):
                continue
            T = frames[robot.link_index(s.link)]
            res = coal.DistanceResult()
            c = T[:3, :3] @ s.centre + T[:3, 3]
            coal.distance(
                coal.Sphere(s.radius), coal.Transform3s(np.eye(3), c),
                coal.Box(*(2 * half)), box_pose, coal.DistanceRequest(), res,
            )  # fmt: skip
            ref = min(ref, res.min_distance)
        assert _box_depth(robot, q) == pytest.approx(ref, abs=1e-6)


@pytest.mark.parametrize("index", range(6))
def test_panda_campaign_scenes_stay_clear_of_themselves_and_the_scene(panda_meshes, index) -> None:
    """Seeded random Panda scenes (targets near its body among them), constrained mode."""
    spec = dataclasses.replace(draw_scene(3, index, "panda"), mode="constrained")
    scenario = build_scenario(spec)
    solver = scene_solver(spec)
    log = simulate(Controller(scenario.problem, solver=solver), scenario.q0, scenario.steps)
    m = compute_metrics(log, scenario, solver)
    assert m["collision_steps"] == 0 and m["self_collision_steps"] == 0
    Q = np.vstack([log.q, log.q_end[None]])
    assert panda_meshes.min_along(Q)[0].distance > 0.0


def test_panda_campaign_draws_near_targets_and_both_primitives() -> None:
    specs = [draw_scene(3, i, "panda") for i in range(6)]
    assert any(s.near for s in specs)
    kinds = {type(p).__name__ for s in specs for p in s.primitives}
    assert kinds == {"Box", "HalfSpace"}
