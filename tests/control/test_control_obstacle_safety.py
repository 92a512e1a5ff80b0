"""Closed loop where the paper's barrier is infinite: the robot starts inside a minimum
distance, an obstacle walks into it, and the number of obstacle points changes every step."""

from __future__ import annotations

import numpy as np
import pytest

import cnmpc
from cnmpc import robots
from cnmpc.control import StepStatus
from cnmpc.ocp import ObstacleMode, ObstacleSettings
from cnmpc.ocp.obstacles import Obstacles
from cnmpc.scenarios.paper import FIXED_Q0
from cnmpc.sim.clearance import clearance, clearances

QUIET = {"sb": "yes"}
ELBOW = 3  # index of the elbow test point in robots.lwr4_test_points()


def _holding_controller(mode: ObstacleMode, slots: int = 6) -> cnmpc.Controller:
    """The LWR IV asked to hold its start pose: only its redundancy can dodge."""
    robot = robots.lwr4()
    target = cnmpc.Pose.from_matrix(robot.fk(FIXED_Q0))
    pb = cnmpc.Problem(
        robot,
        cnmpc.PoseTarget(target),
        obstacles=ObstacleSettings(mode=mode, slots=slots),
    )
    return cnmpc.Controller(pb, solver_options=QUIET)


def _elbow(robot: cnmpc.RobotModel, q: np.ndarray) -> np.ndarray:
    return robot.test_point_positions(q, robot.test_points)[ELBOW]


def _assert_safe_command(ctrl: cnmpc.Controller, q: np.ndarray, cmd: cnmpc.Command) -> None:
    robot = ctrl.robot
    assert np.all(np.isfinite(cmd.v))
    assert np.all(np.abs(cmd.v) <= robot.v_max + 1e-12)
    assert np.all(cmd.q_next >= robot.q_min - 1e-9)  # where the stream takes the joints
    assert np.all(cmd.q_next <= robot.q_max + 1e-9)


@pytest.mark.parametrize("mode", [ObstacleMode.COST, ObstacleMode.CONSTRAINT, ObstacleMode.BOTH])
def test_start_inside_minimum_distance_recovers(mode: ObstacleMode) -> None:
    ctrl = _holding_controller(mode)
    robot = ctrl.robot
    # 8 cm beside the elbow, outward: 12 cm inside its 0.2 m minimum distance.
    elbow = _elbow(robot, FIXED_Q0)
    outward = np.array([elbow[0], elbow[1], 0.0]) / np.linalg.norm(elbow[:2])
    obstacle = elbow + 0.08 * outward
    q = FIXED_Q0.copy()
    cl = [clearance(robot, q, robot.test_points, obstacle[None])]
    violation = [_violation(robot, q, obstacle)]
    assert cl[0] < -0.1
    for k in range(40):
        cmd = ctrl.step(q, 0.1 * k, obstacle[None])
        _assert_safe_command(ctrl, q, cmd)
        assert cmd.ok  # solved, or solved and scaled by the guard
        q = cmd.q_next  # the servo stream's ramp from the last command
        cl.append(clearance(robot, q, robot.test_points, obstacle[None]))
        violation.append(_violation(robot, q, obstacle))
    # From rest the acceleration limits allow only a ramp: the total depth of the test points
    # inside d_min falls from the first command on, by a fifth within 0.3 s.
    assert violation[1] < violation[0] and violation[2] < violation[1]
    assert violation[3] < 0.8 * violation[0]
    first_clear = next((k for k, c in enumerate(cl) if c >= 0.0), None)
    assert first_clear is not None and first_clear <= 10, f"not clear after 1 s: {cl[:11]}"
    assert min(cl[first_clear:]) >= -1e-3, "once clear, it stays clear"


def _violation(robot: cnmpc.RobotModel, q: np.ndarray, obstacle: np.ndarray) -> float:
    """Σ over test points of how deep they are inside their minimum distance [m]."""
    return float(np.maximum(0.0, -clearances(robot, q, robot.test_points, obstacle[None])).sum())


@pytest.mark.parametrize("known_velocity", [True, False])
def test_obstacle_moving_into_the_robot_at_half_a_metre_per_second(known_velocity: bool) -> None:
    """An obstacle comes at the elbow at 0.5 m/s from 0.8 m away and stops 5 cm from where the
    elbow started: the robot dodges (earlier when it knows the velocity) and ends clear."""
    ctrl = _holding_controller(ObstacleMode.BOTH)
    robot = ctrl.robot
    elbow = _elbow(robot, FIXED_Q0)
    direction = np.array([-elbow[0], -elbow[1], 0.0]) / np.linalg.norm(elbow[:2])  # inward
    stop = elbow + 0.05 * (-direction)
    start = stop - 0.8 * direction
    speed, t_stop = 0.5, 0.8 / 0.5

    def obstacle_at(t: float) -> Obstacles:
        moving = t < t_stop
        p = start + speed * min(t, t_stop) * direction
        v = speed * direction if (moving and known_velocity) else np.zeros(3)
        return Obstacles(p[None], v[None])

    q = FIXED_Q0.copy()
    cl = []
    for k in range(50):
        t = 0.1 * k
        obs = obstacle_at(t)
        cmd = ctrl.step(q, t, obs)
        _assert_safe_command(ctrl, q, cmd)
        assert cmd.ok
        q = cmd.q_next
        cl.append(clearance(robot, q, robot.test_points, obstacle_at(t + 0.1).points))
    cl = np.array(cl)
    # At rest the obstacle would be 15 cm inside the elbow's minimum distance.
    assert clearance(robot, FIXED_Q0, robot.test_points, stop[None]) < -0.1
    assert cl[-1] >= 0.0
    assert cl.min() > (-0.01 if known_velocity else -0.1)


def test_number_of_obstacle_points_may_change_every_step() -> None:
    ctrl = _holding_controller(ObstacleMode.BOTH, slots=2)
    robot = ctrl.robot
    rng = np.random.default_rng(3)
    elbow = _elbow(robot, FIXED_Q0)
    q = FIXED_Q0.copy()
    commands = []
    for k, m in enumerate([0, 3, 1, 12, 0, 5, 2, 0]):
        # Points 0.25–0.5 m from the elbow: near enough to matter, clear of d_min.
        directions = rng.normal(size=(m, 3))
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        pts = elbow + rng.uniform(0.25, 0.5, (m, 1)) * directions
        cmd = ctrl.step(q, 0.1 * k, pts)
        _assert_safe_command(ctrl, q, cmd)
        assert cmd.status is StepStatus.SOLVED
        commands.append(cmd.v)
        q = cmd.q_next  # where the stream's ramp takes the robot
    assert np.all(np.isfinite(commands))


def test_obstacles_change_the_command() -> None:
    """A near obstacle point, in the cost, makes the holding robot move away."""
    ctrl = _holding_controller(ObstacleMode.COST)
    robot = ctrl.robot
    elbow = _elbow(robot, FIXED_Q0)
    cmd_free = ctrl.step(FIXED_Q0, 0.0, None)  # only the small posture term acts
    ctrl.reset()
    cmd_obs = ctrl.step(FIXED_Q0, 0.0, (elbow + np.array([0.0, 0.0, 0.25]))[None])
    assert np.linalg.norm(cmd_obs.v) > 10 * np.linalg.norm(cmd_free.v)
    # The elbow moves away from the point above it.
    q1 = FIXED_Q0 + 0.1 * cmd_obs.v
    assert _elbow(robot, q1)[2] < elbow[2]


@pytest.mark.parametrize(
    "bad",
    [
        np.array([[0.0, 0.0, np.nan]]),
        np.array([[0.0, 0.0, np.inf]]),
        np.zeros((2, 2)),
        np.zeros(3),
        "near",
    ],
)
def test_bad_obstacle_arrays_are_rejected(bad: object) -> None:
    ctrl = _holding_controller(ObstacleMode.COST)
    with pytest.raises(cnmpc.InputError, match="obstacle"):
        ctrl.step(FIXED_Q0, 0.0, bad)
