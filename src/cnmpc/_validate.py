"""Small input checks shared by the public entry points. Each raises :class:`InputError`."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from cnmpc.errors import InputError
from cnmpc.limits import Range


def all_finite(x: np.ndarray) -> bool:
    """Whether every entry of the float vector ``x`` (a solver's iterate) is finite.

    ``x·x`` is finite when every entry is and below 1e154 in size, and NaN or infinite
    otherwise; then the entries decide (NumPy warns of the overflow). One dot product costs
    half of ``np.isfinite(x).all()``, on every control step's iterates.
    """
    return math.isfinite(np.dot(x, x)) or bool(np.isfinite(x).all())


def _fmt(value: object) -> str:
    text = (
        np.array2string(np.asarray(value), precision=4, threshold=12)
        if _arraylike(value)
        else repr(value)
    )
    return text if len(text) < 200 else text[:197] + "..."


def _arraylike(value: object) -> bool:
    return isinstance(value, np.ndarray | list | tuple)


def as_array(
    name: str, value: object, shape: Sequence[int | None], limit: Range | None = None
) -> np.ndarray:
    """Return ``value`` as a finite float array of ``shape`` (``None`` matches any length),
    every entry in ``limit`` if given (:mod:`cnmpc.limits`)."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(
            f"{name} must be numeric with shape {_shape(shape)}, got {_fmt(value)}"
        ) from None
    if arr.ndim != len(shape) or any(
        s is not None and s != a for s, a in zip(shape, arr.shape, strict=True)
    ):
        raise InputError(f"{name} must have shape {_shape(shape)}, got shape {arr.shape}")
    if not np.isfinite(arr).all():  # the method: np.all's dispatch costs 3 µs a call
        raise InputError(f"{name} must be finite, got {_fmt(arr)}")
    if limit is not None:
        # Vectorised Range.contains (every entry is finite here): a per-entry loop cost
        # ~0.5 µs per entry, on every control step's obstacle points.
        above = arr > limit.low if limit.open_low else arr >= limit.low
        inside = above & (arr <= limit.high)
        if not inside.all():
            bad = arr.ravel()[~inside.ravel()]
            raise InputError(f"{name} must lie in {limit.text()}, got {float(bad[0]):g}")
    return arr


def in_range(name: str, value: object, limit: Range) -> float:
    """A finite number in ``limit`` (:mod:`cnmpc.limits`)."""
    if not _is_number(value) or not limit.contains(float(value)):
        kind = "a number" if limit.infinite else "a finite number"
        raise InputError(f"{name} must be {kind} in {limit.text()}, got {_fmt(value)}")
    return float(value)


def int_in_range(name: str, value: object, limit: Range) -> int:
    """An integer in ``limit`` (:mod:`cnmpc.limits`)."""
    if (
        isinstance(value, bool)
        or not isinstance(value, int | np.integer)
        or not limit.contains(float(value))
    ):
        raise InputError(f"{name} must be an integer in {limit.text()}, got {_fmt(value)}")
    return int(value)


def as_vector(name: str, value: object, n: int, limit: Range | None = None) -> np.ndarray:
    """Return ``value`` as a finite float vector of length ``n``; a scalar is broadcast."""
    if np.ndim(value) == 0:
        value = np.full(n, value, dtype=float) if _is_number(value) else value
    return as_array(name, value, (n,), limit)


def as_nonneg_vector(name: str, value: object, n: int, limit: Range | None = None) -> np.ndarray:
    """A finite vector of length ``n`` with every entry ≥ 0 (diagonal of a PSD weight)."""
    arr = as_vector(name, value, n)
    if np.any(arr < 0):
        raise InputError(f"{name} must be ≥ 0 (a positive semi-definite diagonal), got {_fmt(arr)}")
    return as_array(name, arr, (n,), limit)


def positive(name: str, value: object) -> float:
    """A finite number > 0."""
    if not _is_number(value) or not np.isfinite(value) or value <= 0:
        raise InputError(f"{name} must be a finite number > 0, got {_fmt(value)}")
    return float(value)


def nonneg(name: str, value: object) -> float:
    """A finite number ≥ 0."""
    if not _is_number(value) or not np.isfinite(value) or value < 0:
        raise InputError(f"{name} must be a finite number ≥ 0, got {_fmt(value)}")
    return float(value)


def positive_int(name: str, value: object) -> int:
    """An integer ≥ 1."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise InputError(f"{name} must be an integer ≥ 1, got {_fmt(value)}")
    return int(value)


def _is_number(value: object) -> bool:
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)


def _shape(shape: Sequence[int | None]) -> str:
    return (
        "("
        + ", ".join("n" if s is None else str(s) for s in shape)
        + ("," if len(shape) == 1 else "")
        + ")"
    )


def finite_or_none(name: str, value: object) -> float | None:
    """``None``, or a finite number > 0."""
    return None if value is None else positive(name, value)


def finite_time(value: object, name: str = "t") -> float:
    """A finite time [s]."""
    if type(value) is float and math.isfinite(value):  # a control loop's every step
        return value
    if not _is_number(value) or not np.isfinite(value):
        raise InputError(f"{name} must be a finite time in seconds, got {_fmt(value)}")
    return float(value)


def finite(name: str, value: object) -> float:
    """A finite number."""
    if not _is_number(value) or not np.isfinite(value):
        raise InputError(f"{name} must be a finite number, got {_fmt(value)}")
    return float(value)
