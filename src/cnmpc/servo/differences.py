"""Acceleration and jerk of a sampled velocity stream, by finite differences.

These check a stream independently of the generator's own accelerations: over one servo
period ``Δv/Δt`` is the mean acceleration and the second difference a weighted mean of the
jerk, so neither exceeds a limit that the continuous ramp keeps.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from cnmpc.errors import InputError


class StreamDerivatives(NamedTuple):
    """Finite-difference derivatives of a stream of S samples (n joints).

    Attributes:
        acceleration: ``Δv/Δt`` (S, n) [rad/s² or m/s²], the first one from the rest before
            the stream's start.
        jerk: ``Δa/Δt`` (S, n) [rad/s³ or m/s³], same.
    """

    acceleration: np.ndarray
    jerk: np.ndarray


def stream_derivatives(t: np.ndarray, v: np.ndarray) -> StreamDerivatives:
    """Acceleration and jerk of the velocity samples ``v`` (S, n) [rad/s or m/s] at the
    evenly spaced instants ``t`` (S,) [s]; before ``t[0]`` the stream is taken to be at rest
    acceleration (``v[0]`` held), as a stream from rest starts."""
    t, v = np.asarray(t, dtype=float), np.asarray(v, dtype=float)
    if t.ndim != 1 or v.ndim != 2 or len(t) != len(v) or len(t) < 2:
        raise InputError(
            f"a stream needs ≥ 2 instants t (S,) and velocities v (S, n), got shapes "
            f"{t.shape} and {v.shape}"
        )
    dt = np.diff(t)
    if np.any(dt <= 0):
        raise InputError("the stream's instants t must be increasing")
    dt = np.r_[dt[0], dt][:, None]  # the same period before the start
    acc = np.diff(np.vstack([v[:1], v]), axis=0) / dt
    jerk = np.diff(np.vstack([np.zeros_like(acc[:1]), acc]), axis=0) / dt
    return StreamDerivatives(acc, jerk)
