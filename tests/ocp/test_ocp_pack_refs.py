"""Packed reference rows give the parameters the per-pose loop wrote."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from cnmpc.ocp.transcription import reference_row
from cnmpc.tasks.pose import Pose
from cnmpc.tasks.pose_error import N_RESIDUAL


def test_reference_rows_match_the_pose_loop(first_step) -> None:
    tr = first_step("fixed-pose")[0]
    rng = np.random.default_rng(0)
    refs = [
        Pose(rng.normal(size=3), Rotation.random(random_state=rng).as_matrix()) for _ in range(tr.N)
    ]
    home = tr.problem.robot.home
    a = tr.pack_params(np.zeros(tr.params.size), home=home, refs=refs)
    b = tr.pack_params(
        np.zeros(tr.params.size), home=home, ref_rows=np.stack([reference_row(r) for r in refs])
    )
    loop = np.zeros((tr.N, N_RESIDUAL))  # as pack_params wrote it before
    for k, ref in enumerate(refs):
        loop[k, :3], loop[k, 3:] = ref.p, ref.R.T.ravel()
    np.testing.assert_array_equal(a[tr.params.refs], loop.ravel())
    np.testing.assert_array_equal(a, b)
