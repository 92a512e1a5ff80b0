"""Tests of cnmpc.tasks.trajectory: time-stamped poses or a callable."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation

from cnmpc import Pose, Trajectory
from cnmpc.errors import InputError


def _poses(m: int, seed: int) -> tuple[np.ndarray, list[Pose]]:
    rng = np.random.default_rng(seed)
    times = np.cumsum(rng.uniform(0.2, 1.0, size=m)) + 1.0
    rv = np.cumsum(rng.normal(scale=0.3, size=(m, 3)), axis=0)
    Rs = Rotation.from_rotvec(rv).as_matrix()
    return times, [Pose(rng.normal(size=3), R) for R in Rs]


def test_from_poses_interpolates_and_holds_the_ends():
    times, poses = _poses(6, seed=0)
    traj = Trajectory.from_poses(times, poses)
    assert (traj.t_start, traj.t_end) == (times[0], times[-1])
    assert traj.duration == times[-1]
    for t, pose in zip(times, poses, strict=True):
        ref = traj.reference(t)
        np.testing.assert_allclose(ref.p, pose.p, atol=1e-12)
        np.testing.assert_allclose(ref.R, pose.R, atol=1e-12)
    # Between stamps: C² position interpolation, the same as SciPy's not-a-knot spline.
    P = np.array([p.p for p in poses])
    cs_ref = CubicSpline(times, P, bc_type="not-a-knot")
    for t in np.linspace(times[0], times[-1], 37):
        np.testing.assert_allclose(traj.reference(t).p, cs_ref(t), atol=1e-12)
        R = traj.reference(t).R
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-10)
    # Outside the time range: the end poses are held.
    for t in (times[0] - 0.5, times[0] - 100.0, 0.0):
        np.testing.assert_allclose(traj.reference(t).p, poses[0].p, atol=1e-12)
        np.testing.assert_allclose(traj.reference(t).R, poses[0].R, atol=1e-12)
    for t in (times[-1] + 1e-3, times[-1] + 50.0):
        np.testing.assert_allclose(traj.reference(t).p, poses[-1].p, atol=1e-12)
        np.testing.assert_allclose(traj.reference(t).R, poses[-1].R, atol=1e-12)


def test_two_poses_is_linear_in_position():
    p0, p1 = np.array([0.0, 0.0, 0.0]), np.array([1.0, -2.0, 0.5])
    traj = Trajectory.from_poses([0.0, 2.0], [Pose(p0, np.eye(3)), Pose(p1, np.eye(3))])
    for t in (0.0, 0.5, 1.3, 2.0):
        np.testing.assert_allclose(traj.reference(t).p, p0 + t / 2.0 * (p1 - p0), atol=1e-12)
        np.testing.assert_allclose(traj.reference(t).R, np.eye(3), atol=1e-12)


def test_from_callable():
    def fn(t):
        return Pose(np.array([t, 2 * t, 0.0]), Rotation.from_rotvec([0, 0, t]).as_matrix())

    traj = Trajectory.from_callable(fn, t_end=3.0, t_start=1.0)
    for t in (1.0, 1.5, 3.0):
        np.testing.assert_allclose(traj.reference(t).p, [t, 2 * t, 0.0])
    # Clamped to [t_start, t_end] before calling fn.
    np.testing.assert_allclose(traj.reference(0.0).p, [1.0, 2.0, 0.0])
    np.testing.assert_allclose(traj.reference(9.0).p, [3.0, 6.0, 0.0])
    np.testing.assert_allclose(
        traj.reference(9.0).R, Rotation.from_rotvec([0, 0, 3.0]).as_matrix(), atol=1e-14
    )


def test_mismatched_lengths_raise():
    times, poses = _poses(4, seed=1)
    with pytest.raises(InputError, match="one pose per time stamp"):
        Trajectory.from_poses(times, poses[:3])
    with pytest.raises(InputError, match="one pose per time stamp"):
        Trajectory.from_poses(times[:2], poses)


def test_bad_times_raise():
    _, poses = _poses(3, seed=2)
    with pytest.raises(InputError, match="knots"):
        Trajectory.from_poses([0.0, 1.0, 1.0], poses)
    with pytest.raises(InputError, match="trajectory times"):
        Trajectory.from_poses([0.0, np.nan, 2.0], poses)
    with pytest.raises(InputError, match="trajectory times"):
        Trajectory.from_poses([[0.0, 1.0, 2.0]], poses)


def test_callable_returning_non_pose_raises():
    traj = Trajectory.from_callable(lambda t: (np.zeros(3), np.eye(3)), t_end=1.0)
    with pytest.raises(InputError, match=r"must return a cnmpc\.Pose, got tuple"):
        traj.reference(0.5)


def test_from_callable_errors():
    with pytest.raises(InputError, match="callable"):
        Trajectory.from_callable(42, t_end=1.0)
    with pytest.raises(InputError, match="t_end"):
        Trajectory.from_callable(lambda t: Pose(np.zeros(3), np.eye(3)), t_end=1.0, t_start=1.0)


def test_from_poses_rejects_non_poses_with_input_error():
    with pytest.raises(InputError, match="Pose"):
        Trajectory.from_poses([0.0, 1.0], [np.eye(4), np.eye(4)])


def test_reference_poses_are_each_times_reference() -> None:
    """Many times at once: the same bits as :meth:`reference` at each (held before the first
    stamp and after the last), for time-stamped poses and for a callable."""
    times, poses = _poses(6, seed=2)
    stamped = Trajectory.from_poses(times, poses)
    callable_ = Trajectory.from_callable(stamped.reference, stamped.t_end, stamped.t_start)
    ts = np.concatenate([np.linspace(times[0] - 1.0, times[-1] + 1.0, 57), times])
    for traj in (stamped, callable_):
        for times in (ts, ts[:2], ts[:1]):  # one evaluation for all, and one per time
            P, R = traj.reference_poses(times)
            assert P.shape == (len(times), 3) and R.shape == (len(times), 3, 3)
            for t, p, r in zip(times, P, R, strict=True):
                ref = traj.reference(t)
                np.testing.assert_array_equal(p, ref.p)
                np.testing.assert_array_equal(r, ref.R)
    assert stamped.spline is not None and callable_.spline is None
