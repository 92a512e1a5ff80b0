"""Faults a real robot delivers, in closed loop: none may stop the controller.

Measured joints outside their limits, a target outside the workspace, a singular start, an
obstacle appearing inside a minimum distance, and a solver that fails, returns NaN, is late
or raises. Each step's command must be finite and within the velocity limits.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

import cnmpc
from cnmpc import robots
from cnmpc.control import StepStatus
from cnmpc.ocp import ObstacleMode, ObstacleSettings
from cnmpc.scenarios.paper import FIXED_Q0
from cnmpc.scenarios.scenario import Scenario
from cnmpc.servo import max_velocity_change
from cnmpc.sim import simulate
from cnmpc.sim.clearance import clearance
from cnmpc.sim.metrics import compute_metrics
from cnmpc.solvers import SolveResult

QUIET = {"sb": "yes"}
SHOULDER = np.array([0.0, 0.0, 0.3105])  # LWR IV axis 2 [m]
REACH = 0.40 + 0.39 + 0.078  # shoulder → flange, stretched [m]


def _safe(cmd: cnmpc.Command, robot: cnmpc.RobotModel) -> bool:
    return bool(np.all(np.isfinite(cmd.v)) and np.all(np.abs(cmd.v) <= robot.v_max + 1e-12))


def _controller(target: cnmpc.Pose, **kw: object) -> cnmpc.Controller:
    pb = cnmpc.Problem(robots.lwr4(), cnmpc.PoseTarget(target), **kw)
    return cnmpc.Controller(pb, solver_options=QUIET)


def test_joints_measured_outside_limits_come_back_inside() -> None:
    robot = robots.lwr4()
    ctrl = _controller(cnmpc.Pose.from_matrix(robot.fk(FIXED_Q0)))
    q = FIXED_Q0.copy()
    q[1] = robot.q_max[1] + 0.03  # overshoot by encoder noise
    q[3] = robot.q_min[3] - 0.01
    for k in range(10):
        cmd = ctrl.step(q, 0.1 * k)
        assert cmd.ok and _safe(cmd, robot)
        q = q + 0.1 * cmd.v
    assert np.all(q <= robot.q_max + 1e-9) and np.all(q >= robot.q_min - 1e-9)


def test_target_outside_workspace_is_tracked_as_close_as_possible_and_reported() -> None:
    robot = robots.lwr4()
    far = SHOULDER + np.array([2.0, 0.0, 0.0])  # 2 m from the shoulder, reach < 0.87 m
    start_R = robot.fk(FIXED_Q0)[:3, :3]
    # Position only, so that the closest reachable point is a matter of geometry.
    pos = [1.0, 1.0, 1.0, 0.0, 0.0, 0.0]
    w = cnmpc.Weights(Qq=0.0, Qe=np.multiply(100, pos), Re=np.multiply(1000, pos))
    pb = cnmpc.Problem(robot, cnmpc.PoseTarget(cnmpc.Pose(far, start_R)), weights=w)
    sc = Scenario("far", "far target", pb, FIXED_Q0, duration=8.0)
    ctrl = cnmpc.Controller(pb, solver_options=QUIET)
    log = simulate(ctrl, sc.q0, sc.steps)
    m = compute_metrics(log, sc, "ipopt")
    final = m["position_error_m"]["final"]
    # Geometry bounds what is achievable: no configuration gets closer than 2 m − reach.
    assert 2.0 - REACH - 1e-6 <= final <= 2.0 - REACH + 0.02
    assert not m["reached"] and m["target_unreachable"]
    assert set(log.status) == {"solved"} and np.all(np.abs(log.v) <= robot.v_max + 1e-12)


def test_reachable_target_is_not_reported_unreachable() -> None:
    robot = robots.lwr4()
    goal = robot.fk(FIXED_Q0 + 0.2)
    pb = cnmpc.Problem(robot, cnmpc.PoseTarget(cnmpc.Pose.from_matrix(goal)))
    sc = Scenario("near", "near target", pb, FIXED_Q0, duration=5.0, position_tol=1e-2)
    log = simulate(cnmpc.Controller(pb, solver_options=QUIET), sc.q0, sc.steps)
    m = compute_metrics(log, sc, "ipopt")
    assert m["reached"] and not m["target_unreachable"]


def test_singular_start_stretched_straight_up() -> None:
    robot = robots.lwr4()
    q = np.zeros(7)  # every joint axis aligned or coplanar: the Jacobian loses rank
    goal = cnmpc.Pose.from_matrix(robot.fk(FIXED_Q0))
    ctrl = _controller(goal)
    for k in range(60):
        cmd = ctrl.step(q, 0.1 * k)
        assert _safe(cmd, robot)
        q = q + 0.1 * cmd.v
    assert np.linalg.norm(robot.fk(q)[:3, 3] - goal.p) < 1e-2


def _position_jacobian(robot: cnmpc.RobotModel, q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    p0 = robot.fk(q)[:3, 3]
    cols = [(robot.fk(q + h * e)[:3, 3] - p0) / h for e in np.eye(len(q))]
    return np.array(cols).T


def test_singular_start_has_rank_deficient_position_jacobian() -> None:
    # The reference for the test above: at q = 0 axes 1, 3, 5, 7 lie on the arm's line and
    # 2, 4, 6 are parallel, so the tool can move in one direction only (rank 1 of 3).
    J = _position_jacobian(robots.lwr4(), np.zeros(7))
    assert np.linalg.matrix_rank(J, tol=1e-4) == 1


def test_obstacle_appearing_inside_minimum_distance() -> None:
    robot = robots.lwr4()
    goal = cnmpc.Pose.from_matrix(robot.fk(FIXED_Q0))
    ctrl = _controller(goal, obstacles=ObstacleSettings(mode=ObstacleMode.CONSTRAINT))
    points = ctrl.problem.test_points
    q = FIXED_Q0.copy()
    elbow = robot.test_point_positions(q, points)[3]
    obstacle = (elbow + np.array([0.0, 0.1, 0.0]))[None]  # 0.1 m: half the 0.2 m d_min
    cl = []
    for k in range(15):
        obs = obstacle if k >= 3 else None
        cmd = ctrl.step(q, 0.1 * k, obs)
        assert _safe(cmd, robot)
        q = q + 0.1 * cmd.v
        if obs is not None:
            cl.append(clearance(robot, q, points, obstacle))
    assert cl[0] < 0  # it did appear inside
    assert cl[-1] > -1e-3  # and the robot got out within 1.2 s


class _FaultyBackend:
    """Delegates the first ``ok`` solves, then fails in one way: ``fail``, ``nan``, ``slow``
    (correct but late) or ``raise``."""

    def __init__(self, inner, ok: int, fault: str) -> None:
        self.inner, self.ok, self.fault = inner, ok, fault
        self.name, self.transcription = f"faulty-{fault}", inner.transcription

    def solve(self, p, lbw, ubw, guess) -> SolveResult:
        self.ok -= 1
        if self.ok < 0 and self.fault == "raise":
            raise RuntimeError("solver crashed")
        res = self.inner.solve(p, lbw, ubw, guess)
        if self.ok >= 0:
            return res
        if self.fault == "slow":
            time.sleep(0.06)
            return res
        w = np.full_like(res.w, np.nan) if self.fault == "nan" else res.w
        return SolveResult(w, res.lam_w, res.lam_g, False, f"forced {self.fault}", 0, 0.0)


@pytest.mark.parametrize("fault", ["fail", "nan", "slow", "raise"])
def test_solver_faults_fall_back_then_stop_and_are_counted(fault: str) -> None:
    robot = robots.lwr4()
    far = cnmpc.Pose.from_rpy(robot.fk(FIXED_Q0)[:3, 3] + [0.4, 0.4, -0.2], [0.5, 0.3, 1.0])
    pb = cnmpc.Problem(robot, cnmpc.PoseTarget(far), horizon=6)
    ctrl = cnmpc.Controller(pb, solver_options=QUIET)
    # simulate() warms the controller up first (one solve), then 3 steps solve.
    ctrl.backend = _FaultyBackend(ctrl.backend, ok=4, fault=fault)  # only this controller

    def budget(k: int, cmd: cnmpc.Command) -> None:
        # A 30 ms budget from step 3 on (the slow backend sleeps 60 ms), none before, so
        # that a loaded machine cannot make the first steps late.
        if k == 2:
            ctrl.max_solve_time = 30.0

    sc = Scenario("faults", "injected solver faults", pb, FIXED_Q0, duration=2.0)
    log = simulate(ctrl, sc.q0, sc.steps, on_step=budget)
    st = list(log.status)
    # 3 solved, then the 5 remaining velocities of the last 6-step plan, then a ramp to rest.
    assert st[:3] == ["solved"] * 3
    assert st[3:8] == ["fallback"] * 5
    assert set(st[8:]) == {"stopping"}
    assert np.all(np.isfinite(log.v)) and np.all(np.abs(log.v) <= robot.v_max + 1e-12)
    speed = np.abs(log.v[8:]).max(axis=1)
    assert np.all(np.diff(speed) <= 1e-12) and speed[-1] == 0.0
    # Deceleration within the limits: at most v_max·Ts/STOP_TIME per step and joint.
    dv = np.abs(np.diff(log.v[7:], axis=0))
    assert np.all(dv <= robot.v_max * 0.1 / 0.5 + 1e-9)
    # Every command, solved, fallback or stopping, within the acceleration limits of the one
    # before (the first of rest).
    dv_max = max_velocity_change(robot.a_max, robot.j_max, pb.Ts)
    assert np.all(np.abs(np.diff(log.v, axis=0, prepend=0.0)) <= dv_max + 1e-12)
    m = compute_metrics(log, sc, "ipopt")
    assert m["solver_failures"] == sc.steps - 3
    assert m["fallback_steps"] == 5 and m["stopping_steps"] == sc.steps - 8


def test_ipopt_stops_at_the_time_budget_itself() -> None:
    # A 0.1 ms budget IPOPT cannot meet: every solve of the loop returns at the budget (the
    # iteration deadline, or max_wall_time behind it), and the controller follows the
    # warm-up's plan instead of waiting for a late solution. The warm-up's cold solve has no
    # budget: it runs before the loop.
    robot = robots.lwr4()
    far = cnmpc.Pose.from_rpy(robot.fk(FIXED_Q0)[:3, 3] + [0.4, 0.4, -0.2], [0.5, 0.3, 1.0])
    pb = cnmpc.Problem(robot, cnmpc.PoseTarget(far))
    ctrl = cnmpc.Controller(pb, solver_options=QUIET, max_solve_time=0.1)
    assert ctrl.warm_up(FIXED_Q0, 0.0).solver_status == "Solve_Succeeded"
    for k in range(3):
        cmd = ctrl.step(FIXED_Q0, 0.1 * k)
        assert cmd.status is StepStatus.FALLBACK and _safe(cmd, robot)
        assert cmd.solver_status in ("User_Requested_Stop", "Maximum_WallTime_Exceeded"), k
        assert cmd.iterations <= 1, k
