"""The scene generator: reproducible, obstacles clear of the start, far targets out of reach."""

from __future__ import annotations

import numpy as np
import pytest

from cnmpc.campaign.scenes import (
    REACH,
    SHOULDER,
    START_MARGIN,
    build_scenario,
    draw_scene,
    make_robot,
)
from cnmpc.ocp import ObstacleMode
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
