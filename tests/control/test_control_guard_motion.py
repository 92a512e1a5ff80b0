"""The guard's vectorised motion against the stage-by-stage loop it replaced."""

from __future__ import annotations

import numpy as np
import pytest

from cnmpc.control.guard_motion import brake_times, braking_velocities, ramp_and_brake
from cnmpc.control.safety import rate_limit
from cnmpc.servo.ramp import RampTimes, max_velocity_change, ramp_displacement

INSTANTS, SAMPLES = 4, 8


def _loop_motion(q, v_last, j, dv, v_max, Ts, v):
    """The motion as the controller computed it before: one ramp per sample, in a loop."""
    within = Ts * np.arange(1, INSTANTS + 1) / INSTANTS
    taus, Qs = [within], [q + ramp_displacement(v_last, v, j, Ts, within)]
    q_i, v_i, t_i = Qs[0][-1], v, Ts
    for _ in range(SAMPLES):
        if not np.any(v_i):
            break
        v_next = rate_limit(np.zeros_like(v_i), v_i, dv, v_max)
        taus.append(t_i + within)
        Qs.append(q_i + ramp_displacement(v_i, v_next, j, Ts, within))
        q_i, v_i, t_i = Qs[-1][-1], v_next, t_i + Ts
    return np.concatenate(taus), np.concatenate(Qs)


@pytest.mark.parametrize("seed", range(20))
def test_ramp_and_brake_matches_the_loop(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n, Ts = 7, rng.choice([0.01, 0.05, 0.1])
    v_max = rng.uniform(0.5, 2.5, n)
    j = rng.uniform(50.0, 500.0, n)
    dv = max_velocity_change(rng.uniform(2.0, 15.0, n), j, Ts)
    q = rng.uniform(-2.0, 2.0, n)
    v_last = rng.uniform(-1.0, 1.0, n) * v_max
    v = np.clip(v_last + rng.uniform(-1.0, 1.0, n) * dv, -v_max, v_max)
    if seed % 4 == 0:
        v[: n // 2] = 0.0  # joints at rest
    if seed % 5 == 0:
        v = v * 0.0  # all at rest: no braking sample
    if seed % 7 == 0:
        v = 3.0 * v_max * np.sign(v + 1e-3)  # beyond the limits: saturating steps
    times = brake_times(Ts, INSTANTS, SAMPLES)
    motion = ramp_and_brake(q, v_last, RampTimes.at(j, Ts, times[0]), dv, v_max, times)
    tau, Q = motion(v)
    tau_ref, Q_ref = _loop_motion(q, v_last, j, dv, v_max, Ts, v)
    assert tau.shape == tau_ref.shape and Q.shape == Q_ref.shape
    np.testing.assert_allclose(tau, tau_ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(Q, Q_ref, rtol=0, atol=1e-12)


def test_braking_velocities_step_as_rate_limit() -> None:
    rng = np.random.default_rng(3)
    v_max, dv = np.full(5, 1.5), rng.uniform(0.05, 0.4, 5)
    v = rng.uniform(-1.5, 1.5, 5)
    V = braking_velocities(v, dv, v_max, SAMPLES)
    for i in range(SAMPLES):
        np.testing.assert_allclose(V[i + 1], rate_limit(np.zeros(5), V[i], dv, v_max), atol=1e-12)
    assert np.any(V == 0.0) and not np.any(np.signbit(V[V == 0.0]))  # no −0.0


def test_ramps_at_once_match_one_by_one() -> None:
    rng = np.random.default_rng(1)
    j, Ts, t = rng.uniform(50.0, 300.0, 4), 0.1, np.linspace(0.0, 0.12, 7)
    v0, v1 = rng.uniform(-1.0, 1.0, (3, 4)), rng.uniform(-1.0, 1.0, (3, 4))
    both = ramp_displacement(v0, v1, j, Ts, t)
    for s in range(3):
        np.testing.assert_array_equal(both[s], ramp_displacement(v0[s], v1[s], j, Ts, t))
