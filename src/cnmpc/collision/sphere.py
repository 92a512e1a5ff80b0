"""The robot's collision model: spheres fixed on its links, and the pairs that may touch."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cnmpc._validate import as_vector, nonneg
from cnmpc.errors import InputError


@dataclass(frozen=True, eq=False)
class CollisionSphere:
    """A sphere fixed in a link frame. A test point is a sphere of radius 0.

    Attributes:
        link: name of the link frame the sphere is fixed in.
        centre: its centre in that frame [m], shape (3,).
        radius: its radius [m] (≥ 0).
    """

    link: str
    centre: np.ndarray
    radius: float

    def __post_init__(self) -> None:
        if not isinstance(self.link, str):
            raise InputError(f"CollisionSphere.link must be a link name, got {self.link!r}")
        object.__setattr__(self, "centre", as_vector("CollisionSphere.centre", self.centre, 3))
        object.__setattr__(self, "radius", nonneg("CollisionSphere.radius", self.radius))


@dataclass(frozen=True, eq=False)
class CollisionModel:
    """Spheres on the robot's links and the sphere pairs checked for self-collision.

    Attributes:
        spheres: the spheres, any order.
        pairs: index pairs ``(i, j)``, ``i < j``, into ``spheres`` whose links may touch
            (adjacent links and link pairs that never collide are left out).
    """

    spheres: tuple[CollisionSphere, ...]
    pairs: tuple[tuple[int, int], ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "spheres", tuple(self.spheres))
        for s in self.spheres:
            if not isinstance(s, CollisionSphere):
                raise InputError(
                    f"CollisionModel.spheres must be CollisionSphere, got {type(s).__name__}"
                )
        pairs = tuple((int(i), int(j)) for i, j in self.pairs)
        for i, j in pairs:
            if not 0 <= i < j < len(self.spheres):
                raise InputError(
                    f"CollisionModel.pairs: ({i}, {j}) must satisfy 0 ≤ i < j < "
                    f"{len(self.spheres)} (the number of spheres)"
                )
        object.__setattr__(self, "pairs", pairs)

    @property
    def links(self) -> tuple[str, ...]:
        """The links that carry at least one sphere, in first-seen order."""
        return tuple(dict.fromkeys(s.link for s in self.spheres))

    def centres(self) -> np.ndarray:
        """Sphere centres in their link frames (m, 3) [m]."""
        return np.array([s.centre for s in self.spheres]).reshape(-1, 3)

    def radii(self) -> np.ndarray:
        """Sphere radii (m,) [m]."""
        return np.array([s.radius for s in self.spheres])
