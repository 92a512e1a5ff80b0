"""Obstacle primitives beyond points: half-spaces, boxes, spheres, and their distances."""

from cnmpc.scene.box import Box
from cnmpc.scene.distance import clearance_value, signed_distance
from cnmpc.scene.halfspace import HalfSpace
from cnmpc.scene.scene import Primitive, Scene
from cnmpc.scene.sphere import SphereObstacle

__all__ = [
    "Box",
    "HalfSpace",
    "Primitive",
    "Scene",
    "SphereObstacle",
    "clearance_value",
    "signed_distance",
]
