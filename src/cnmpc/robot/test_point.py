"""Test points: spheres fixed on the robot's links, kept away from obstacles (paper eq. 32–33)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cnmpc import limits
from cnmpc._validate import as_vector, in_range
from cnmpc.errors import InputError


@dataclass(frozen=True, eq=False)
class TestPoint:
    """A point fixed in a link frame with its own clearance.

    Attributes:
        link: name of the link frame the point is fixed in.
        offset: position in that frame [m], shape (3,).
        d_min: minimum allowed distance to any obstacle point [m] (> 0).
        c: weight of its barrier cost term c / (d² − d_min²) [m²] (> 0).
    """

    __test__ = False  # not a pytest class

    link: str
    offset: np.ndarray
    d_min: float
    c: float = 0.1

    def __post_init__(self) -> None:
        if isinstance(self.link, bool) or not isinstance(self.link, str | int | np.integer):
            raise InputError(
                f"TestPoint.link must be a link name (str) or index (int), got {self.link!r}"
            )
        object.__setattr__(
            self, "offset", as_vector("TestPoint.offset", self.offset, 3, limits.COORDINATE)
        )
        object.__setattr__(self, "d_min", in_range("TestPoint.d_min", self.d_min, limits.D_MIN))
        object.__setattr__(self, "c", in_range("TestPoint.c", self.c, limits.POSITIVE_WEIGHT))
