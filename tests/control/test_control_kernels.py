"""The compiled kernels give the same bits as the NumPy code they replace: the guard's
ramp-and-brake motion (within the limits, beyond them, at rest, one joint moving) and the
command clamp (inside, at and beyond the joint limits, non-finite commands)."""

from __future__ import annotations

import numpy as np
import pytest

from cnmpc import robots
from cnmpc.control import kernels
from cnmpc.control.guard_motion import brake_times, ramp_and_brake
from cnmpc.control.safety import clamp_velocity
from cnmpc.servo import max_velocity_change
from cnmpc.servo.ramp import RampTimes

TS = 0.1

pytestmark = pytest.mark.skipif(kernels.library() is None, reason="needs a C compiler")


def _setup():
    robot = robots.lwr4()
    dv = max_velocity_change(robot.a_max, robot.j_max, TS)
    times = brake_times(TS, 4, 8)
    ramp = RampTimes.at(robot.j_max, TS, times[0])
    return robot, dv, times, ramp


def _commands(robot, dv, rng):
    """Random last commands and commands: small, near and beyond the limits, at rest, one
    joint moving, exact zeros and negative zeros."""
    n, vm = robot.n_joints, robot.v_max
    cases = []
    for _ in range(40):
        last = np.clip(rng.normal(size=n) * vm * 0.5, -vm, vm)
        cases.append((last, np.clip(last + rng.uniform(-1, 1, n) * dv, -vm, vm)))
    cases.append((np.zeros(n), np.zeros(n)))
    one = np.zeros(n)
    one[3] = dv[3] * 0.7
    cases.append((np.zeros(n), one))
    cases.append((-0.0 * one, -one))
    cases.append((vm * 0.99, vm * 1.2))  # beyond the limits: the saturated loop
    cases.append((vm, -vm))
    return cases


def test_the_motion_is_bit_for_bit_the_numpy_one() -> None:
    robot, dv, times, ramp = _setup()
    rng = np.random.default_rng(3)
    fast = kernels.RampBrake(ramp, dv, robot.v_max, times, kernels.library())
    lengths = set()
    for last, v in _commands(robot, dv, rng):
        q = rng.uniform(robot.q_min, robot.q_max)
        tau_ref, Q_ref = ramp_and_brake(q, last, ramp, dv, robot.v_max, times)(v)
        tau, Q = fast.motion(q, last)(v)
        np.testing.assert_array_equal(tau, tau_ref)
        np.testing.assert_array_equal(Q, Q_ref)
        lengths.add(len(tau))
    assert len(lengths) >= 4  # motions of several lengths: braking ends at different samples


def test_motions_made_earlier_keep_their_start() -> None:
    """Two motions alive at once (different measurements) each start from their own."""
    robot, dv, times, ramp = _setup()
    fast = kernels.RampBrake(ramp, dv, robot.v_max, times, kernels.library())
    q1, q2, v = np.zeros(7), np.full(7, 0.3), np.full(7, 0.05)
    first, second = fast.motion(q1, np.zeros(7)), fast.motion(q2, np.zeros(7))
    ref = ramp_and_brake(q1, np.zeros(7), ramp, dv, robot.v_max, times)(v)
    np.testing.assert_array_equal(first(v)[1], ref[1])
    assert not np.array_equal(second(v)[1], ref[1])


def test_the_clamp_is_bit_for_bit_the_numpy_one() -> None:
    robot, dv, _, _ = _setup()
    rng = np.random.default_rng(4)
    fast = kernels.Clamp(robot.q_min, robot.q_max, robot.v_max, TS, dv, kernels.library())
    span = robot.q_max - robot.q_min
    for k in range(200):
        # Inside, near and beyond the joint limits; commands beyond the velocity limits.
        q = robot.q_min + span * rng.uniform(-0.05, 1.05, size=7)
        last = np.clip(rng.normal(size=7) * robot.v_max, -robot.v_max, robot.v_max)
        v = rng.normal(size=7) * robot.v_max * 1.5
        if k % 10 == 0:
            v[k % 7] = [np.nan, np.inf, -np.inf][k % 3]
        ref = clamp_velocity(v, q, robot.q_min, robot.q_max, robot.v_max, TS, last, dv)
        np.testing.assert_array_equal(fast(v, q, last), ref)


def test_a_clamped_command_clamps_to_itself() -> None:
    """The guard's family at α = 1 is the command itself (``guard_velocity`` checks the motion
    of ``v``, the controller's family is the clamp of ``α·v``): each limit is a clip, and a
    clip of the last clip's result selects it again, whether the limits overlap or not."""
    robot, dv, _, _ = _setup()
    rng = np.random.default_rng(5)
    span = robot.q_max - robot.q_min
    for lib in (kernels.library(), None):
        clamp = kernels.Clamp(robot.q_min, robot.q_max, robot.v_max, TS, dv, lib)
        for _ in range(300):
            # Near and beyond the joint limits (where the position and rate limits disagree).
            q = robot.q_min + span * rng.choice([0.0, 1.0], 7) + span * rng.uniform(-0.03, 0.03, 7)
            last = np.clip(rng.normal(size=7) * robot.v_max, -robot.v_max, robot.v_max)
            v = clamp(rng.normal(size=7) * robot.v_max * 1.5, q, last)
            np.testing.assert_array_equal(clamp(1.0 * v, q, last), v)


def test_without_a_compiler_the_numpy_code_runs() -> None:
    robot, dv, times, ramp = _setup()
    q, last, v = np.zeros(7), np.zeros(7), np.full(7, 0.05)
    slow = kernels.RampBrake(ramp, dv, robot.v_max, times, None)
    ref = ramp_and_brake(q, last, ramp, dv, robot.v_max, times)(v)
    np.testing.assert_array_equal(slow.motion(q, last)(v)[1], ref[1])
    clamp = kernels.Clamp(robot.q_min, robot.q_max, robot.v_max, TS, dv, None)
    np.testing.assert_array_equal(
        clamp(v, q, last), clamp_velocity(v, q, robot.q_min, robot.q_max, robot.v_max, TS, last, dv)
    )


def test_a_controller_commands_the_same_bits_with_and_without_the_kernels(monkeypatch) -> None:
    """fixed-pose-obstacles with its constraints only, a slack weight of 1 (too weak to be
    exact) and one more obstacle point between the tool and its target, so that the guard
    scales commands: the controller with the kernels and one with the NumPy code send the
    same commands, the guarded ones included."""
    import dataclasses

    from cnmpc import Controller
    from cnmpc.control import StepStatus
    from cnmpc.scenarios import get_scenario

    sc = get_scenario("fixed-pose-obstacles")
    weak = dataclasses.replace(sc.problem.obstacles, mode="constraint", slack_weight=1.0)
    pb = dataclasses.replace(sc.problem, obstacles=weak, horizon=5)
    q0 = np.asarray(sc.q0, dtype=float)
    tool = pb.robot.test_point_positions(q0)[-1]
    points = np.vstack([sc.obstacles(0.0).points, 0.5 * (tool + pb.task.target.p)])
    fast = Controller(pb, "rti")
    with monkeypatch.context() as m:
        m.setattr(kernels, "library", lambda compiler="gcc": None)
        slow = Controller(pb, "rti")
    assert fast._guard.clamp._lib is not None and slow._guard.clamp._lib is None
    q_f = q_s = q0
    statuses = []
    for k in range(30):
        a, b = fast.step(q_f, k * pb.Ts, points), slow.step(q_s, k * pb.Ts, points)
        np.testing.assert_array_equal(a.v, b.v)
        assert a.status == b.status
        statuses.append(a.status)
        q_f, q_s = a.q_next, b.q_next
    assert StepStatus.GUARDED in statuses and StepStatus.SOLVED in statuses


@pytest.mark.parametrize("name", ["fixed-pose", "mobile-path-constrained", "panda-self-collision"])
def test_the_bounds_are_bit_for_bit_the_transcriptions(name: str) -> None:
    """With and without a path parameter and a slack; joints inside, near and beyond their
    limits (the return trajectories relax the bounds), moving either way."""
    from cnmpc.ocp.transcription import transcribe
    from cnmpc.scenarios import get_scenario

    tr = transcribe(get_scenario(name).problem)
    robot = tr.problem.robot
    fast = kernels.Bounds(tr, kernels.library())
    rng = np.random.default_rng(5)
    lo = np.where(np.isfinite(robot.q_min), robot.q_min, -3.0)
    hi = np.where(np.isfinite(robot.q_max), robot.q_max, 3.0)
    relaxed = 0
    for _ in range(50):
        q0 = lo + (hi - lo) * rng.uniform(-0.03, 1.03, size=robot.n_joints)
        v0 = rng.uniform(-1, 1, size=robot.n_joints) * robot.v_max
        theta0 = float(rng.uniform(0, 1))
        ref = tr.bounds(q0, theta0, v0)
        got = fast(q0, theta0, v0)
        np.testing.assert_array_equal(got[0], ref[0])
        np.testing.assert_array_equal(got[1], ref[1])
        qi = np.stack(tr.x_idx)[1:, : robot.n_joints]
        relaxed += bool(np.any(ref[0][qi] < robot.q_min) or np.any(ref[1][qi] > robot.q_max))
    assert relaxed >= 5  # the return trajectories were exercised
    slow = kernels.Bounds(tr, None)
    np.testing.assert_array_equal(slow(q0, theta0, v0)[0], tr.bounds(q0, theta0, v0)[0])
