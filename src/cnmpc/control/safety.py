"""The last line of defence before a command leaves the controller."""

from __future__ import annotations

import numpy as np

STOP_TIME = 0.5  # [s] to decelerate from full speed to rest when no plan is left


def clamp_velocity(
    v: np.ndarray,
    q: np.ndarray,
    q_min: np.ndarray,
    q_max: np.ndarray,
    v_max: np.ndarray,
    Ts: float,
    v_last: np.ndarray | None = None,
    dv_max: np.ndarray | None = None,
) -> np.ndarray:
    """Finite velocities within ±v_max that do not push a joint further out of its limits,
    and within ``dv_max`` of the last command ``v_last`` (acceleration limits).

    Non-finite entries become 0. Inside the limits one step of ``Ts`` may reach a limit but not
    cross it; outside them a joint may only move back in. Without ``v_last`` the velocity is
    held over the sample (``q + Ts·v``); with it the sample covers ``Ts·(v_last + v)/2`` (the
    servo stream's ramp). The acceleration limits come last and win: a command is never a
    step, and the OCP's position bounds plan the braking in time. ``q`` must be finite.
    """
    v = np.where(np.isfinite(v), v, 0.0)
    held = np.zeros_like(v) if v_last is None else v_last
    gain = 1.0 if v_last is None else 2.0  # displacement = Ts·(held + v)/gain
    # q is finite (Robot.check_q), so an infinite limit gives an infinite room.
    room_lo = np.minimum(q_min - q, 0.0)
    room_hi = np.maximum(q_max - q, 0.0)
    lo = gain * room_lo / Ts - held
    hi = gain * room_hi / Ts - held
    v = _clip(v, np.maximum(lo, -v_max), np.minimum(hi, v_max))
    if v_last is None or dv_max is None:
        return v
    return rate_limit(v, v_last, dv_max, v_max)


def rate_limit(
    v: np.ndarray, v_last: np.ndarray, dv_max: np.ndarray, v_max: np.ndarray
) -> np.ndarray:
    """``v`` within ``dv_max`` [rad/s or m/s] of ``v_last`` and within ±v_max."""
    lo = np.maximum(v_last - dv_max, -v_max)
    hi = np.minimum(v_last + dv_max, v_max)
    return _clip(v, np.minimum(lo, hi), np.maximum(lo, hi))


def _clip(v: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``np.clip(v, lo, hi)`` (which is ``min(max(v, lo), hi)``, also where lo > hi) without
    its Python-level dispatch: a third of the cost, on every control step."""
    return np.minimum(np.maximum(v, lo), hi)


def brake_within_limits(
    v: np.ndarray,
    q: np.ndarray,
    v_last: np.ndarray,
    q_min: np.ndarray,
    q_max: np.ndarray,
    Ts: float,
    dv_max: np.ndarray,
) -> np.ndarray:
    """``v`` no faster towards a joint limit than a robot that then brakes as hard as
    ``dv_max`` allows can stop from before the limit.

    For the commands that no solve planned (the fallback plan's next velocity, the stop):
    a solved plan keeps its joints within their bounds over the horizon, but the plan's last
    velocity may still head for a limit, and :func:`clamp_velocity`'s room is one sample's.
    This sample covers ``Ts·(v_last + v)/2`` and braking from ``v`` by ``dv_max`` per sample
    ``Ts·v²/(2·dv_max)`` plus at most ``Ts·dv_max/8`` (the last, partial sample); ``v`` is
    the largest speed for which both fit in the room, 0 at the least (a joint at rest is
    never pushed away from its limit), and the hardest braking (``v_last ∓ dv_max``, to rest
    at most) where not even that fits. Non-finite limits impose nothing.

    Args:
        v, v_last: the command and the last one [rad/s or m/s].
        q, q_min, q_max: measured configuration and joint limits [rad or m].
        Ts: sample time [s].
        dv_max: the largest velocity change per sample (> 0) [rad/s or m/s].
    """
    with np.errstate(invalid="ignore"):
        room_hi = np.where(np.isfinite(q_max), q_max - q, np.inf)
        room_lo = np.where(np.isfinite(q_min), q - q_min, np.inf)
        up = dv_max * (2.0 * room_hi / Ts - v_last)  # (the discriminant) / 4
        down = dv_max * (2.0 * room_lo / Ts + v_last)
        fit_hi = np.maximum(np.sqrt(np.maximum(up, 0.0)) - dv_max / 2, 0.0)
        fit_lo = np.minimum(dv_max / 2 - np.sqrt(np.maximum(down, 0.0)), 0.0)
        # No speed fits: brake as hard as allowed, to rest at most (never reverse).
        hi = np.where(up >= 0.0, fit_hi, np.maximum(v_last - dv_max, 0.0))
        lo = np.where(down >= 0.0, fit_lo, np.minimum(v_last + dv_max, 0.0))
    return _clip(v, lo, hi)


def decelerate(
    v_last: np.ndarray, v_max: np.ndarray, Ts: float, dv_max: np.ndarray | None = None
) -> np.ndarray:
    """One step of a linear ramp to rest, at most ``v_max·Ts/STOP_TIME`` per step and at most
    ``dv_max`` (the acceleration limits)."""
    dv = v_max * Ts / STOP_TIME
    if dv_max is not None:
        dv = np.minimum(dv, dv_max)
    return np.sign(v_last) * np.maximum(np.abs(v_last) - dv, 0.0)
