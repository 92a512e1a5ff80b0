"""The scene generator: reproducible, obstacles clear of the start, far targets out of reach."""

from __future__ import annotations

import numpy as np
import pytest

from cnmpc.campaign.panda_scenes import NEAR_RADIUS, is_clear, panda_bodies
from cnmpc.campaign.scenes import (
    REACH,
    SHOULDER,
    START_MARGIN,
    build_scenario,
    draw_scene,
    make_robot,
)
from cnmpc.errors import InputError
from cnmpc.ocp import ObstacleMode
from cnmpc.scene import signed_distance
from cnmpc.sim.clearance import clearance

SCENES = [draw_scene(7, i) for i in range(16)]  # seed 7: four far fixed targets among them


def test_same_seed_and_index_give_the_same_scene() -> None:
    a, b = draw_scene(7, 3), draw_scene(7, 3)
    np.testing.assert_array_equal(a.q0, b.q0)
    np.testing.assert_array_equal(a.obstacles, b.obstacles)
    np.testing.assert_array_equal(a.target, b.target)
    assert not np.array_equal(draw_scene(8, 3).q0, a.q0)


def test_scenes_cover_robots_tasks_and_modes() -> None:
    assert {s.robot for s in SCENES} == {"fixed", "mobile"}
    assert {s.task for s in SCENES} == {"pose", "trajectory", "path"}
    assert sum(s.mode == "cost" for s in SCENES) == sum(s.mode == "constrained" for s in SCENES)
    assert any(s.far for s in SCENES)


@pytest.mark.parametrize("spec", SCENES, ids=lambda s: f"scene{s.index}")
def test_start_is_inside_limits_and_clear_of_every_obstacle(spec) -> None:
    robot = make_robot(spec.robot)
    assert np.all(spec.q0 >= robot.q_min) and np.all(spec.q0 <= robot.q_max)
    assert 1 <= len(spec.obstacles) <= 3
    assert clearance(robot, spec.q0, robot.test_points, spec.obstacles) >= START_MARGIN
    np.testing.assert_allclose(robot.fk(spec.q0), spec.start)


def test_far_fixed_targets_are_beyond_the_arms_reach() -> None:
    far = [s for s in SCENES if s.far and s.robot == "fixed"]
    assert len(far) >= 2
    for s in far:
        assert np.linalg.norm(s.target[:3, 3] - SHOULDER) > REACH


def test_modes_map_to_obstacle_settings() -> None:
    spec = SCENES[0]
    assert build_scenario(spec, "cost").problem.obstacles.mode is ObstacleMode.COST
    assert build_scenario(spec, "constrained").problem.obstacles.mode is ObstacleMode.CONSTRAINT
    free = build_scenario(spec, "none")
    assert free.problem.obstacles.mode is ObstacleMode.NONE and free.obstacles is None


PANDA = [draw_scene(5, i, "panda") for i in range(8)]


def test_unknown_family_is_an_error_naming_the_families() -> None:
    with pytest.raises(InputError, match="scene family must be one of lwr4, panda, got 'ur5'"):
        draw_scene(5, 0, "ur5")


def test_panda_scenes_are_reproducible_and_start_clear_of_themselves_and_the_scene() -> None:
    again = draw_scene(5, 3, "panda")
    np.testing.assert_array_equal(again.q0, PANDA[3].q0)
    np.testing.assert_array_equal(again.target, PANDA[3].target)
    robot = make_robot("panda")
    bodies = panda_bodies(robot)
    for spec in PANDA:
        assert np.all(spec.q0 >= robot.q_min) and np.all(spec.q0 <= robot.q_max)
        assert len(spec.obstacles) == 0 and len(spec.primitives) == 1
        assert is_clear(robot, bodies, spec.q0)
        C = bodies.centres(spec.q0)[bodies.scene_bodies]
        (prim,) = spec.primitives
        # Exact distances (coal-checked in tests/scene): at least START_MARGIN beyond r + d.
        d = signed_distance(prim, C) - bodies.scene_R[bodies.scene_bodies]
        assert d.min() >= START_MARGIN
    assert {s.mode for s in PANDA} == {"cost", "constrained"}


def test_near_targets_are_near_the_base_column() -> None:
    near = [s for s in PANDA if s.near]
    assert near and all(np.hypot(*s.target[:2, 3]) < NEAR_RADIUS for s in near)


def test_panda_scenes_without_obstacles_keep_self_collision() -> None:
    free = build_scenario(PANDA[0], "none")
    assert free.problem.obstacles.mode is ObstacleMode.NONE
    assert free.problem.obstacles.self_collision and len(free.problem.scene) == 0
    assert len(build_scenario(PANDA[0]).problem.scene) == 1
