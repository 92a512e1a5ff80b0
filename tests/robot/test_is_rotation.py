"""is_rotation against the np.allclose form it replaced, near and across the tolerance."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cnmpc.robot.transforms import is_rotation


def _allclose_form(R: np.ndarray, tol: float) -> bool:
    R = np.asarray(R, dtype=float)
    return (
        R.shape == (3, 3)
        and np.allclose(R.T @ R, np.eye(3), atol=tol)
        and abs(np.linalg.det(R) - 1) < tol
    )


@pytest.mark.parametrize("tol", [1e-6, 1e-3])
def test_is_rotation_matches_allclose(tol: float) -> None:
    rng = np.random.default_rng(0)
    both = set()
    for scale in [0.0, 1e-8, 1e-7, 3e-7, 1e-6, 3e-6, 1e-5, 1e-3, 1e-2]:
        for _ in range(40):
            R = Rotation.random(random_state=rng).as_matrix() + scale * rng.normal(size=(3, 3))
            if rng.random() < 0.1:
                R = -R  # improper
            want = _allclose_form(R, tol)
            assert is_rotation(R, tol) == want
            both.add(want)
    assert both == {True, False}  # the cases reach both answers
    assert not is_rotation(np.full((3, 3), np.nan)) and not is_rotation(np.eye(4))
