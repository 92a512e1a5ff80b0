"""as_array's vectorised range check against Range.contains entry by entry."""

from __future__ import annotations

import re

import numpy as np
import pytest

from cnmpc import limits
from cnmpc._validate import as_array
from cnmpc.errors import InputError


@pytest.mark.parametrize(
    "limit", [limits.COORDINATE, limits.VELOCITY, limits.SPEED, limits.POSITIVE_WEIGHT]
)
@pytest.mark.parametrize("seed", range(6))
def test_range_check_matches_contains(limit, seed: int) -> None:
    rng = np.random.default_rng(seed)
    span = max(abs(limit.low), abs(limit.high))
    arr = rng.choice([limit.low, limit.high, 0.0, -1e-9, 1.0, -span * 1.01, span * 1.01], (5, 3))
    bad = [float(x) for x in arr.ravel() if not limit.contains(float(x))]
    if bad:
        with pytest.raises(InputError, match=re.escape(f"got {bad[0]:g}")):
            as_array("x", arr, (None, 3), limit)
    else:
        np.testing.assert_array_equal(as_array("x", arr, (None, 3), limit), arr)
