"""Controller.warm_up: the first problem is solved before the loop, so that the loop's first
step starts warm, keeps within the limits of the velocity the robot already has, and is
protected by the time budget like every other step."""

from __future__ import annotations

import numpy as np

from cnmpc import Controller
from cnmpc.control import StepStatus
from cnmpc.scenarios import get_scenario
from cnmpc.servo import max_velocity_change

QUIET = {"sb": "yes", "print_level": 0}


def _controller(**kwargs: object) -> tuple[Controller, np.ndarray]:
    sc = get_scenario("fixed-pose-obstacles")
    return Controller(sc.problem, solver="ipopt", solver_options=QUIET, **kwargs), sc.q0


def test_first_step_after_warm_up_is_warm_and_agrees_with_a_cold_start() -> None:
    warm, q0 = _controller()
    cold, _ = _controller()
    pre = warm.warm_up(q0, 0.0, [[-0.632, 0.205, 0.265], [-0.674, 0.298, 0.343]])
    obstacles = [[-0.632, 0.205, 0.265], [-0.674, 0.298, 0.343]]
    first = warm.step(q0, 0.0, obstacles)
    ref = cold.step(q0, 0.0, obstacles)
    assert pre.ok and first.ok and ref.ok
    # The cold IPOPT start takes several times the iterations of the warm one.
    assert 2 * first.iterations <= ref.iterations, (first.iterations, ref.iterations)
    np.testing.assert_allclose(first.v, ref.v, atol=1e-5)
    np.testing.assert_allclose(pre.v, first.v, atol=1e-5)  # nothing moved in between


def test_a_late_first_step_falls_back_to_the_warm_up_plan() -> None:
    ctrl, q0 = _controller(max_solve_time=1e-6)  # [ms]: every solve is late
    pre = ctrl.warm_up(q0, 0.0)  # no budget for the warm-up itself
    assert pre.ok
    first = ctrl.step(q0, 0.0)
    assert first.status is StepStatus.FALLBACK
    np.testing.assert_allclose(first.v, pre.v, atol=1e-12)


def test_a_start_at_full_speed_stays_within_the_acceleration_limits() -> None:
    ctrl, q0 = _controller()
    robot, Ts = ctrl.robot, ctrl.problem.Ts
    v0 = -robot.v_max  # every joint at full speed, away from where the target lies for some
    dv = max_velocity_change(robot.a_max, robot.j_max, Ts)
    cmd = ctrl.warm_up(q0, 0.0, v0=v0)
    assert np.all(np.abs(cmd.v - v0) <= dv + 1e-12)
    q, last = q0.copy(), v0
    for k in range(15):  # it brakes within the limits, then heads for the target
        cmd = ctrl.step(q, k * Ts)
        assert np.all(np.abs(cmd.v - last) <= dv + 1e-12)
        assert np.all(np.abs(cmd.v) <= robot.v_max + 1e-12)
        q, last = q + 0.5 * Ts * (last + cmd.v), cmd.v
