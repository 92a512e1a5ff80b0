"""The reference rows of a step's stages: each stage's pose packed, a pose target's once, a
trajectory's at any step time (late, early, jumping back), the past dropped from the cache."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cnmpc import Trajectory
from cnmpc.control.stage_references import StageReferences
from cnmpc.ocp.transcription import reference_row
from cnmpc.scenarios import get_scenario


@pytest.mark.parametrize("stamped", [True, False])
def test_a_trajectorys_references_are_each_stages_pose(stamped: bool) -> None:
    """Over steps at the sample time, a late one and a jump back, the rows equal each stage's
    :meth:`Trajectory.reference` packed (to the rounding of ``t + k·Ts`` from an earlier
    ``t``), for time-stamped poses (their spline in C where there is a compiler) and for a
    callable (in NumPy, cached)."""
    pb = get_scenario("mobile-trajectory").problem
    task = pb.task
    if not stamped:
        task = Trajectory.from_callable(task.reference, task.t_end, task.t_start)
        pb = dataclasses.replace(pb, task=task)
    assert (task.spline is not None) is stamped
    refs = StageReferences(pb)
    for t in [0.0, 0.1, 0.2, 0.3, 0.43, 0.5, 29.5, 30.2, 3.0]:
        want = [reference_row(task.reference(t + k * pb.Ts)) for k in range(1, pb.horizon + 1)]
        np.testing.assert_allclose(refs(t), want, rtol=0, atol=1e-12)
        assert not refs.constant
    assert refs.cached <= 3 * pb.horizon  # the past is dropped
    if not stamped:
        assert refs.cached > 0
        refs.reset()
        assert refs.cached == 0


def test_a_pose_targets_references_are_packed_once() -> None:
    """The pose target's rows, the same array every step, equal the per-stage packing; a
    reset makes them again (the next step packs them into its parameters)."""
    pb = get_scenario("fixed-pose").problem
    refs = StageReferences(pb)
    assert refs.spline is None and not refs.constant
    first, later = refs(0.0), refs(0.7)
    assert refs.constant
    assert first is later and first.shape == (pb.horizon, 12)
    np.testing.assert_array_equal(
        first, [reference_row(pb.task.reference(k * 0.1)) for k in range(1, 11)]
    )
    refs.reset()
    assert not refs.constant
    again = refs(0.0)
    assert again is not first
    np.testing.assert_array_equal(again, first)
