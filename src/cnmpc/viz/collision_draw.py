"""Draw the robot's collision spheres (shown or hidden) and the scene's primitives with viser."""

from __future__ import annotations

from typing import Any

import numpy as np

from cnmpc.robot import RobotModel
from cnmpc.scene import Box, HalfSpace, Primitive, SphereObstacle
from cnmpc.viz import style
from cnmpc.viz.spheres import add_spheres


def sphere_layout(robot: RobotModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Link-frame index (S,), centre in that frame (S, 3) [m] and radius (S,) [m] of each
    collision sphere of ``robot`` (none without a collision model)."""
    model = robot.collision
    if model is None:
        return np.zeros(0, dtype=int), np.zeros((0, 3)), np.zeros(0)
    links = np.array([robot.link_index(s.link) for s in model.spheres], dtype=int)
    return links, model.centres(), model.radii()


def sphere_centres(links: np.ndarray, centres: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """World centres (S, 3) [m] of spheres fixed in link frames, for world frames (L, 4, 4)."""
    T = frames[links]
    return np.einsum("sij,sj->si", T[:, :3, :3], centres) + T[:, :3, 3]


def _wxyz(R: np.ndarray) -> np.ndarray:
    from viser import transforms

    return transforms.SO3.from_matrix(R).wxyz


def add_primitive(api: Any, name: str, prim: Primitive) -> Any:
    """One primitive as a translucent node: a ball, a box, or a thin square slab on the solid
    side of a half-space's plane (``style.HALFSPACE_SIZE`` wide) around the point nearest the
    origin."""
    common = {"color": style.PRIMITIVE, "opacity": style.PRIMITIVE_OPACITY, **style.NO_SHADOW}
    if isinstance(prim, SphereObstacle):
        return api.add_icosphere(
            name, radius=float(prim.radius), position=prim.centre, subdivisions=3, **common
        )
    if isinstance(prim, Box):
        return api.add_box(
            name,
            dimensions=tuple(2.0 * prim.half_extents),
            position=prim.centre,
            wxyz=_wxyz(prim.rotation),
            **common,
        )
    if isinstance(prim, HalfSpace):
        n = prim.normal
        z = n
        helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        x = np.cross(helper, z)
        x /= np.linalg.norm(x)
        R = np.column_stack([x, np.cross(z, x), z])
        centre = prim.offset * n - 0.5 * style.HALFSPACE_THICKNESS * n
        size = style.HALFSPACE_SIZE
        return api.add_box(
            name,
            dimensions=(size, size, style.HALFSPACE_THICKNESS),
            position=centre,
            wxyz=_wxyz(R),
            **common,
        )
    raise TypeError(f"cannot draw {type(prim).__name__}")  # Scene checks the types


def add_collision_spheres(api: Any, radii: np.ndarray, visible: bool) -> list[Any]:
    """One translucent sphere node per collision sphere, ``/collision/<i>``."""
    return add_spheres(
        api, "/collision", radii, style.COLLISION_SPHERE, style.COLLISION_SPHERE_OPACITY, visible
    )
