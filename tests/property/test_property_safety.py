"""Property: the last line of defence turns any velocity into a finite, admissible one."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from cnmpc.control.safety import clamp_velocity, decelerate

N = 6
anything = st.floats(allow_nan=True, allow_infinity=True, width=64)
finite = st.floats(-10.0, 10.0)


@settings(max_examples=100, deadline=None)
@given(
    v=hnp.arrays(float, N, elements=anything),
    q=hnp.arrays(float, N, elements=finite),
    lo=hnp.arrays(float, N, elements=st.floats(-5.0, 0.0)),
    span=hnp.arrays(float, N, elements=st.floats(0.0, 5.0)),
    v_max=hnp.arrays(float, N, elements=st.floats(0.01, 5.0)),
    Ts=st.floats(1e-3, 1.0),
)
def test_clamped_velocity_is_finite_bounded_and_never_leaves_the_limits(
    v: np.ndarray, q: np.ndarray, lo: np.ndarray, span: np.ndarray, v_max: np.ndarray, Ts: float
) -> None:
    hi = lo + span
    out = clamp_velocity(v, q, lo, hi, v_max, Ts)
    assert np.all(np.isfinite(out))
    assert np.all(np.abs(out) <= v_max)
    q_next = q + Ts * out
    tol = 1e-9 * (1 + np.abs(q))
    # Inside: stays inside. Outside: does not go further out.
    assert np.all(q_next <= np.maximum(hi, q) + tol)
    assert np.all(q_next >= np.minimum(lo, q) - tol)


@settings(max_examples=50, deadline=None)
@given(
    v=hnp.arrays(float, N, elements=st.floats(-5.0, 5.0)),
    v_max=hnp.arrays(float, N, elements=st.floats(0.01, 5.0)),
    Ts=st.floats(1e-3, 0.5),
)
def test_deceleration_never_speeds_up_and_reaches_rest(
    v: np.ndarray, v_max: np.ndarray, Ts: float
) -> None:
    v = np.clip(v, -v_max, v_max)
    for _ in range(int(np.ceil(0.5 / Ts)) + 1):  # STOP_TIME = 0.5 s from full speed
        nxt = decelerate(v, v_max, Ts)
        assert np.all(np.abs(nxt) <= np.abs(v)) and np.all(np.sign(nxt) * np.sign(v) >= 0)
        assert np.all(np.abs(v - nxt) <= v_max * Ts / 0.5 + 1e-12)
        v = nxt
    assert np.all(v == 0.0)
