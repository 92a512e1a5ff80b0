"""A spherical obstacle."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cnmpc._validate import as_vector, nonneg
from cnmpc.scene import _ops
from cnmpc.scene._ops import Scalar


@dataclass(frozen=True, eq=False)
class SphereObstacle:
    """A solid ball.

    Attributes:
        centre: its centre [m], shape (3,).
        radius: its radius [m] (≥ 0).
    """

    centre: np.ndarray
    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "centre", as_vector("SphereObstacle.centre", self.centre, 3))
        object.__setattr__(self, "radius", nonneg("SphereObstacle.radius", self.radius))

    def squared_centre_distance(self, x: list[Scalar]) -> Scalar:
        """``‖x − centre‖²`` [m²]: smooth everywhere; the OCP's constraint uses this form."""
        c = self.centre
        return (x[0] - c[0]) ** 2 + (x[1] - c[1]) ** 2 + (x[2] - c[2]) ** 2

    def distance(self, x: list[Scalar]) -> Scalar:
        """Signed distance ``‖x − centre‖ − radius`` [m] (exact; not differentiable at the
        centre, which is why the OCP uses :meth:`squared_centre_distance`)."""
        return _ops.sqrt(self.squared_centre_distance(x)) - self.radius
