"""Elementwise operations for numpy arrays and CasADi SX alike, so that each distance function
has one implementation for both (numeric: vectorised over points; symbolic: differentiable)."""

from __future__ import annotations

from typing import Any

import casadi as cs
import numpy as np

Scalar = Any  # np.ndarray (m,) or cs.SX (1×1)


def is_symbolic(x: object) -> bool:
    """True for CasADi expressions."""
    return isinstance(x, cs.SX | cs.MX | cs.DM)


def where(cond: Scalar, a: Scalar, b: Scalar) -> Scalar:
    """``a`` where ``cond`` holds, else ``b``."""
    return cs.if_else(cond, a, b) if is_symbolic(cond) else np.where(cond, a, b)


def sqrt(x: Scalar) -> Scalar:
    return cs.sqrt(x) if is_symbolic(x) else np.sqrt(x)


def exp(x: Scalar) -> Scalar:
    return cs.exp(x) if is_symbolic(x) else np.exp(x)


def log(x: Scalar) -> Scalar:
    return cs.log(x) if is_symbolic(x) else np.log(x)


def fmax(a: Scalar, b: Scalar) -> Scalar:
    return cs.fmax(a, b) if is_symbolic(a) or is_symbolic(b) else np.maximum(a, b)


def fmin(a: Scalar, b: Scalar) -> Scalar:
    return cs.fmin(a, b) if is_symbolic(a) or is_symbolic(b) else np.minimum(a, b)
