"""The last line of defence before a command leaves the controller."""

from __future__ import annotations

import numpy as np

STOP_TIME = 0.5  # [s] to decelerate from full speed to rest when no plan is left


def clamp_velocity(
    v: np.ndarray, q: np.ndarray, q_min: np.ndarray, q_max: np.ndarray, v_max: np.ndarray, Ts: float
) -> np.ndarray:
    """Finite velocities within ±v_max that do not push a joint further out of its limits.

    Non-finite entries become 0. Inside the limits one step of ``Ts`` may reach a limit but not
    cross it; outside them a joint may only move back in.
    """
    v = np.where(np.isfinite(v), v, 0.0)
    with np.errstate(invalid="ignore"):
        lo = np.minimum(np.where(np.isfinite(q_min), (q_min - q) / Ts, -np.inf), 0.0)
        hi = np.maximum(np.where(np.isfinite(q_max), (q_max - q) / Ts, np.inf), 0.0)
    return np.clip(v, np.maximum(lo, -v_max), np.minimum(hi, v_max))


def decelerate(v_last: np.ndarray, v_max: np.ndarray, Ts: float) -> np.ndarray:
    """One step of a linear ramp to rest, at most ``v_max·Ts/STOP_TIME`` per step."""
    dv = v_max * Ts / STOP_TIME
    return np.sign(v_last) * np.maximum(np.abs(v_last) - dv, 0.0)
