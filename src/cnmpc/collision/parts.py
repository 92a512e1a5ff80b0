"""Spheres labelled with the part of the robot they cover (a URDF link, or a link frame)."""

from __future__ import annotations

from typing import NamedTuple

from cnmpc.collision.sphere import CollisionSphere
from cnmpc.errors import InputError


class PartSpheres(NamedTuple):
    """Spheres and, for each, the part it covers.

    Self-collision pairs are chosen between parts: a URDF link for fitted spheres (an SRDF
    names those; several ride on one link frame), the link frame's name for hand-made ones.

    Attributes:
        spheres: the spheres.
        parts: one part name per sphere.
    """

    spheres: tuple[CollisionSphere, ...]
    parts: tuple[str, ...]

    @classmethod
    def of_links(cls, spheres: tuple[CollisionSphere, ...]) -> PartSpheres:
        """Each sphere its own link frame's part (hand-made spheres)."""
        return cls(tuple(spheres), tuple(s.link for s in spheres))

    def check(self) -> PartSpheres:
        """Itself, after checking there is one part per sphere."""
        if len(self.parts) != len(self.spheres):
            raise InputError(
                f"PartSpheres: {len(self.parts)} parts for {len(self.spheres)} spheres; "
                "give one part per sphere"
            )
        return self

    def joined(self, other: PartSpheres) -> PartSpheres:
        """These spheres, then ``other``'s."""
        return PartSpheres(self.spheres + other.spheres, self.parts + other.parts)
