"""Triangle surfaces of coal collision shapes, each enclosing its shape.

A mesh is its own triangles. A box is exact (12 triangles). A cylinder, cone, sphere or capsule
becomes a circumscribed convex polyhedron: it contains the shape, so covering the polyhedron
covers the shape. The polyhedron reaches at most 0.9 % of the radius beyond a cylinder or
cone (24 sides), 1.4 % beyond a sphere or capsule (256 points).
"""

from __future__ import annotations

from typing import NamedTuple

import coal
import numpy as np
from scipy.spatial import ConvexHull

from cnmpc.errors import RobotModelError

#: Sides of the polygon circumscribing a circle.
SIDES = 24
#: Points of the polyhedron circumscribing a sphere (Fibonacci lattice).
SPHERE_POINTS = 256


class Surface(NamedTuple):
    """A triangle surface.

    Attributes:
        vertices: (m, 3) vertex positions [m].
        triangles: (k, 3) vertex indices of each triangle.
    """

    vertices: np.ndarray
    triangles: np.ndarray


def surface(shape: coal.CollisionGeometry) -> Surface:
    """The triangle surface of a coal shape, in the shape's own frame [m] (module doc).

    Raises:
        RobotModelError: the shape is not a mesh, convex, box, cylinder, cone, sphere or capsule.
    """
    if isinstance(shape, coal.BVHModelBase):
        return _mesh(shape)
    if isinstance(shape, coal.ConvexBase):
        return _hull(np.asarray(shape.points(), dtype=float))
    if isinstance(shape, coal.Box):
        h = np.asarray(shape.halfSide, dtype=float)
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
        return _hull(corners * h)
    if isinstance(shape, coal.Cylinder):
        ring = _ring(shape.radius)
        h = shape.halfLength
        return _hull(np.vstack([_lift(ring, -h), _lift(ring, h)]))
    if isinstance(shape, coal.Cone):  # apex at +halfLength, base at −halfLength
        h = shape.halfLength
        return _hull(np.vstack([_lift(_ring(shape.radius), -h), [[0.0, 0.0, h]]]))
    if isinstance(shape, coal.Sphere):
        return _hull(_ball(shape.radius))
    if isinstance(shape, coal.Capsule):
        ball, h = _ball(shape.radius), shape.halfLength
        lift = np.array([0.0, 0.0, h])
        return _hull(np.vstack([ball - lift, ball + lift]))
    raise RobotModelError(
        f"collision shape {type(shape).__name__} is not supported; allowed are meshes, convex "
        "meshes, boxes, cylinders, cones, spheres and capsules"
    )


def _mesh(bvh: coal.BVHModelBase) -> Surface:
    vertices = np.asarray(bvh.vertices(), dtype=float).reshape(-1, 3)
    tris = [bvh.tri_indices(i) for i in range(bvh.num_tris)]
    triangles = np.array([[t[0], t[1], t[2]] for t in tris], dtype=int).reshape(-1, 3)
    if len(triangles) == 0:  # a point cloud: its points are all there is to cover
        triangles = np.zeros((0, 3), dtype=int)
    return Surface(vertices, triangles)


def _hull(points: np.ndarray) -> Surface:
    hull = ConvexHull(points)
    return Surface(np.asarray(points, dtype=float), np.asarray(hull.simplices, dtype=int))


def _ring(radius: float) -> np.ndarray:
    """(SIDES, 2) corners of the regular polygon circumscribing a circle of ``radius``."""
    a = 2 * np.pi * np.arange(SIDES) / SIDES
    return radius / np.cos(np.pi / SIDES) * np.column_stack([np.cos(a), np.sin(a)])


def _lift(ring: np.ndarray, z: float) -> np.ndarray:
    return np.column_stack([ring, np.full(len(ring), z)])


def _ball(radius: float) -> np.ndarray:
    """Vertices of a convex polyhedron containing the ball of ``radius`` about the origin:
    a Fibonacci lattice scaled until its nearest face plane is ``radius`` away."""
    i = np.arange(SPHERE_POINTS) + 0.5
    z = 1 - 2 * i / SPHERE_POINTS
    phi = np.pi * (1 + 5**0.5) * i
    r = np.sqrt(1 - z**2)
    unit = np.column_stack([r * np.cos(phi), r * np.sin(phi), z])
    hull = ConvexHull(unit)
    nearest = float(np.min(-hull.equations[:, 3]))  # face planes: n·x + d = 0, |n| = 1
    return unit * (radius / nearest)
