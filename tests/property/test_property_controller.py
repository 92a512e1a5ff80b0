"""Property: on random robots, starts, targets and obstacles the controller never raises and
every command is finite and within the velocity limits.

Random DH chains of 3–10 joints mixing revolute and prismatic joints, a start inside the
limits, a random target pose (often unreachable), random obstacle points (some inside a
minimum distance), in every obstacle mode. Examples are few and horizons short: building a
CasADi problem costs 0.1–1 s.
"""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import cnmpc
from cnmpc.ocp import ObstacleMode, ObstacleSettings

QUIET = {"sb": "yes", "max_iter": 50}
STEPS = 6


def random_robot(rng: np.random.Generator, n: int) -> cnmpc.RobotModel:
    """A DH chain of n joints, about a third prismatic, with a test point on every link."""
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
        name=f"random-{n}",
        test_points=points,
    )


@settings(
    max_examples=8,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    derandomize=True,
)
@given(
    seed=st.integers(0, 2**31 - 1),
    n=st.integers(3, 10),
    mode=st.sampled_from(list(ObstacleMode)),
    n_obstacles=st.integers(0, 4),
)
def test_random_scenes_give_finite_commands_within_limits(
    seed: int, n: int, mode: ObstacleMode, n_obstacles: int
) -> None:
    rng = np.random.default_rng(seed)
    robot = random_robot(rng, n)
    q = rng.uniform(robot.q_min, robot.q_max)
    start = robot.fk(q)
    target = cnmpc.Pose.from_rpy(start[:3, 3] + rng.normal(0, 0.5, 3), rng.uniform(-3, 3, 3))
    pb = cnmpc.Problem(
        robot,
        cnmpc.PoseTarget(target),
        horizon=3,
        obstacles=ObstacleSettings(mode=mode, slots=2),
    )
    ctrl = cnmpc.Controller(pb, solver_options=QUIET)
    # Obstacles around the robot's links: some land inside a minimum distance.
    links = robot.test_point_positions(q)
    obstacles = links[rng.integers(len(links), size=n_obstacles)] + rng.normal(
        0, 0.1, (n_obstacles, 3)
    )
    for k in range(STEPS):
        cmd = ctrl.step(q, 0.1 * k, obstacles if n_obstacles else None)
        assert np.all(np.isfinite(cmd.v)), cmd.solver_status
        assert np.all(np.abs(cmd.v) <= robot.v_max + 1e-12)
        # Never pushed further outside a position limit than it already is.
        q_next = q + pb.Ts * cmd.v
        assert np.all(q_next <= np.maximum(robot.q_max, q) + 1e-9)
        assert np.all(q_next >= np.minimum(robot.q_min, q) - 1e-9)
        q = q_next
