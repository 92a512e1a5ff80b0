"""The reference rows in C are the NumPy code's bits (the spline's poses, packed), at any time,
before the first stamp and after the last; the controller uses them for a spline and falls
back to its cached NumPy rows without a compiler or for a callable trajectory."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from cnmpc import Controller, Pose, Trajectory
from cnmpc.control import reference_rows, stage_references
from cnmpc.ocp.transcription import reference_rows as numpy_rows
from cnmpc.scenarios import get_scenario

LIB = reference_rows.library()
needs_c = pytest.mark.skipif(LIB is None, reason="needs a C compiler")


def _trajectory(m: int, seed: int) -> Trajectory:
    """m random time-stamped poses (natural ends below 4 knots, not-a-knot from 4)."""
    rng = np.random.default_rng(seed)
    times = np.cumsum(rng.uniform(0.05, 1.0, size=m)) + rng.uniform(-2.0, 2.0)
    rotations = Rotation.from_rotvec(np.cumsum(rng.normal(scale=0.8, size=(m, 3)), axis=0))
    return Trajectory.from_poses(
        times, [Pose(rng.normal(size=3), R) for R in rotations.as_matrix()]
    )


def _expected(traj: Trajectory, t: float, N: int, Ts: float) -> np.ndarray:
    return numpy_rows(*traj.spline.poses(np.array([t + k * Ts for k in range(1, N + 1)])))


@needs_c
@settings(max_examples=60, deadline=None)
@given(
    m=st.integers(2, 9),
    seed=st.integers(0, 2**16),
    N=st.integers(1, 40),
    Ts=st.floats(1e-3, 0.5),
    where=st.floats(-0.5, 1.5),
)
def test_the_rows_are_the_numpy_rows_bit_for_bit(
    m: int, seed: int, N: int, Ts: float, where: float
) -> None:
    traj = _trajectory(m, seed)
    span = traj.t_end - traj.t_start
    t = traj.t_start + where * span  # before, within and after the stamps
    rows = reference_rows.SplineRows(traj.spline, N, Ts, LIB)
    got = rows(t)
    np.testing.assert_array_equal(got, _expected(traj, t, N, Ts))
    assert got is not rows(t)  # a new array each call


@needs_c
def test_on_every_knot_and_between_them() -> None:
    """At the knots exactly (a piece's boundary: the search's ties) and at their midpoints."""
    traj = _trajectory(7, seed=4)
    knots = traj.spline.knots
    rows = reference_rows.SplineRows(traj.spline, 1, 0.0, LIB)
    for t in [*knots, *(0.5 * (knots[1:] + knots[:-1])), knots[0] - 3.0, knots[-1] + 3.0]:
        np.testing.assert_array_equal(rows(t), _expected(traj, t, 1, 0.0))


def test_the_controller_takes_them_for_a_spline_only(monkeypatch: pytest.MonkeyPatch) -> None:
    """A spline's rows from C (no cache); a callable's and, without a compiler, a spline's
    from the cached NumPy path; the same rows to the rounding of the stage times."""
    pb = get_scenario("mobile-trajectory").problem
    task = pb.task
    fast = Controller(pb, "rti", {"codegen": False})
    callable_pb = dataclasses.replace(
        pb, task=Trajectory.from_callable(task.reference, task.t_end, task.t_start)
    )
    by_callable = Controller(callable_pb, "rti", {"codegen": False})
    monkeypatch.setattr(reference_rows, "library", lambda: None)
    without_c = Controller(pb, "rti", {"codegen": False})
    assert (fast._refs.spline is not None) is (LIB is not None)
    assert by_callable._refs.spline is None and without_c._refs.spline is None
    assert stage_references.spline_rows(get_scenario("fixed-pose").problem) is None
    for t in [0.0, 0.1, 0.2, 0.43, 29.5, 30.2, 3.0]:
        want = fast._refs(t)
        np.testing.assert_array_equal(want, _expected(task, t, pb.horizon, pb.Ts))
        for other in (by_callable, without_c):
            np.testing.assert_allclose(other._refs(t), want, rtol=0, atol=1e-12)
    assert not fast._refs.cached and without_c._refs.cached
