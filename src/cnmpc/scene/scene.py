"""A scene: the primitives (half-spaces, boxes, spheres) around the robot.

Point clouds stay :class:`cnmpc.Obstacles`, measured each step; a scene's primitives are fixed
when the :class:`cnmpc.Problem` is built.
"""

from __future__ import annotations

from dataclasses import dataclass

from cnmpc.errors import InputError
from cnmpc.scene.box import Box
from cnmpc.scene.halfspace import HalfSpace
from cnmpc.scene.sphere import SphereObstacle

Primitive = HalfSpace | Box | SphereObstacle


@dataclass(frozen=True, eq=False)
class Scene:
    """Static obstacle primitives.

    Attributes:
        primitives: half-spaces, boxes and spheres, any order.
    """

    primitives: tuple[Primitive, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.primitives, list | tuple):
            raise InputError(
                "Scene.primitives must be a sequence of HalfSpace, Box or SphereObstacle, "
                f"got {type(self.primitives).__name__}"
            )
        object.__setattr__(self, "primitives", tuple(self.primitives))
        for p in self.primitives:
            if not isinstance(p, HalfSpace | Box | SphereObstacle):
                raise InputError(
                    f"Scene.primitives must be HalfSpace, Box or SphereObstacle, got "
                    f"{type(p).__name__}"
                )

    def __len__(self) -> int:
        return len(self.primitives)

    def of_type(self, kind: type) -> tuple[Primitive, ...]:
        """The primitives of one type, in order."""
        return tuple(p for p in self.primitives if isinstance(p, kind))
