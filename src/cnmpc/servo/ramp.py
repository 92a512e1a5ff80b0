"""How much a joint velocity can change within one controller sample.

A jerk-limited ramp that starts and ends at zero acceleration changes the velocity by ``Δv``
in ``Δv/a + a/j`` when ``Δv ≥ a²/j`` (jerk up, hold ``a``, jerk down), and in ``2·sqrt(Δv/j)``
otherwise (a triangle in acceleration). Requiring that time to be at most ``Ts`` gives the
largest change per sample that the servo stream can always follow.
"""

from __future__ import annotations

import numpy as np


def max_velocity_change(a_max: np.ndarray, j_max: np.ndarray, Ts: float) -> np.ndarray:
    """The largest ``|v_k − v_{k−1}|`` per joint that a ramp from rest acceleration to rest
    acceleration completes within one sample.

    Args:
        a_max: acceleration limits [rad/s² or m/s²], shape (n,).
        j_max: jerk limits [rad/s³ or m/s³], shape (n,).
        Ts: sample time [s].

    Returns:
        ``a·(Ts − a/j)`` where ``Ts ≥ 2a/j``, else ``j·Ts²/4`` [rad/s or m/s], shape (n,).
    """
    a = np.asarray(a_max, dtype=float)
    j = np.asarray(j_max, dtype=float)
    return np.where(Ts >= 2.0 * a / j, a * (Ts - a / j), 0.25 * j * Ts**2)
