"""The stage every command passes: the clamp, then the clearance guard, with what the guard
carries between steps (where the last command leads, the tracking margin)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cnmpc.control import Controller
from cnmpc.control.step_guard import TRACKING_DECAY, StepGuard
from cnmpc.ocp.obstacles import Obstacles
from cnmpc.scenarios import get_scenario
from cnmpc.solvers.codegen import CODEGEN_ENV


def _guard(name: str, **obstacle_changes: object) -> tuple[StepGuard, np.ndarray, float]:
    """A scenario's controller's guard (ipopt: the guard's Python path as well as its
    compiled check), its start q and Ts [s]."""
    sc = get_scenario(name)
    pb = sc.problem
    if obstacle_changes:
        pb = dataclasses.replace(
            pb, obstacles=dataclasses.replace(pb.obstacles, **obstacle_changes)
        )
    return Controller(pb, "ipopt")._guard, np.asarray(sc.q0, dtype=float), pb.Ts


def test_it_clamps_before_it_checks_and_passes_what_it_need_not_check() -> None:
    """fixed-pose has no obstacles: the guard checks nothing and sends the clamped command."""
    guard, q, _ = _guard("fixed-pose")
    last = np.zeros_like(q)
    v = np.full_like(q, 10.0)  # far beyond the velocity and acceleration limits [rad/s]
    assert not guard.may_check and not guard.checks(Obstacles.coerce(None))
    out, scale = guard(v, q, last, Obstacles.coerce(None), 0.0)
    assert scale == 1.0
    np.testing.assert_array_equal(out, guard.clamp(v, q, last))
    assert np.all(np.abs(out) < 10.0)
    assert not guard.arm(Obstacles.coerce(None), 0.0)  # the usual step's call checks nothing


def test_where_the_last_command_leads_is_known_for_half_a_sample_around_its_time() -> None:
    guard, q, Ts = _guard("fixed-pose")
    assert guard.expected is None and guard.expected_q(0.0) is None
    guard.sent(1.0, q)
    for t in (1.0, 1.0 + 0.49 * Ts, 1.0 - 0.49 * Ts):
        assert guard.expected_q(t) is q
    for t in (1.0 + 0.51 * Ts, 1.0 - 0.51 * Ts):
        assert guard.expected_q(t) is None
    guard.forget_expected()  # another command moved the robot
    assert guard.expected_q(1.0) is None
    guard.sent(1.0, q)
    guard.reset()
    assert guard.expected is None and guard.track_margin == 0.0


def test_the_margin_learned_from_a_shortfall_fades_where_nothing_is_checked() -> None:
    """fixed-pose-obstacles in its constraint mode: a robot nearer to the points than the last
    command was to take it gives the guard a margin; a step without points (nothing to check)
    keeps TRACKING_DECAY of it."""
    guard, q, Ts = _guard("fixed-pose-obstacles", mode="constraint")
    obs = Obstacles.coerce(get_scenario("fixed-pose-obstacles").obstacles(0.0))
    assert guard.may_check and guard.checks(obs) and not guard.checks(Obstacles.coerce(None))
    last = np.zeros_like(q)
    expected = [q + d for j in range(len(q)) for d in np.eye(len(q))[j] * [[0.05], [-0.05]]]
    learned = 0.0
    for q_e in expected:  # one of them ends farther from the points than q is
        guard.reset()
        guard.sent(Ts, q_e)
        guard(np.zeros_like(q), q, last, obs, Ts)
        learned = guard.track_margin
        if learned > 0.0:
            break
    assert learned > 0.0
    v, scale = guard(np.zeros_like(q), q, last, Obstacles.coerce(None), 2 * Ts)
    assert scale == 1.0 and np.all(v == 0.0)
    assert guard.track_margin == pytest.approx(TRACKING_DECAY * learned, rel=1e-15)


def test_a_command_into_a_point_is_scaled_and_its_python_path_agrees(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """fixed-pose-obstacles in its constraint mode, a command towards an obstacle point: the
    guard scales it, with its compiled first check and without it (the NumPy guard alone),
    to the same command."""
    monkeypatch.setenv(CODEGEN_ENV, "1")  # the test points' kinematics compiled
    guard, q, _ = _guard("fixed-pose-obstacles", mode="constraint")
    robot = get_scenario("fixed-pose-obstacles").problem.robot
    tool = robot.test_point_positions(q)[-1]
    obs = Obstacles(tool[None, :] + np.array([[0.0, 0.0, -0.02]]))  # inside its d_min
    last = np.zeros_like(q)
    v = 0.5 * robot.v_max * np.sign(np.arange(len(q)) % 2 - 0.5)
    assert guard.first is not None
    with_first, scale = guard(v, q, last, obs, 0.0)
    assert scale < 1.0
    guard.reset()
    guard.first = None
    alone, scale_alone = guard(v, q, last, obs, 0.0)
    assert scale_alone == pytest.approx(scale, abs=1e-9)
    np.testing.assert_allclose(alone, with_first, atol=1e-9)
