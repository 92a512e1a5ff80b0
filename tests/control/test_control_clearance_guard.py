"""The clearance guard: in the constraint modes no command takes a test point into a minimum
distance at the next sample, even when the soft constraints' penalty is too weak to be exact."""

from __future__ import annotations

import dataclasses

import numpy as np

from cnmpc import robots
from cnmpc.control import StepStatus
from cnmpc.control.clearance_guard import guard_velocity, pair_clearances
from cnmpc.experiment import run_scenario
from cnmpc.ocp.obstacles import Obstacles
from cnmpc.scenarios import get_scenario
from cnmpc.scenarios.paper import FIXED_Q0

TS = 0.1


def _setup() -> tuple:
    robot = robots.lwr4()
    points = robot.test_points
    tool = robot.test_point_positions(FIXED_Q0, points)[-1]
    return robot, points, tool


def _positions(robot, points):
    return lambda q: robot.test_point_positions(q, points)


def _d_min(points) -> np.ndarray:
    return np.array([p.d_min for p in points])


def _clearances(robot, q, points, obstacle_points) -> np.ndarray:
    return pair_clearances(robot.test_point_positions(q, points), _d_min(points), obstacle_points)


def test_command_towards_an_obstacle_is_scaled_to_stop_at_its_minimum_distance() -> None:
    robot, points, tool = _setup()
    obstacle = tool + np.array([0.0, 0.0, -0.25])  # 5 cm outside the tool's 0.2 m
    obs = Obstacles(obstacle[None])
    # Joint velocities that move the tool down, towards the obstacle (finite differences).
    J = np.stack(
        [
            (robot.test_point_positions(FIXED_Q0 + 1e-6 * e, points)[-1] - tool) / 1e-6
            for e in np.eye(robot.n_joints)
        ],
        axis=1,
    )
    v = np.linalg.pinv(J) @ np.array([0.0, 0.0, -1.0])
    v *= 0.9 / np.max(np.abs(v) / robot.v_max)
    assert _clearances(robot, FIXED_Q0 + TS * v, points, obs.points).min() < 0
    v_safe, alpha = guard_velocity(_positions(robot, points), _d_min(points), obs, FIXED_Q0, v, TS)
    assert 0.0 < alpha < 1.0
    np.testing.assert_allclose(v_safe, alpha * v)
    after = _clearances(robot, FIXED_Q0 + TS * v_safe, points, obs.points).min()
    assert -1e-6 <= after < 5e-3  # as close as allowed, not farther than the bisection needs


def test_commands_that_keep_clear_or_leave_are_unchanged() -> None:
    robot, points, tool = _setup()
    v = np.full(robot.n_joints, 0.1)
    far = Obstacles((tool + 1.0)[None])
    assert guard_velocity(_positions(robot, points), _d_min(points), far, FIXED_Q0, v, TS) == (
        v,
        1.0,
    )
    assert (
        guard_velocity(
            _positions(robot, points), _d_min(points), Obstacles(np.zeros((0, 3))), FIXED_Q0, v, TS
        )[1]
        == 1.0
    )
    # Already 10 cm inside: a command that moves the tool out passes.
    inside = Obstacles((tool + np.array([0.0, 0.0, -0.1]))[None])
    up = np.zeros(robot.n_joints)
    up[1] = -0.5  # shoulder back: the tool rises
    before = _clearances(robot, FIXED_Q0, points, inside.points)[-1, 0]
    assert _clearances(robot, FIXED_Q0 + TS * up, points, inside.points)[-1, 0] > before
    assert (
        guard_velocity(_positions(robot, points), _d_min(points), inside, FIXED_Q0, up, TS)[1]
        == 1.0
    )


def test_weak_penalty_would_collide_but_the_guard_keeps_clear() -> None:
    """fixed-pose-obstacles with its constraints only (no barrier) and a slack weight of 1: the
    exact penalty is far too weak, so the optimum cuts through d_min; the guard holds the arm
    at the boundary instead."""
    sc = get_scenario("fixed-pose-obstacles")
    pb = sc.problem
    weak = dataclasses.replace(pb.obstacles, mode="constraint", slack_weight=1.0)
    sc = dataclasses.replace(sc, problem=dataclasses.replace(pb, obstacles=weak), duration=4.0)
    res = run_scenario(sc)
    m = res.metrics
    assert m["guarded_steps"] > 0
    assert m["collision_steps"] == 0 and m["min_clearance_m"] >= -1e-6
    assert m["solver_failures"] == 0
    assert set(res.log.status) <= {StepStatus.SOLVED.value, StepStatus.GUARDED.value}
