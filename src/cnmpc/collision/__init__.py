"""The robot's own shape: collision spheres on its links and self-collision pairs."""

from cnmpc.collision.sphere import CollisionModel, CollisionSphere

__all__ = ["CollisionModel", "CollisionSphere"]
