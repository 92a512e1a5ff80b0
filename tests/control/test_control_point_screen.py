"""The guard's point screen: the obstacle points it leaves out stay clear for every motion it
holds for (brute force over random motions), and with it the guard scales every command as it
does against the whole cloud."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cnmpc import robots
from cnmpc.control import clearance_guard, point_screen
from cnmpc.control.clearance_guard import guard_velocity
from cnmpc.control.guard_motion import brake_times, ramp_and_brake
from cnmpc.ocp.obstacles import Obstacles
from cnmpc.ocp.point_distances import pair_clearances
from cnmpc.scenarios.paper import FIXED_Q0
from cnmpc.servo import max_velocity_change
from cnmpc.servo.ramp import RampTimes

TS = 0.1


def test_travel_is_each_points_largest_distance_from_its_start() -> None:
    rng = np.random.default_rng(1)
    p0, P = rng.normal(size=(4, 3)), rng.normal(size=(7, 4, 3))
    expect = [max(np.linalg.norm(P[k, i] - p0[i]) for k in range(7)) for i in range(4)]
    np.testing.assert_allclose(point_screen.travel(P, p0), expect, rtol=1e-14)
    np.testing.assert_array_equal(point_screen.travel(np.zeros((0, 4, 3)), p0), 0.0)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(0.0, 0.5), st.floats(0.0, 0.3))
def test_points_left_out_stay_clear_of_every_motion_within_reach(
    seed: int, reach: float, drift: float
) -> None:
    """Random test points, a random cloud, random motions that travel at most ``reach`` and
    move the cloud by at most ``drift``: no pair of a point left out comes inside."""
    rng = np.random.default_rng(seed)
    p0 = rng.uniform(-1, 1, size=(5, 3))
    d_min = rng.uniform(0.05, 0.3, size=5)
    cloud = rng.uniform(-2, 2, size=(300, 3))
    now = pair_clearances(p0, d_min, cloud)
    s = point_screen.screen(now, np.full(5, reach), np.full(300, drift))
    out = np.setdiff1d(np.arange(300), s.keep)
    assert np.all(np.diff(s.keep) > 0)
    # The bound is tight enough to matter: far points are left out whenever the cloud has any.
    far = (now - reach).min(axis=0) - drift > 1e-3
    assert set(np.flatnonzero(far)) <= set(out)
    for _ in range(20):
        step = rng.normal(size=(5, 3))
        step *= reach * rng.uniform(0, 1, size=(5, 1)) / np.linalg.norm(step, axis=1, keepdims=True)
        moved = rng.normal(size=(300, 3))
        moved *= drift * rng.uniform(0, 1, size=(300, 1)) / np.linalg.norm(moved, axis=1)[:, None]
        P, later = p0 + step, cloud + moved
        d = np.linalg.norm(P[:, None] - later[None, out], axis=-1) - d_min[:, None]
        assert d.min(initial=np.inf) >= -1e-12
    assert point_screen.holds(s, np.full(5, reach), np.full(300, drift))
    assert not point_screen.holds(s, np.full(5, reach + 1e-3), np.full(300, drift))
    assert not point_screen.holds(s, np.full(5, reach), np.full(300, drift + 1e-3))


def _guard_case(seed: int, n_cloud: int, speed: float):
    """The LWR's test points, a cloud around its tool, a random command and the guard's ramp
    and braking motion from a random last command."""
    robot = robots.lwr4()
    points = robot.test_points
    tool = robot.test_point_positions(FIXED_Q0, points)[-1]
    rng = np.random.default_rng(seed)
    # Around the tool, between 0.25 and 0.9 m away: from commands that pass to ones that brake.
    d = rng.normal(size=(n_cloud, 3))
    cloud = (
        tool + d * rng.uniform(0.25, 0.9, size=(n_cloud, 1)) / np.linalg.norm(d, axis=1)[:, None]
    )
    dv = max_velocity_change(robot.a_max, robot.j_max, TS)
    v_last = np.clip(rng.normal(size=robot.n_joints) * 0.3, -robot.v_max, robot.v_max)
    v = np.clip(v_last + rng.uniform(-1, 1, size=robot.n_joints) * dv, -robot.v_max, robot.v_max)
    times = brake_times(TS, 4, 8)
    motion = ramp_and_brake(
        FIXED_Q0, v_last, RampTimes.at(robot.j_max, TS, times[0]), dv, robot.v_max, times
    )

    def positions(Q: np.ndarray) -> np.ndarray:
        return np.stack([robot.test_point_positions(q, points) for q in Q])

    d_min = np.array([p.d_min for p in points])
    vel = rng.normal(size=(n_cloud, 3)) * speed if speed else None
    return positions, d_min, Obstacles(cloud, vel), v, motion


@pytest.mark.parametrize("tight", [False, True])
@pytest.mark.parametrize("speed", [0.0, 0.03])
def test_the_guard_scales_as_it_does_against_the_whole_cloud(monkeypatch, speed, tight) -> None:
    """Over random commands near a 400-point cloud, static or moving, the screened guard
    returns the same command and scale as one whose screen keeps every point; ``tight``: the
    screen is built for the first motion's travel alone, so the scaled motions widen it."""
    if tight:
        monkeypatch.setattr(clearance_guard, "REACH_GROWTH", 1.0)
        monkeypatch.setattr(clearance_guard, "REACH_PAD", 0.0)
    built = []
    screen = point_screen.screen

    def counted(now, reach, drift):
        s = screen(now, reach, drift)
        built.append(len(s.keep))
        return s

    monkeypatch.setattr(point_screen, "screen", counted)
    scales = []
    for seed in range(25):
        positions, d_min, obs, v, motion = _guard_case(seed, 400, speed)
        got = guard_velocity(positions, d_min, obs, FIXED_Q0, v, TS, motion=motion, margin=1e-3)
        with monkeypatch.context() as m:
            m.setattr(
                point_screen,
                "screen",
                lambda now, reach, drift: point_screen.Screen(
                    reach, drift, np.arange(now.shape[1])
                ),
            )
            full = guard_velocity(
                positions, d_min, obs, FIXED_Q0, v, TS, motion=motion, margin=1e-3
            )
        np.testing.assert_array_equal(got[0], full[0])
        assert got[1] == full[1]
        scales.append(full[1])
    # The cases pass unscaled, bisect and take a last resort; the screens leave points out.
    assert 1.0 in scales and 0.0 in scales and any(0.0 < a < 1.0 for a in scales)
    assert max(built) < 400
    assert (len(built) > 25) == tight
