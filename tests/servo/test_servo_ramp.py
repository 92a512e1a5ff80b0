"""ramp_displacement on precomputed instants (RampTimes) against the formula it was before."""

from __future__ import annotations

import numpy as np
import pytest

from cnmpc.servo.ramp import RampTimes, max_velocity_change, ramp_displacement


def _formula(v0, v1, j, Ts, t):
    """The closed form as written before the instants' terms were computed once."""
    t = np.asarray(t, dtype=float)[:, None]
    dv = v1 - v0
    s = np.sign(dv)
    mag = np.minimum(np.abs(dv), 0.25 * j * Ts**2)
    A = 0.5 * (j * Ts - np.sqrt(np.maximum((j * Ts) ** 2 - 4.0 * j * mag, 0.0)))
    t1 = A / j
    x_T = Ts * (v0 + v1) / 2
    p1 = v0 * t + s * j * t**3 / 6
    x1 = v0 * t1 + s * j * t1**3 / 6
    tau = t - t1
    p2 = x1 + (v0 + s * j * t1**2 / 2) * tau + s * A * tau**2 / 2
    r = Ts - t
    p3 = x_T - (v1 * r - s * j * r**3 / 6)
    hold = x_T + v1 * (t - Ts)
    return np.where(t >= Ts, hold, np.where(t >= Ts - t1, p3, np.where(t >= t1, p2, p1)))


@pytest.mark.parametrize("seed", range(10))
def test_ramp_matches_the_formula(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n, Ts = 6, float(rng.choice([0.01, 0.1]))
    j = rng.uniform(20.0, 500.0, n)
    dv = max_velocity_change(rng.uniform(1.0, 20.0, n), j, Ts)
    t = np.sort(rng.uniform(0.0, 1.5 * Ts, 9))
    v0 = rng.uniform(-1.0, 1.0, n)
    v1 = v0 + rng.uniform(-1.2, 1.2, n) * dv  # some beyond the largest change
    want = _formula(v0, v1, j, Ts, t)
    np.testing.assert_allclose(ramp_displacement(v0, v1, j, Ts, t), want, rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        RampTimes.at(j, Ts, t).displacement(v0, v1), want, rtol=0, atol=1e-12
    )
