"""Property: on random robots, starts, targets and obstacles the controller never raises and
every command is finite, within the velocity limits and within the acceleration limits of the
command before (``|v_k − v_{k−1}| ≤ max_velocity_change(a_max, j_max, Ts)``).

Random DH chains of 3–10 joints mixing revolute and prismatic joints, with random
acceleration and jerk limits, a start inside the limits, at rest or at full speed, a random
target pose (often unreachable), random obstacle points (some inside a minimum distance), in
every obstacle mode. Examples are few and horizons short: building a CasADi problem costs
0.1–1 s.
"""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import cnmpc
from cnmpc.ocp import ObstacleMode, ObstacleSettings
from cnmpc.servo import ServoStream, max_velocity_change
from cnmpc.servo.differences import stream_derivatives

QUIET = {"sb": "yes", "max_iter": 50}
STEPS = 6


def random_robot(rng: np.random.Generator, n: int) -> cnmpc.RobotModel:
    """A DH chain of n joints, about a third prismatic, with a test point on every link and
    acceleration and jerk limits spread over decades (both cases of the largest velocity
    change per sample: the ramp holding ``a_max`` and the jerk-limited triangle)."""
    kinds = ["prismatic" if rng.random() < 0.3 else "revolute" for _ in range(n)]
    rows = np.column_stack(
        [
            rng.uniform(0.0, 0.3, n),  # a [m]
            rng.choice([0.0, np.pi / 2, -np.pi / 2, rng.uniform(-np.pi, np.pi)], n),  # alpha
            rng.uniform(0.0, 0.3, n),  # d [m]
            rng.uniform(-np.pi, np.pi, n),  # theta [rad]
        ]
    )
    rev = np.array([k == "revolute" for k in kinds])
    q_max = np.where(rev, rng.uniform(0.5, np.pi, n), rng.uniform(0.1, 0.4, n))
    q_min = np.where(rev, -q_max, 0.0)
    points = tuple(
        cnmpc.TestPoint(f"link{i + 1}", np.zeros(3), float(rng.uniform(0.03, 0.1)))
        for i in range(n)
    )
    return cnmpc.RobotModel.from_dh(
        rows,
        kinds=kinds,
        q_min=q_min,
        q_max=q_max,
        v_max=rng.uniform(0.3, 2.0, n),
        a_max=10 ** rng.uniform(-0.5, 1.5, n),  # 0.3–30 rad/s² or m/s²
        j_max=10 ** rng.uniform(1.0, 4.0, n),  # 10–1e4 rad/s³ or m/s³
        name=f"random-{n}",
        test_points=points,
    )


@settings(
    max_examples=12,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    derandomize=True,
)
@given(
    seed=st.integers(0, 2**31 - 1),
    n=st.integers(3, 10),
    mode=st.sampled_from(list(ObstacleMode)),
    n_obstacles=st.integers(0, 4),
    start=st.sampled_from(["rest", "warm_up_moving", "reset_moving"]),
)
def test_random_scenes_give_finite_commands_within_limits(
    seed: int, n: int, mode: ObstacleMode, n_obstacles: int, start: str
) -> None:
    rng = np.random.default_rng(seed)
    robot = random_robot(rng, n)
    q = rng.uniform(robot.q_min, robot.q_max)
    start_pose = robot.fk(q)
    target = cnmpc.Pose.from_rpy(start_pose[:3, 3] + rng.normal(0, 0.5, 3), rng.uniform(-3, 3, 3))
    pb = cnmpc.Problem(
        robot,
        cnmpc.PoseTarget(target),
        horizon=3,
        obstacles=ObstacleSettings(mode=mode, slots=2),
    )
    dv_max = max_velocity_change(robot.a_max, robot.j_max, pb.Ts)
    ctrl = cnmpc.Controller(pb, solver_options=QUIET)
    # Obstacles around the robot's links: some land inside a minimum distance.
    links = robot.test_point_positions(q)
    obstacles = links[rng.integers(len(links), size=n_obstacles)] + rng.normal(
        0, 0.1, (n_obstacles, 3)
    )
    obs = obstacles if n_obstacles else None
    # At full speed in random directions: far more than one sample's change from rest.
    v_last = np.zeros(n) if start == "rest" else rng.choice([-1.0, 1.0], n) * robot.v_max
    if start == "warm_up_moving":
        ctrl.warm_up(q, 0.0, obs, v0=v_last)
    elif start == "reset_moving":
        ctrl.reset(v0=v_last)
    # The 1 kHz stream that carries the commands to the robot, from the start's velocity.
    stream = ServoStream(robot.v_max, robot.a_max, robot.j_max, pb.Ts)
    stream.reset(v_last)
    t_servo, v_servo = [np.zeros(1)], [v_last[None]]
    for k in range(STEPS):
        cmd = ctrl.step(q, 0.1 * k, obs)
        v = cmd.v
        seg = stream.segment(v)
        t_servo.append(k * pb.Ts + seg.t)
        v_servo.append(seg.v)
        assert np.all(np.isfinite(v)), cmd.solver_status
        assert np.all(np.abs(v) <= robot.v_max + 1e-12)
        # Within the acceleration limits of the command before (or of the start's velocity).
        assert np.all(np.abs(v - v_last) <= dv_max + 1e-12), (cmd.status, v - v_last, dv_max)
        # A joint goes past a position limit (or further past it) only while braking as hard
        # as the acceleration limits allow; at rest, never. The servo stream's ramp covers
        # Ts·(v_{k−1} + v_k)/2 in a sample.
        q_next = q + pb.Ts * (v_last + v) / 2
        brake_hi = q + pb.Ts * (2 * v_last - dv_max) / 2
        brake_lo = q + pb.Ts * (2 * v_last + dv_max) / 2
        hi = np.maximum(np.maximum(robot.q_max, q), brake_hi)
        lo = np.minimum(np.minimum(robot.q_min, q), brake_lo)
        assert np.all(q_next <= hi + 1e-9), cmd.status
        assert np.all(q_next >= lo - 1e-9), cmd.status
        q, v_last = q_next, v
    # On the stream as sent: never beyond a_max or j_max (finite differences, rounding 1e-9).
    d = stream_derivatives(np.concatenate(t_servo), np.concatenate(v_servo))
    assert np.all(np.abs(d.acceleration) <= robot.a_max * (1 + 1e-9))
    assert np.all(np.abs(d.jerk) <= robot.j_max * (1 + 1e-9))
