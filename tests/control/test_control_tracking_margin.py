"""The guard's room for the plant's tracking: a robot that ends nearer than the stream took it
(MuJoCo's arm, a real robot's servo) is kept that much further from contact."""

from __future__ import annotations

import numpy as np
import pytest

from cnmpc.control import Controller
from cnmpc.control.clearance_guard import TOLERANCE, guard_velocity, tracking_shortfall
from cnmpc.errors import InputError
from cnmpc.ocp.collision_bodies import collision_bodies
from cnmpc.ocp.obstacles import Obstacles
from cnmpc.scenarios import get_scenario

TS = 0.1


def test_the_shortfall_is_how_much_nearer_than_expected_any_pair_came() -> None:
    expected = np.array([0.30, 0.02, 0.50])
    assert tracking_shortfall(expected, np.array([0.31, 0.015, 0.49])) == pytest.approx(0.01)
    assert tracking_shortfall(expected, expected + 0.1) == 0.0  # farther than expected
    assert tracking_shortfall(None, expected) == 0.0  # nothing expected (first step)
    assert tracking_shortfall(expected, expected[:2]) == 0.0  # other pairs: not comparable


@pytest.mark.parametrize("margin", [0.0, 0.01, 0.03])
def test_a_command_towards_a_point_stops_the_margin_short_of_its_minimum_distance(
    margin: float,
) -> None:
    """A point robot (q is its position [m]) 0.05 m clear of an obstacle's d_min, commanded
    to 0.02 m inside it: the guard's command ends ``margin`` clear of d_min."""
    d_min = np.array([0.1])
    obstacle = Obstacles(np.zeros((1, 3)))
    q = np.array([0.15, 0.0, 0.0])
    v = np.array([-0.7, 0.0, 0.0])  # [m/s]: to x = 0.08 after TS

    def positions(Q: np.ndarray) -> np.ndarray:
        return Q[:, None, :]

    cmd, alpha, _ = guard_velocity(positions, d_min, obstacle, q, v, TS, margin=margin)
    end = np.linalg.norm(q + TS * cmd) - d_min[0]
    assert alpha < 1.0
    assert end >= margin - TOLERANCE
    assert end <= margin + 1e-3  # the largest admissible scale, to the bisection's precision


def test_the_guard_measures_the_shortfall_against_where_the_robot_was_expected() -> None:
    """The point robot of the last test, measured 1 cm nearer the obstacle than the last
    command should have taken it: the guard keeps that centimetre, the larger of it and the
    caller's margin, and only as much when the robot is farther than expected."""
    d_min, obstacle = np.array([0.1]), Obstacles(np.zeros((1, 3)))
    q, v = np.array([0.15, 0.0, 0.0]), np.array([-0.7, 0.0, 0.0])

    def positions(Q: np.ndarray) -> np.ndarray:
        return Q[:, None, :]

    nearer = guard_velocity(positions, d_min, obstacle, q, v, TS, margin=0.002,
                            expected=q + np.array([0.01, 0.0, 0.0]))  # fmt: skip
    assert nearer.margin == pytest.approx(0.01)
    end = np.linalg.norm(q + TS * nearer.v) - d_min[0]
    assert 0.01 - TOLERANCE <= end <= 0.01 + 1e-3
    farther = guard_velocity(positions, d_min, obstacle, q, v, TS, margin=0.002,
                             expected=q - np.array([0.01, 0.0, 0.0]))  # fmt: skip
    assert farther.margin == 0.002
    plain = guard_velocity(positions, d_min, obstacle, q, v, TS, margin=0.002)
    assert plain.margin == 0.002
    np.testing.assert_array_equal(farther.v, plain.v)


def _overshooting_run(
    gain: float, margin_on: bool, tracking_margin: float = 0.0
) -> tuple[float, float]:
    """panda-self-collision with rti, on a plant that moves ``gain`` times as far as each
    command takes it: the smallest self clearance [m] over 40 steps and the largest margin."""
    sc = get_scenario("panda-self-collision")
    ctl = Controller(
        sc.problem, solver="rti", solver_options={"codegen": False}, tracking_margin=tracking_margin
    )
    if not margin_on:
        ctl._guard.expected_q = lambda t: None  # the guard as without it
    bodies = collision_bodies(sc.problem)
    robot = sc.problem.robot
    q = np.asarray(sc.q0, dtype=float)
    worst, margins = np.inf, []
    for k in range(40):
        cmd = ctl.step(q, TS * k)
        margins.append(ctl._guard.track_margin)
        q = np.clip(q + gain * (cmd.q_next - q), robot.q_min, robot.q_max)
        worst = min(worst, float(bodies.clearances_along(q[None]).own.min()))
    return worst, max(margins)


def test_a_plant_that_overshoots_stays_out_of_itself_with_the_margin() -> None:
    """30 % further than commanded: without the margin the Panda's spheres cut more than a
    millimetre into each other, with it none does (measured: −1.34 mm against +0.001 mm)."""
    without, _ = _overshooting_run(1.3, margin_on=False)
    with_margin, largest = _overshooting_run(1.3, margin_on=True)
    assert without < -1e-3
    assert with_margin >= -1e-6
    assert largest > 1e-3  # it did learn the plant's shortfall


def test_a_plant_that_follows_the_stream_gets_no_margin() -> None:
    """The kinematic plant ends where the ramp ends: the margin stays 0 and nothing changes."""
    worst, largest = _overshooting_run(1.0, margin_on=True)
    assert largest == 0.0
    assert worst >= -1e-6


def test_a_tracking_margin_keeps_that_much_room_from_the_first_step() -> None:
    """2 mm of room on the kinematic plant: the Panda's spheres stay 2 mm further apart than
    the problem's self_margin, where without it they come nearer (the OCP's rows end at 0);
    nothing falls short, so the guard learns no margin of its own."""
    room = 2e-3
    without, _ = _overshooting_run(1.0, margin_on=True)
    with_room, learned = _overshooting_run(1.0, margin_on=True, tracking_margin=room)
    assert without < room - 1e-4
    assert with_room >= room - TOLERANCE
    assert learned == 0.0


def test_the_room_alone_keeps_a_plant_that_overshoots_out_of_itself() -> None:
    """30 % further than commanded, with the learned margin off: the spheres cut into each
    other without room (−1.35 mm measured) and stay apart with 2 mm of it (+4.3 mm)."""
    without, _ = _overshooting_run(1.3, margin_on=False)
    with_room, _ = _overshooting_run(1.3, margin_on=False, tracking_margin=2e-3)
    assert without < -1e-3
    assert with_room >= -TOLERANCE


@pytest.mark.parametrize("bad", [-1e-3, 2.0, float("nan"), float("inf"), "1 mm", None])
def test_a_tracking_margin_that_is_no_room_is_refused(bad: object) -> None:
    sc = get_scenario("fixed-pose")
    with pytest.raises(
        InputError, match=r"tracking_margin must be a finite number in \[0, 1\] m, got"
    ):
        Controller(sc.problem, solver="rti", tracking_margin=bad)  # type: ignore[arg-type]
