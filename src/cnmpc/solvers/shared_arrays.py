"""Inputs read in place from arrays another evaluator owns (no copies between them)."""

from __future__ import annotations

import numpy as np


def check_shareable(name: str, array: np.ndarray, like: np.ndarray) -> None:
    """Raise ``ValueError`` unless ``array`` can stand in for input ``name`` (``like``): the
    same shape, float64, contiguous (its memory is read by C)."""
    if array.shape != like.shape or array.dtype != np.float64:
        raise ValueError(f"input {name}: expected {like.shape} float64")
    if not array.flags.c_contiguous:
        raise ValueError(f"input {name}: array must be contiguous")
