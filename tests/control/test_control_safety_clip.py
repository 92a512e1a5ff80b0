"""The clamp's min/max clip against np.clip, where the bounds cross and with non-finite
entries too."""

from __future__ import annotations

import numpy as np
import pytest

from cnmpc.control.safety import _clip, clamp_velocity, rate_limit


def _clamp_with_np_clip(v, q, q_min, q_max, v_max, Ts, v_last, dv_max):
    """clamp_velocity as written with np.clip."""
    v = np.where(np.isfinite(v), v, 0.0)
    with np.errstate(invalid="ignore"):
        room_lo = np.minimum(np.where(np.isfinite(q_min), q_min - q, -np.inf), 0.0)
        room_hi = np.maximum(np.where(np.isfinite(q_max), q_max - q, np.inf), 0.0)
    lo, hi = 2.0 * room_lo / Ts - v_last, 2.0 * room_hi / Ts - v_last
    v = np.clip(v, np.maximum(lo, -v_max), np.minimum(hi, v_max))
    lo, hi = np.maximum(v_last - dv_max, -v_max), np.minimum(v_last + dv_max, v_max)
    return np.clip(v, np.minimum(lo, hi), np.maximum(lo, hi))


@pytest.mark.parametrize("seed", range(30))
def test_clip_and_clamp_match_np_clip(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 7
    v, lo, hi = rng.normal(size=(3, n)) * 2.0
    v[rng.random(n) < 0.2] = np.nan
    np.testing.assert_array_equal(_clip(v, lo, hi), np.clip(v, lo, hi))  # lo > hi in places
    q_min, q_max = -np.abs(rng.normal(size=n)) - 0.5, np.abs(rng.normal(size=n)) + 0.5
    q_min[0], q_max[1] = -np.inf, np.inf
    q = rng.uniform(-2.0, 2.0, n)  # some outside the limits
    v_max, dv = rng.uniform(0.5, 2.0, n), rng.uniform(0.01, 0.5, n)
    v_last = rng.uniform(-3.0, 3.0, n)  # beyond v_max in places
    got = clamp_velocity(v, q, q_min, q_max, v_max, 0.1, v_last, dv)
    want = _clamp_with_np_clip(v, q, q_min, q_max, v_max, 0.1, v_last, dv)
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(
        rate_limit(v, v_last, dv, v_max),
        np.clip(v, *sorted_bounds(v_last, dv, v_max)),
    )


def sorted_bounds(v_last, dv, v_max):
    """rate_limit's bounds, ordered."""
    lo, hi = np.maximum(v_last - dv, -v_max), np.minimum(v_last + dv, v_max)
    return np.minimum(lo, hi), np.maximum(lo, hi)
