"""The clearance guard: in the constraint modes no command takes a test point into a minimum
distance during the next sample, even when the soft constraints' penalty is too weak to be
exact: at the sample's end by default, or at each instant of the motion it is given."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cnmpc import Controller, ObstacleMode, ObstacleSettings, Pose, PoseTarget, Problem, robots
from cnmpc.control import StepStatus
from cnmpc.control.clearance_guard import guard_velocity
from cnmpc.experiment import run_scenario
from cnmpc.ocp.obstacles import Obstacles
from cnmpc.ocp.point_distances import pair_clearances
from cnmpc.scenarios import get_scenario
from cnmpc.scenarios.paper import FIXED_Q0
from cnmpc.scenarios.scenario import static_obstacles
from cnmpc.servo import max_velocity_change

TS = 0.1


def _setup() -> tuple:
    robot = robots.lwr4()
    points = robot.test_points
    tool = robot.test_point_positions(FIXED_Q0, points)[-1]
    return robot, points, tool


def _positions(robot, points):
    """``Q (m, n) -> (m, nR, 3)``, one configuration at a time (the reference)."""
    return lambda Q: np.stack([robot.test_point_positions(q, points) for q in Q])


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
    v_safe, alpha, _ = guard_velocity(
        _positions(robot, points), _d_min(points), obs, FIXED_Q0, v, TS
    )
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
        0.0,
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


def _down_jacobian(robot, points, tool) -> np.ndarray:
    """Joint velocities that move the tool along world −z at 90 % of the velocity limit."""
    J = np.stack(
        [
            (robot.test_point_positions(FIXED_Q0 + 1e-6 * e, points)[-1] - tool) / 1e-6
            for e in np.eye(robot.n_joints)
        ],
        axis=1,
    )
    v = np.linalg.pinv(J) @ np.array([0.0, 0.0, -1.0])
    return v * 0.9 / np.max(np.abs(v) / robot.v_max)


def test_when_no_scale_keeps_clear_the_least_bad_one_is_taken() -> None:
    """A robot that cannot brake in time (here: its family keeps at least half the speed
    towards a point 1 mm outside its minimum distance) enters it at every scale. The guard
    then brakes as hard as it can rather than passing the command on: a stale fallback plan
    into a table is stopped short. A moving point that closes in faster than the command
    retreats is the other case: there the command does better than standing still, and it is
    kept."""
    robot, points, tool = _setup()
    positions, d_min = _positions(robot, points), _d_min(points)
    v = _down_jacobian(robot, points, tool)
    obstacle = tool + np.array([0.0, 0.0, -(points[-1].d_min + 1e-3)])
    obs = Obstacles(obstacle[None])
    assert _clearances(robot, FIXED_Q0, points, obs.points).min() > 0

    def family(a: float) -> np.ndarray:
        return (0.5 + 0.5 * a) * v

    def inside(v_: np.ndarray) -> float:
        return -_clearances(robot, FIXED_Q0 + TS * v_, points, obs.points).min()

    assert inside(family(0.0)) > 1e-3 and inside(v) > inside(family(0.0))
    v_out, alpha, _ = guard_velocity(positions, d_min, obs, FIXED_Q0, v, TS, family=family)
    assert alpha == 0.0
    np.testing.assert_allclose(v_out, family(0.0))

    # The point rises towards the tool at 1 m/s; the command lifts the tool more slowly:
    # both standing still and lifting end inside, lifting less deep.
    down = np.linalg.norm(robot.test_point_positions(FIXED_Q0 + TS * v, points)[-1] - tool)
    up = -v * 0.02 / down  # lifts the tool by about 2 cm in the sample
    moving = Obstacles(obstacle[None], velocities=np.array([[0.0, 0.0, 1.0]]))

    def inside_moving(v_: np.ndarray) -> float:
        later = moving.points + TS * moving.velocities
        return -_clearances(robot, FIXED_Q0 + TS * v_, points, later).min()

    assert 0 < inside_moving(up) < inside_moving(0 * up)
    v_out, alpha, _ = guard_velocity(positions, d_min, moving, FIXED_Q0, up, TS)
    assert alpha == 1.0
    np.testing.assert_array_equal(v_out, up)


def test_a_motion_through_an_obstacle_within_the_sample_is_scaled() -> None:
    """The tool sweeps past an obstacle point: clear at the start and at the end of the
    sample, inside the minimum distance half way. The end alone passes; the motion through
    the sample does not, and the command is scaled until the motion keeps clear."""
    robot, points, tool = _setup()
    q = FIXED_Q0
    J = np.stack(
        [
            (robot.test_point_positions(q + 1e-6 * e, points)[-1] - tool) / 1e-6
            for e in np.eye(robot.n_joints)
        ],
        axis=1,
    )
    v = np.linalg.pinv(J) @ np.array([1.0, 0.0, 0.0])  # the tool along world x
    v *= 0.9 / np.max(np.abs(v) / robot.v_max)

    def tool_at(tau: float, v_: np.ndarray) -> np.ndarray:
        return robot.test_point_positions(q + tau * v_, points)[-1]

    end, mid = tool_at(TS, v), tool_at(TS / 2, v)
    L = float(np.linalg.norm(end - tool))
    side = np.cross(end - tool, [0.0, 0.0, 1.0])
    obstacle = mid + 0.1 * L * side / np.linalg.norm(side)
    obs = Obstacles(obstacle[None])
    d_min = np.full(len(points), 1e-3)
    d_min[-1] = 0.3 * L  # the tool's, the others' tiny: only the tool meets the obstacle
    positions = _positions(robot, points)

    def clearance(tau: float, v_: np.ndarray) -> float:
        return float(np.linalg.norm(tool_at(tau, v_) - obstacle) - d_min[-1])

    assert clearance(0.0, v) > 0.1 * L and clearance(TS, v) > 0.1 * L
    assert clearance(TS / 2, v) < -0.1 * L
    taus = TS * np.arange(1, 5) / 4

    def motion(v_: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return taus, q + np.outer(taus, v_)  # the held velocity, at four instants

    # The end of the sample alone is clear: unchanged.
    assert guard_velocity(positions, d_min, obs, q, v, TS) == (v, 1.0, 0.0)
    v_safe, alpha, _ = guard_velocity(positions, d_min, obs, q, v, TS, motion=motion)
    assert 0.0 < alpha < 1.0
    np.testing.assert_allclose(v_safe, alpha * v)
    # The scaled motion keeps clear all through the sample (checked densely), and stops short
    # of the obstacle no farther than one checked instant needs.
    dense = [clearance(tau, v_safe) for tau in np.linspace(0.0, TS, 101)]
    assert min(dense) >= -1e-6
    assert clearance(TS, v_safe) < 0.3 * L
    # A family other than α·v: the guard returns the family's member.
    slow = 0.1 * v  # itself clear all through the sample
    v_fam, a_fam, _ = guard_velocity(
        positions, d_min, obs, q, v, TS, motion=motion, family=lambda a: slow + a * (v - slow)
    )
    assert 0.0 < a_fam < 1.0
    np.testing.assert_allclose(v_fam, slow + a_fam * (v - slow))
    assert min(clearance(tau, v_fam) for tau in np.linspace(0.0, TS, 101)) >= -1e-6
    assert np.dot(v_fam, v) == pytest.approx(np.dot(v_safe, v), rel=0.05)  # the same stop


def test_weak_penalty_would_collide_but_the_guard_keeps_clear() -> None:
    """fixed-pose-obstacles with its constraints only (no barrier), a slack weight of 1 and one
    more obstacle point on the arm's obstacle-free route (where its tool is 0.8 s in): the
    exact penalty is far too weak, so the optimum cuts through d_min; the guard holds the arm
    at the boundary instead."""
    sc = get_scenario("fixed-pose-obstacles")
    pb = sc.problem
    free = dataclasses.replace(
        sc,
        problem=dataclasses.replace(pb, obstacles=dataclasses.replace(pb.obstacles, mode="none")),
        obstacles=None,
        duration=0.9,
    )
    route = run_scenario(free).log.q
    tool = pb.robot.test_point_positions(route[8])[-1]
    points = np.vstack([sc.obstacles(0.0).points, tool])
    weak = dataclasses.replace(pb.obstacles, mode="constraint", slack_weight=1.0)
    sc = dataclasses.replace(
        sc,
        problem=dataclasses.replace(pb, obstacles=weak),
        obstacles=static_obstacles(points),
        duration=4.0,
    )
    res = run_scenario(sc)
    m = res.metrics
    assert m["guarded_steps"] > 0
    assert m["collision_steps"] == 0 and m["min_clearance_m"] >= -1e-6
    assert m["solver_failures"] == 0
    assert set(res.log.status) <= {StepStatus.SOLVED.value, StepStatus.GUARDED.value}


def test_a_guarded_command_keeps_the_joint_limits_the_clamp_kept() -> None:
    """A joint 1 cm below its limit, moving towards it at 0.5 rad/s, with an obstacle point
    just ahead of the flange: the clamp stops it at the limit (the ramp covers
    ``Ts·(v_last + v)/2``, so that takes a reversing command), and the guard's scaled command
    may not undo that. It may pass the limit only as far as braking as hard as the
    acceleration limits allow must."""
    robot = robots.lwr4()
    pb = Problem(
        robot,
        PoseTarget(Pose.from_matrix(robot.fk(FIXED_Q0))),
        horizon=5,
        obstacles=ObstacleSettings(mode=ObstacleMode.CONSTRAINT, slots=2, self_collision=False),
    )
    ctrl = Controller(pb, solver_options={"sb": "yes", "max_iter": 50})
    j, i = 5, 7  # joint 6; the flange's test point
    q = FIXED_Q0.copy()
    q[j] = robot.q_max[j] - 0.01
    v0 = np.zeros(robot.n_joints)
    v0[j] = 0.5
    P0, P1 = (robot.test_point_positions(x) for x in (q, q + TS * v0))
    ahead = (P1[i] - P0[i]) / np.linalg.norm(P1[i] - P0[i])
    obstacle = P0[i] + (robot.test_points[i].d_min + 0.01) * ahead
    ctrl.reset(v0=v0)
    cmd = ctrl.step(q, 0.0, obstacle[None])
    assert cmd.status is StepStatus.GUARDED
    dv_max = max_velocity_change(robot.a_max, robot.j_max, TS)
    q_next = q + TS * (v0 + cmd.v) / 2
    forced = q + TS * (2 * v0 - dv_max) / 2  # the hardest braking
    assert np.all(q_next <= np.maximum(np.maximum(robot.q_max, q), forced) + 1e-9)


def test_a_pair_held_at_its_boundary_does_not_creep_inside() -> None:
    """A static pair 0.5 µm inside its boundary, pushed 1 µm deeper each sample: the guard
    keeps its depth within the 1 µm tolerance over many steps (it used to allow "now plus
    1 µm" every step, and the Panda campaign's pairs crept to −1.7 µm)."""

    def extra(Q: np.ndarray) -> np.ndarray:
        return -0.5e-6 - np.atleast_2d(Q)[:, :1]  # clearance [m] falls as q grows

    none = Obstacles(np.zeros((0, 3)))
    q, v, Ts = np.zeros(1), np.array([1e-5]), 0.1  # 1 µm deeper per sample at α = 1
    worst = 0.0
    for _ in range(30):
        cmd, _, _ = guard_velocity(lambda Q: np.zeros((len(Q), 0, 3)), np.zeros(0), none, q, v,
                                Ts, extra=extra)  # fmt: skip
        q = q + Ts * cmd
        worst = min(worst, float(extra(q)[0, 0]))
    assert -1e-6 <= worst < -0.5e-6  # it went in up to the tolerance, not beyond
    # A deeper pair keeps the tolerance of slack on its total depth, as before.
    deep = lambda Q: -5e-6 - np.atleast_2d(Q)[:, :1]  # noqa: E731
    cmd, alpha, _ = guard_velocity(lambda Q: np.zeros((len(Q), 0, 3)), np.zeros(0), none,
                                np.zeros(1), v, Ts, extra=deep)  # fmt: skip
    assert alpha == 1.0
