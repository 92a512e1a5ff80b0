"""The paper's scenarios in closed loop: the issue's acceptance figures."""

from __future__ import annotations

import numpy as np
import pytest

from cnmpc.errors import ScenarioError
from cnmpc.experiment import run_scenario
from cnmpc.scenarios import get_scenario, scenario_names
from cnmpc.sim.clearance import clearance


def test_scenario_registry() -> None:
    assert scenario_names()[:2] == ["fixed-pose", "fixed-pose-obstacles"]
    assert len(scenario_names()) == 8
    with pytest.raises(ScenarioError, match="unknown scenario 'nope'"):
        get_scenario("nope")


def test_fixed_pose_reaches_the_pose() -> None:
    m = run_scenario(get_scenario("fixed-pose")).metrics
    assert m["position_error_m"]["final"] < 1e-3
    assert m["orientation_error_rad"]["final"] < 1e-2
    assert m["reached"] and m["solver_failures"] == 0
    assert m["limit_violation"] == {"position": 0.0, "velocity": 0.0}
    assert m["steps"] * m["Ts"] <= 10.0 + 1e-9


def test_mobile_trajectory_tracks_within_1cm() -> None:
    m = run_scenario(get_scenario("mobile-trajectory")).metrics
    assert m["position_error_m"]["max_after_1s"] <= 0.01
    assert m["reached"]
    assert m["limit_violation"] == {"position": 0.0, "velocity": 0.0}


@pytest.mark.slow
def test_fixed_pose_obstacles_reaches_and_keeps_clear() -> None:
    free = run_scenario(get_scenario("fixed-pose"))
    sc = get_scenario("fixed-pose-obstacles")
    res = run_scenario(sc)
    m = res.metrics
    assert m["position_error_m"]["final"] < 1e-2 and m["reached"]
    assert m["collision_steps"] == 0 and m["min_clearance_m"] >= 0
    pts = sc.obstacles(0.0).points
    robot = sc.problem.robot
    # The obstacles matter: the free motion passes inside d_min, and the final configuration with
    # obstacles is measurably farther from them.
    assert min(clearance(robot, q, robot.test_points, pts) for q in free.log.q) < -0.02
    final_free = clearance(robot, free.log.q[-1], robot.test_points, pts)
    assert res.log.clearance[-1] > final_free + 0.03
    assert not np.allclose(res.log.q[-1], free.log.q[-1], atol=0.05)
