"""The paper's scenarios in closed loop: the issue's acceptance figures."""

from __future__ import annotations

import numpy as np
import pytest

from cnmpc.errors import ScenarioError
from cnmpc.experiment import run_scenario
from cnmpc.scenarios import get_scenario, paper_scenario_names
from cnmpc.sim.clearance import clearance


def test_scenario_registry() -> None:
    assert paper_scenario_names()[:2] == ["fixed-pose", "fixed-pose-obstacles"]
    assert len(paper_scenario_names()) == 8
    with pytest.raises(ScenarioError, match="unknown scenario 'nope'"):
        get_scenario("nope")


def test_fixed_pose_reaches_the_pose() -> None:
    m = run_scenario(get_scenario("fixed-pose")).metrics
    assert m["position_error_m"]["final"] < 1e-3
    assert m["orientation_error_rad"]["final"] < 1e-2
    assert m["reached"] and m["solver_failures"] == 0
    assert not any(m["limit_violation"].values())  # 0.0, or None: no stream to check
    assert m["steps"] * m["Ts"] <= 10.0 + 1e-9


def test_mobile_trajectory_tracks_within_1cm() -> None:
    m = run_scenario(get_scenario("mobile-trajectory")).metrics
    assert m["position_error_m"]["max_after_1s"] <= 0.01
    assert m["reached"]
    assert not any(m["limit_violation"].values())  # 0.0, or None: no stream to check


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
    # 7.6 cm against 6.9 cm since the acceleration limits (13.3 against 7.0 cm before): the arm
    # now comes round the obstacles on another path and ends in another redundant posture.
    assert res.log.clearance[-1] > final_free + 0.005
    assert not np.allclose(res.log.q[-1], free.log.q[-1], atol=0.05)


def _error_by_region(res) -> tuple[float, float, float]:
    """Max tracking error [m] before the obstacles (y < 2 m), near them, and over the last 2 s."""
    log = res.log
    err = np.linalg.norm(log.ee_p - log.ref_p, axis=1)
    y0 = log.ref_p[0, 1]
    y = log.ref_p[:, 1] - y0
    before = err[(log.t > 1.0) & (y < 2.0)].max()
    near = err[(y > 2.3) & (y < 3.4)].max()
    last = err[log.t > log.t[-1] - 2.0].max()
    return before, near, last


@pytest.mark.slow
@pytest.mark.parametrize("name", ["mobile-trajectory-cost", "mobile-trajectory-constrained"])
def test_mobile_trajectory_with_obstacles_dodges_and_returns(name: str) -> None:
    res = run_scenario(get_scenario(name))
    m = res.metrics
    assert m["collision_steps"] == 0 and m["min_clearance_m"] >= 0
    assert m["reached"] and m["solver_failures"] == 0
    before, near, last = _error_by_region(res)
    # As in the paper's Fig. 3(a): the deviation grows near the obstacles, shrinks after them.
    assert near > 3 * before
    assert last < 0.5 * near


def test_mobile_path_follows_and_slows_down_smoothly() -> None:
    res = run_scenario(get_scenario("mobile-path"))
    m, log = res.metrics, res.log
    assert m["path_distance_m"]["max"] <= 5e-3
    assert m["path_progress"] >= 0.999
    task = res.scenario.problem.task
    pb = res.scenario.problem
    # θ and v_θ stay in their bounds (28), (29) at every step.
    assert np.all((log.theta >= task.theta_min - 1e-9) & (log.theta <= task.theta_max + 1e-9))
    assert np.all((log.v_theta >= pb.v_theta_min - 1e-9) & (log.v_theta <= pb.v_theta_max + 1e-9))
    # It slows down without a jump: from cruising at v_θ,max to ~0 over seconds, in small steps.
    cruise_end = np.flatnonzero(log.v_theta > 0.99 * pb.v_theta_max)[-1]
    stop = np.flatnonzero(log.v_theta > 1e-3)[-1] + 1
    tail = log.v_theta[cruise_end : stop + 1]
    assert tail[-1] < 1e-3 and (stop - cruise_end) * pb.Ts > 2.0
    assert np.max(np.abs(np.diff(tail))) < 0.01  # [m/s per step]; v_θ,max is 0.2 m/s


@pytest.mark.slow
@pytest.mark.parametrize("name", ["mobile-path-cost", "mobile-path-constrained"])
def test_mobile_path_with_obstacles_finishes_clear(name: str) -> None:
    m = run_scenario(get_scenario(name)).metrics
    assert m["collision_steps"] == 0 and m["min_clearance_m"] >= 0
    assert m["path_progress"] >= 0.999 and m["reached"]
