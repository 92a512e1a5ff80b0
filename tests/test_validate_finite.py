"""``_validate.all_finite`` (one dot product) against ``np.isfinite(x).all()``, and the
backend's in-place clip against ``np.clip``, on any floats: huge, infinite and NaN too."""

from __future__ import annotations

import warnings

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from cnmpc._validate import all_finite
from cnmpc.solvers.rti.backend import _clip

ANY = st.floats(allow_nan=True, allow_infinity=True, width=64)
VECTORS = hnp.arrays(np.float64, st.integers(0, 40), elements=ANY)


@settings(max_examples=300, deadline=None)
@given(VECTORS)
def test_all_finite_is_numpys_answer(x: np.ndarray) -> None:
    with warnings.catch_warnings():  # x·x overflows above 1e154: the entries then decide
        warnings.simplefilter("ignore", RuntimeWarning)
        assert all_finite(x) == bool(np.isfinite(x).all())


def test_all_finite_on_the_edges() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for x, expected in (
            (np.zeros(0), True),
            (np.array([1e200, -1e300, 1.0]), True),  # x·x is inf, every entry finite
            (np.array([np.inf, -np.inf]), False),  # inf − inf does not arise: squares
            (np.array([1.0, np.nan]), False),
            (np.array([np.finfo(float).max]), True),
        ):
            assert all_finite(x) is expected, x


@settings(max_examples=300, deadline=None)
@given(
    st.integers(1, 30).flatmap(lambda n: st.tuples(*[hnp.arrays(np.float64, n, elements=ANY)] * 3))
)
def test_clip_in_place_is_np_clip_bit_for_bit(xs: tuple[np.ndarray, ...]) -> None:
    x, a, b = xs
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    expected = np.clip(x, lo, hi)
    got = _clip(x.copy(), lo, hi)
    np.testing.assert_array_equal(got, expected)  # NaN where np.clip has NaN
