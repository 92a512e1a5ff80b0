"""Controller.warm_up: the first problem is solved before the loop, so that the loop's first
step starts warm, keeps within the limits of the velocity the robot already has, and is
protected by the time budget like every other step."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cnmpc import Controller
from cnmpc.bench.sweeps import with_horizon
from cnmpc.control import StepStatus
from cnmpc.errors import InputError
from cnmpc.scenarios import get_scenario
from cnmpc.servo import max_velocity_change
from cnmpc.sim import simulate
from cnmpc.sim.metrics import compute_metrics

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


def test_a_warm_up_solver_gives_the_first_plan() -> None:
    """``warm_up_solver="ipopt"`` for an rti controller: the warm-up's command is ipopt's for
    the same problem, and the first rti step, linearised at that solution, agrees with it."""
    sc = get_scenario("fixed-pose-obstacles")
    ctrl = Controller(sc.problem, solver="rti", warm_up_solver="ipopt")
    ref, _ = _controller()
    obstacles = sc.obstacles(0.0)
    pre = ctrl.warm_up(sc.q0, 0.0, obstacles)
    expected = ref.warm_up(sc.q0, 0.0, obstacles)
    np.testing.assert_array_equal(pre.v, expected.v)
    np.testing.assert_array_equal(pre.q_pred, expected.q_pred)
    first = ctrl.step(sc.q0, 0.0, obstacles)
    assert first.ok and first.status is StepStatus.SOLVED
    np.testing.assert_allclose(first.v, pre.v, atol=1e-4)


def test_a_warm_up_solver_must_be_a_backend() -> None:
    sc = get_scenario("fixed-pose")
    with pytest.raises(InputError, match=r"warm_up_solver must be None or one of .*got 'ipopt2'"):
        Controller(sc.problem, solver="rti", warm_up_solver="ipopt2")


@pytest.mark.slow
def test_long_horizon_reaches_the_target_from_an_ipopt_warm_up() -> None:
    """fixed-pose-obstacles at Np = 40: rti alone ends with two joints on their limits, 128 mm
    short (docs/limits.md); from ipopt's first solution it reaches the target, with no
    collision and no failed step."""
    sc = with_horizon(get_scenario("fixed-pose-obstacles"), 40)
    ctrl = Controller(sc.problem, solver="rti", warm_up_solver="ipopt")
    log = simulate(ctrl, sc.q0, sc.steps, obstacles=sc.obstacles, servo_rate=sc.servo_rate)
    metrics = compute_metrics(log, sc, "rti")
    assert metrics["reached"] and metrics["collision_steps"] == 0
    assert metrics["solver_failures"] == 0


def test_rti_warms_up_with_ipopt_where_its_steps_iterate() -> None:
    """The default: ipopt's first solution beyond Np = 20, where rti iterates; rti's own at the
    paper's Np = 10 (its results unchanged); ``solver``'s own name turns it off."""
    pb = get_scenario("fixed-pose").problem
    long = dataclasses.replace(pb, horizon=21)
    assert Controller(long, solver="rti").warm_up_solver == "ipopt"
    assert Controller(long, solver="rti", warm_up_solver="rti").warm_up_solver is None
    assert Controller(pb, solver="rti").warm_up_solver is None
    assert Controller(pb, solver="ipopt").warm_up_solver is None
