"""brake_within_limits: commands that no solve planned (fallback, stop) keep every joint able
to stop before its limit at the acceleration limits; checked by simulating the stream's ramps
sample by sample, as the kinematic plant integrates them."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from cnmpc.control.safety import brake_within_limits, clamp_velocity, decelerate

TS = 0.1
V_MAX = np.array([2.0])
Q_MIN, Q_MAX = np.array([-1.0]), np.array([1.0])


def _run(q: float, v_last: float, plan: float, dv: float, steps: int, brake: bool) -> np.ndarray:
    """Joint positions over ``steps`` samples: the plan's velocity for half of them, then the
    controller's stop; each command through the brake (or not) and the clamp."""
    qs, qv, last, dv_max = [q], np.array([q]), np.array([v_last]), np.array([dv])
    for k in range(steps):
        v = np.array([plan]) if k < steps // 2 else decelerate(last, V_MAX, TS, dv_max)
        if brake:
            v = brake_within_limits(v, qv, last, Q_MIN, Q_MAX, TS, dv_max)
        v = clamp_velocity(v, qv, Q_MIN, Q_MAX, V_MAX, TS, last, dv_max)
        qv = qv + 0.5 * TS * (last + v)  # the ramp from the last command, integrated exactly
        last = v
        qs.append(float(qv[0]))
    return np.array(qs)


@settings(max_examples=200, deadline=None)
@given(
    start=st.floats(-0.99, 0.99),
    plan=st.floats(-2.0, 2.0),
    dv=st.floats(0.02, 1.5),
)
def test_a_plan_into_a_limit_then_a_stop_never_crosses_it(start: float, plan: float, dv: float):
    qs = _run(start, 0.0, plan, dv, 60, brake=True)
    assert np.all(qs <= Q_MAX[0] + 1e-9) and np.all(qs >= Q_MIN[0] - 1e-9)


def test_without_it_a_fast_plan_overshoots() -> None:
    """The clamp alone lets the joint reach its limit at speed; braking then overshoots."""
    assert _run(0.0, 0.0, 2.0, 0.2, 40, brake=False).max() > Q_MAX[0] + 0.05
    assert _run(0.0, 0.0, 2.0, 0.2, 40, brake=True).max() <= Q_MAX[0] + 1e-9


def test_far_from_the_limits_and_away_from_them_the_command_is_unchanged() -> None:
    dv = np.array([0.5])
    v = np.array([1.5])
    np.testing.assert_array_equal(
        brake_within_limits(v, np.array([-0.5]), v, Q_MIN, Q_MAX, TS, dv), v
    )
    # Next to the upper limit, moving down: nothing to brake for.
    np.testing.assert_array_equal(
        brake_within_limits(-v, np.array([0.999]), -v, Q_MIN, Q_MAX, TS, dv), -v
    )
    # No limits at all (a continuous joint).
    inf = np.array([np.inf])
    np.testing.assert_array_equal(brake_within_limits(v, np.array([0.0]), v, -inf, inf, TS, dv), v)


def test_at_rest_on_a_limit_it_stays_and_may_leave() -> None:
    dv = np.array([0.5])
    at, rest = Q_MAX.copy(), np.zeros(1)
    assert brake_within_limits(np.array([1.0]), at, rest, Q_MIN, Q_MAX, TS, dv)[0] == 0.0
    assert brake_within_limits(np.array([-1.0]), at, rest, Q_MIN, Q_MAX, TS, dv)[0] == -1.0
    assert brake_within_limits(rest, at, rest, Q_MIN, Q_MAX, TS, dv)[0] == 0.0


def test_too_fast_to_stop_brakes_as_hard_as_allowed_but_never_reverses() -> None:
    dv = np.array([0.2])
    near, fast = np.array([0.99]), np.array([1.5])
    assert brake_within_limits(fast, near, fast, Q_MIN, Q_MAX, TS, dv)[0] == 1.3
    slow = np.array([0.1])
    assert brake_within_limits(slow, np.array([1.001]), slow, Q_MIN, Q_MAX, TS, dv)[0] == 0.0
