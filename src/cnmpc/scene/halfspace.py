"""A half-space obstacle: a floor, a table top, a wall."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cnmpc._validate import as_vector, finite
from cnmpc.errors import InputError
from cnmpc.scene._ops import Scalar


@dataclass(frozen=True, eq=False)
class HalfSpace:
    """The solid ``{x : n·x ≤ offset}``; free space is ``n·x > offset``.

    The normal points out of the solid into free space: a floor at z = 0 is
    ``HalfSpace((0, 0, 1), 0.0)``.

    Attributes:
        normal: outward normal n, shape (3,); stored normalised.
        offset: b [m], the plane is ``n·x = b`` (with the normalised n).
    """

    normal: np.ndarray
    offset: float = 0.0

    def __post_init__(self) -> None:
        n = as_vector("HalfSpace.normal", self.normal, 3)
        norm = float(np.linalg.norm(n))
        if norm < 1e-9:
            raise InputError(f"HalfSpace.normal must be a nonzero vector, got {n.tolist()}")
        b = finite("HalfSpace.offset", self.offset)
        object.__setattr__(self, "normal", n / norm)
        object.__setattr__(self, "offset", b / norm)

    def distance(self, x: list[Scalar]) -> Scalar:
        """Signed distance ``n·x − b`` [m] of points ``x = [x, y, z]`` (exact, linear)."""
        n = self.normal
        return n[0] * x[0] + n[1] * x[1] + n[2] * x[2] - self.offset
