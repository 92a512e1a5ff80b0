"""Controller: convergence, limits, bad input and fallbacks."""

from __future__ import annotations

import numpy as np
import pytest

import cnmpc
from cnmpc import robots
from cnmpc.control import StepStatus
from cnmpc.control.safety import clamp_velocity, decelerate
from cnmpc.scenarios.paper import FIXED_Q0, fixed_target
from cnmpc.solvers import SolveResult
from cnmpc.tasks.pose_error import orientation_error_angle

QUIET = {"sb": "yes"}


@pytest.fixture(scope="module")
def lwr_controller() -> cnmpc.Controller:
    pb = cnmpc.Problem(robots.lwr4(), cnmpc.PoseTarget(fixed_target()))
    return cnmpc.Controller(pb, solver_options=QUIET)


def test_closed_loop_converges_to_reachable_target(lwr_controller: cnmpc.Controller) -> None:
    robot, target = lwr_controller.robot, fixed_target()
    q = FIXED_Q0.copy()
    lwr_controller.reset()
    errors = []
    for k in range(80):
        cmd = lwr_controller.step(q, 0.1 * k)
        assert cmd.ok
        q = cmd.q_next  # the stream ramps from the last command to this one
        errors.append(np.linalg.norm(robot.fk(q)[:3, 3] - target.p))
    T = robot.fk(q)
    assert errors[-1] < 1e-3
    assert orientation_error_angle(T[:3, :3], target.R) < 1e-2
    assert errors[-1] < errors[5] < errors[0]


def test_commands_respect_velocity_limits_far_from_target() -> None:
    robot = robots.lwr4()
    far = cnmpc.Pose.from_rpy(robot.fk(FIXED_Q0)[:3, 3] + [0.6, 0.6, 0.0], [0, 0, 2.0])
    ctrl = cnmpc.Controller(
        cnmpc.Problem(robot, cnmpc.PoseTarget(far), weights=cnmpc.Weights(Qv=0.0)),
        solver_options=QUIET,
    )
    q = FIXED_Q0.copy()
    saturated = False
    for k in range(15):
        cmd = ctrl.step(q, 0.1 * k)
        assert np.all(np.abs(cmd.v) <= robot.v_max + 1e-9)
        assert np.all(np.abs(cmd.v_pred) <= robot.v_max + 1e-6)
        saturated |= bool(np.any(np.abs(cmd.v) > 0.99 * robot.v_max))
        q = cmd.q_next  # the stream ramps from the last command to this one
    assert saturated, "the test should drive at least one joint to its limit"


def test_command_contents_and_platform_frame() -> None:
    robot = robots.mobile_lwr4()
    q0 = np.r_[0.0, 0.0, 0.7, np.deg2rad([0, -50, 0, 70, 0, -60, 0])]
    start = cnmpc.Pose.from_matrix(robot.fk(q0))
    target = cnmpc.Pose(start.p + np.array([0.0, 0.5, 0.0]), start.R)
    ctrl = cnmpc.Controller(cnmpc.Problem(robot, cnmpc.PoseTarget(target)), solver_options=QUIET)
    cmd = ctrl.step(q0, 0.0)
    assert cmd.q_pred.shape == (11, 10) and cmd.v_pred.shape == (10, 10)
    np.testing.assert_allclose(cmd.q_pred[0], q0)
    # From rest, the stream's ramp covers half of Ts·v over the first sample.
    np.testing.assert_allclose(cmd.q_next, q0 + 0.5 * 0.1 * cmd.v)
    c, s = np.cos(0.7), np.sin(0.7)
    vx, vy = cmd.platform_velocity[:2]
    # (38): world-frame prismatic velocities seen in the rotated platform frame.
    np.testing.assert_allclose(
        [vx, vy], [c * cmd.v[0] + s * cmd.v[1], -s * cmd.v[0] + c * cmd.v[1]]
    )
    np.testing.assert_allclose(np.hypot(vx, vy), np.hypot(cmd.v[0], cmd.v[1]))


@pytest.mark.parametrize(
    ("q", "match"),
    [
        (np.zeros(6), r"shape \(7,\)"),
        (np.r_[np.zeros(6), np.nan], "finite"),
        ("abc", "numeric"),
    ],
)
def test_bad_measurement_is_rejected(
    lwr_controller: cnmpc.Controller, q: object, match: str
) -> None:
    with pytest.raises(cnmpc.InputError, match=match):
        lwr_controller.step(q, 0.0)


def test_bad_time_and_obstacles_are_rejected(lwr_controller: cnmpc.Controller) -> None:
    with pytest.raises(cnmpc.InputError, match="t must be a finite time"):
        lwr_controller.step(FIXED_Q0, float("nan"))
    with pytest.raises(cnmpc.InputError, match="obstacles"):
        lwr_controller.step(FIXED_Q0, 0.0, obstacles=np.ones((2, 2)))
    with pytest.raises(cnmpc.InputError, match="finite"):
        lwr_controller.step(FIXED_Q0, 0.0, obstacles=[[0, 0, np.inf]])


def test_unknown_solver_is_rejected() -> None:
    pb = cnmpc.Problem(robots.lwr4(), cnmpc.PoseTarget(fixed_target()))
    with pytest.raises(cnmpc.InputError, match="unknown solver 'nope'"):
        cnmpc.Controller(pb, solver="nope")


class _FailingBackend:
    """Wraps a backend and fails every solve after the first ``ok`` ones."""

    def __init__(self, inner, ok: int, nan: bool = False) -> None:
        self.inner, self.ok, self.nan = inner, ok, nan
        self.name, self.transcription = "failing", inner.transcription

    def solve(self, p, lbw, ubw, guess) -> SolveResult:
        res = self.inner.solve(p, lbw, ubw, guess)
        self.ok -= 1
        if self.ok >= 0:
            return res
        w = np.full_like(res.w, np.nan) if self.nan else res.w
        return SolveResult(w, res.lam_w, res.lam_g, False, "forced failure", 0, 0.0)


@pytest.mark.parametrize("nan", [False, True])
def test_solver_failure_falls_back_then_stops(nan: bool) -> None:
    pb = cnmpc.Problem(robots.lwr4(), cnmpc.PoseTarget(fixed_target()))
    ctrl = cnmpc.Controller(pb, solver_options=QUIET)
    ctrl.backend = _FailingBackend(ctrl.backend, ok=2, nan=nan)
    q = FIXED_Q0.copy()
    statuses, speeds = [], []
    for k in range(30):
        cmd = ctrl.step(q, 0.1 * k)
        assert np.all(np.isfinite(cmd.v)) and np.all(np.abs(cmd.v) <= pb.robot.v_max)
        statuses.append(cmd.status)
        speeds.append(np.abs(cmd.v).max())
        q = cmd.q_next  # the stream ramps from the last command to this one
    assert statuses[:2] == [StepStatus.SOLVED] * 2
    assert statuses[2:11] == [StepStatus.FALLBACK] * 9  # the rest of the last plan
    assert set(statuses[11:]) == {StepStatus.STOPPING}
    assert speeds[-1] == 0.0
    tail = speeds[11:]
    assert all(tail[i + 1] <= tail[i] + 1e-12 for i in range(len(tail) - 1))


def test_clamp_velocity_keeps_joints_inside_limits() -> None:
    q_min, q_max, v_max = np.array([-1.0, -1.0]), np.array([1.0, 1.0]), np.array([2.0, 2.0])
    v = clamp_velocity(np.array([5.0, np.nan]), np.array([0.95, 0.0]), q_min, q_max, v_max, 0.1)
    np.testing.assert_allclose(v, [0.5, 0.0])
    # Outside a limit: may move back in, never further out.
    v = clamp_velocity(np.array([-1.0, 1.0]), np.array([-1.1, 1.1]), q_min, q_max, v_max, 0.1)
    np.testing.assert_allclose(v, [0.0, 0.0])
    v = clamp_velocity(np.array([1.0, -1.0]), np.array([-1.1, 1.1]), q_min, q_max, v_max, 0.1)
    np.testing.assert_allclose(v, [1.0, -1.0])


def test_decelerate_ramps_to_zero() -> None:
    v, v_max = np.array([2.0, -1.0]), np.array([2.0, 2.0])
    for _ in range(6):
        v_next = decelerate(v, v_max, 0.1)
        assert np.all(np.abs(v_next) <= np.abs(v))
        v = v_next
    np.testing.assert_array_equal(v, 0.0)


def test_joint_measured_outside_limit_moves_back_inside(lwr_controller: cnmpc.Controller) -> None:
    robot = lwr_controller.robot
    q = FIXED_Q0.copy()
    q[1] = robot.q_max[1] + 0.02  # encoder overshoot
    lwr_controller.reset()
    cmd = lwr_controller.step(q, 0.0)
    assert cmd.ok
    assert cmd.v[1] < 0
