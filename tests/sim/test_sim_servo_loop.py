"""The closed loop through the servo stream: plants, delay, the log and its metrics."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cnmpc import Controller, robots
from cnmpc.cli import main
from cnmpc.errors import InputError
from cnmpc.scenarios import get_scenario
from cnmpc.servo import ServoSegment, ServoStream
from cnmpc.servo.differences import stream_derivatives
from cnmpc.sim import KinematicPlant, RunLog, simulate
from cnmpc.sim.metrics import compute_metrics, stream_limits
from cnmpc.sim.mjcf import ServoSettings
from cnmpc.sim.mujoco_plant import MujocoPlant
from cnmpc.sim.plants import ImperfectPlant
from cnmpc.sim.realtime import DelayCompensatedController

A_MAX, J_MAX = 10.0, 5000.0  # [rad/s², rad/s³] per joint: a stream other than the robot's


def _stream(robot: object, Ts: float, rate: float = 1000.0) -> ServoStream:
    n = robot.n_joints
    return ServoStream(robot.v_max, np.full(n, A_MAX), np.full(n, J_MAX), Ts, rate)


@pytest.fixture(scope="module")
def fixed_pose() -> tuple:
    sc = get_scenario("fixed-pose")
    ctrl = Controller(sc.problem, solver_options={"sb": "yes"})
    log = simulate(ctrl, sc.q0, 15)  # the LWR's own limits
    return sc, ctrl, log


def test_kinematic_plant_moves_by_the_integral_of_the_stream(fixed_pose: tuple) -> None:
    sc, _, log = fixed_pose
    Ts, m = sc.problem.Ts, 100
    assert log.t_servo.shape == (15 * m + 1,) and log.v_servo.shape == (15 * m + 1, 7)
    np.testing.assert_allclose(log.t_servo[::m], np.r_[log.t, log.t[-1] + Ts], atol=1e-12)
    np.testing.assert_array_equal(log.v_servo[0], 0.0)  # from rest
    # q(k+1) − q(k) against the trapezoid of the 1 kHz samples (off by ≤ Ts·dt²·j/12).
    v, j_max = log.v_servo, sc.problem.robot.j_max
    trap = 0.5e-3 * (v[:-1] + v[1:])
    per_sample = trap.reshape(15, m, 7).sum(axis=1)
    np.testing.assert_allclose(
        np.diff(log.q, axis=0), per_sample[:-1], atol=Ts * 1e-6 * j_max.max() / 12
    )
    # The OCP keeps each change within one sample's reach: the stream gets to every command
    # at the next sample, over the symmetric one-sample ramp: Ts·(v_k−1 + v_k)/2.
    np.testing.assert_allclose(v[m::m], log.v, atol=1e-12)
    v_prev = np.vstack([np.zeros(7), log.v[:-2]])
    np.testing.assert_allclose(np.diff(log.q, axis=0), Ts * (v_prev + log.v[:-1]) / 2, atol=1e-12)


def test_metrics_check_the_stream_against_its_limits(fixed_pose: tuple) -> None:
    sc, _, log = fixed_pose
    m = compute_metrics(log, sc, "ipopt")
    lv = m["limit_violation"]
    assert lv["acceleration"] == 0.0 and lv["jerk"] == 0.0 and lv["velocity"] == 0.0
    # The first commands change by all that one sample allows: the stream is at its limits.
    assert 0.99 <= m["max_acceleration_ratio"] <= 1 + 1e-9
    assert 0.99 <= m["max_jerk_ratio"] <= 1 + 1e-9
    ms = log.solve_ms
    assert m["solve_time_ms"]["p95"] <= m["solve_time_ms"]["p99"] <= ms.max()
    # A velocity step in the stream is an acceleration of Δv/dt beyond the limit.
    v = log.v_servo.copy()
    v[500:, 2] += 0.02
    stepped = RunLog(**{**log.__dict__, "v_servo": v})
    excess = stream_limits(stepped)
    dv = v[500, 2] - v[499, 2]
    assert excess is not None
    a_max = sc.problem.robot.a_max[2]
    assert excess.acceleration == pytest.approx(abs(dv) / 1e-3 - a_max, rel=1e-9)
    assert excess.jerk > 0 and excess.jerk_ratio > 1.0


def test_finite_differences_of_a_cubic() -> None:
    t = np.arange(0, 50) * 1e-3
    v = np.c_[t**3, -2 * t**2]
    d = stream_derivatives(t, v)
    mid = t[1:] - 0.5e-3
    np.testing.assert_allclose(d.acceleration[1:, 0], 3 * mid**2 + 0.25e-6, rtol=1e-9)
    np.testing.assert_allclose(d.acceleration[1:, 1], -4 * mid, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(d.jerk[2:, 0], 6 * (t[2:] - 1e-3), rtol=1e-6)
    assert d.acceleration[0].tolist() == [0.0, 0.0]  # at rest before the start
    with pytest.raises(InputError, match="must be increasing"):
        stream_derivatives(t[::-1], v)


def test_logs_without_a_stream_save_and_load(tmp_path: Path, fixed_pose: tuple) -> None:
    sc, _, log = fixed_pose
    log.save(tmp_path / "log.npz")
    back = RunLog.load(tmp_path / "log.npz")
    np.testing.assert_array_equal(back.v_servo, log.v_servo)
    np.testing.assert_array_equal(back.j_max, log.j_max)
    # A log written before the stream existed still loads.
    old = {k: v for k, v in log.__dict__.items() if k not in {"t_servo", "v_servo", "a_servo"}}
    old = {k: v for k, v in old.items() if k not in {"a_max", "j_max"}}
    np.savez_compressed(tmp_path / "old.npz", **old)
    back = RunLog.load(tmp_path / "old.npz")
    assert not back.has_stream and back.v_servo.shape == (0, 7)
    m = compute_metrics(back, sc, "ipopt")  # nothing to check the limits on
    assert m["limit_violation"]["acceleration"] is None and m["max_jerk_ratio"] is None


def test_bad_streams_are_named(fixed_pose: tuple) -> None:
    sc, ctrl, _ = fixed_pose
    with pytest.raises(InputError, match=r"servo must have 7 joints and Ts 0\.1"):
        simulate(ctrl, sc.q0, 2, servo=_stream(sc.problem.robot, 0.05))
    with pytest.raises(InputError, match="whole number"):
        simulate(ctrl, sc.q0, 2, servo_rate=3.0)


def _segments(robot: object, Ts: float, targets: list[np.ndarray]) -> list[ServoSegment]:
    stream = _stream(robot, Ts)
    return [stream.segment(v) for v in targets]


def test_delay_applies_the_stream_of_the_previous_sample() -> None:
    robot = robots.lwr4()
    segs = _segments(robot, 0.1, [np.full(7, 0.5), np.full(7, -0.2)])
    plant = ImperfectPlant(KinematicPlant(), delay=1)
    plant.reset(np.zeros(7))
    plant.apply_stream(segs[0])
    np.testing.assert_array_equal(plant.read(), 0.0)  # at rest until the first arrives
    plant.apply_stream(segs[1])
    np.testing.assert_allclose(plant.read(), segs[0].dq[-1])


def test_mujoco_tracks_the_stream_closer_than_a_held_step() -> None:
    robot = robots.lwr4()
    q0 = np.deg2rad([0, 30, 0, -60, 0, 60, 0])
    v = 0.3 * robot.v_max * np.sign(np.arange(7) % 3 - 1)
    segs = _segments(robot, 0.1, [v] * 5)
    kin, kin_held = KinematicPlant(), KinematicPlant()
    mj, held = MujocoPlant(robot), MujocoPlant(robot)
    for p in (kin, kin_held, mj, held):
        p.reset(q0)
    for seg in segs:
        kin.apply_stream(seg)
        mj.apply_stream(seg)
        kin_held.apply(seg.v[-1], 0.1)
        held.apply(seg.v[-1], 0.1)
    # Each against the kinematic model driven the same way: a smooth set point is followed
    # with less servo lag than a step.
    stream_err = np.abs(mj.read() - kin.read()).max()
    held_err = np.abs(held.read() - kin_held.read()).max()
    assert stream_err < 0.5 * held_err
    assert stream_err < 0.01 * np.abs(v).max()
    np.testing.assert_allclose(mj.velocity(), v, atol=1e-3)
    # A stream that holds one velocity is exactly the held command.
    a, b = MujocoPlant(robot), MujocoPlant(robot)
    for p in (a, b):
        p.reset(q0)
    t = np.arange(1, 101) * 1e-3
    a.apply_stream(ServoSegment(t, np.tile(v, (100, 1)), np.zeros((100, 7)), t[:, None] * v))
    b.apply(v, 0.1)
    np.testing.assert_array_equal(a.read(), b.read())


def test_the_drives_feed_forward_follows_a_stream_at_the_acceleration_limit() -> None:
    """From rest to half the velocity limits and back to rest, at the acceleration and jerk
    limits. With the drives' dynamics model fed forward, MuJoCo is ahead of the kinematic plant
    by no more than half a servo period of motion (each 1 ms set point is the velocity at the
    period's end) and stops where it does. The PI loop alone lags by five times that."""
    robot = robots.lwr4()
    q0 = np.deg2rad([0, 30, 0, -60, 0, 60, 0])
    v = 0.5 * robot.v_max
    segs = _segments(robot, 0.1, [v] * 6 + [np.zeros(7)] * 6)
    kin = KinematicPlant()
    plants = {ff: MujocoPlant(robot, servo=ServoSettings(feedforward=ff)) for ff in (True, False)}
    for p in (kin, *plants.values()):
        p.reset(q0)
    err = {ff: np.zeros(7) for ff in plants}
    for seg in segs:
        kin.apply_stream(seg)
        for ff, p in plants.items():
            p.apply_stream(seg)
            err[ff] = np.maximum(err[ff], np.abs(p.read() - kin.read()))
    half_period = 0.5 * 1e-3 * v  # [rad]
    assert plants[True].saturated_steps == 0
    assert np.all(err[True] <= half_period + 2e-5)
    np.testing.assert_allclose(plants[True].read(), kin.read(), atol=1e-5)
    assert err[False].max() > 5 * (half_period.max() + 2e-5)


def test_cnmpc_run_streams_with_the_robots_limits(tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert (
        main(["run", "fixed-pose", "--steps", "4", "--out", str(out), "--servo-rate", "500"]) == 0
    )
    m = json.loads((out / "metrics.json").read_text())
    assert m["servo_rate_hz"] == 500.0 and m["limit_violation"]["acceleration"] == 0.0
    assert m["limit_violation"]["jerk"] == 0.0 and m["max_acceleration_ratio"] > 0.5
    log = RunLog.load(out / "log.npz")
    assert log.t_servo.shape == (4 * 50 + 1,)
    np.testing.assert_allclose(np.diff(log.t_servo), 2e-3)
    np.testing.assert_array_equal(log.a_max, robots.lwr4().a_max)
    assert (out / "servo.png").stat().st_size > 5000


def test_delay_compensation_predicts_with_the_stream() -> None:
    sc = get_scenario("fixed-pose")
    ctrl = DelayCompensatedController(sc.problem, solver_options={"sb": "yes"}, delay=1)
    log = simulate(ctrl, sc.q0, 12, plant=ImperfectPlant(KinematicPlant(), delay=1))
    # It plans from where the robot is when the command acts: one sample later.
    np.testing.assert_allclose(log.q_pred[1:-1, 0], log.q[2:], atol=1e-7)
    held = log.q[1:-1] + sc.problem.Ts * log.v[:-2]  # what q + Ts·v would have predicted
    assert np.abs(held - log.q[2:]).max() > 1e-3


def test_delay_compensation_warm_up_leaves_the_first_step_warm() -> None:
    sc = get_scenario("fixed-pose")
    ctrl = DelayCompensatedController(sc.problem, solver_options={"sb": "yes"}, delay=1)
    first = ctrl.warm_up(sc.q0, 0.0)
    step = ctrl.step(sc.q0, 0.0)  # the same problem (planned for t + Ts), from its solution
    assert step.iterations <= 5 < first.iterations
    np.testing.assert_allclose(step.v, first.v, atol=1e-8)
