"""Fitted spheres cover every point of the collision geometry, with few spheres."""

from __future__ import annotations

import coal
import numpy as np
import pytest

from cnmpc.collision.fit import fit_spheres
from cnmpc.collision.geometry import LinkGeometry
from cnmpc.collision.shapes import surface
from cnmpc.errors import InputError


def outside(points: np.ndarray, spheres) -> np.ndarray:
    """How far each point is outside the union of the spheres [m] (≤ 0: inside)."""
    c = np.array([s.centre for s in spheres])
    r = np.array([s.radius for s in spheres])
    return np.min(np.linalg.norm(points[:, None, :] - c[None], axis=2) - r[None], axis=1)


def face_samples(g: LinkGeometry, per_face: int, rng: np.random.Generator) -> np.ndarray:
    """Uniform random points on each triangle, plus its edge midpoints."""
    A, B, C = (g.vertices[g.triangles[:, k]] for k in range(3))
    u = rng.random((per_face, len(A), 1))
    v = rng.random((per_face, len(A), 1))
    flip = u + v > 1
    u, v = np.where(flip, 1 - u, u), np.where(flip, 1 - v, v)
    inner = A + u * (B - A) + v * (C - A)
    mids = np.vstack([(A + B) / 2, (B + C) / 2, (C + A) / 2])
    return np.vstack([inner.reshape(-1, 3), mids])


@pytest.mark.parametrize(("arm", "per_face", "most"), [("panda_arm", 40, 32), ("xarm_arm", 3, 22)])
def test_spheres_cover_every_vertex_and_face_of_the_urdf_meshes(
    arm: str, per_face: int, most: int, request: pytest.FixtureRequest
) -> None:
    rng = np.random.default_rng(1)
    total = 0
    for g in request.getfixturevalue(arm).geometry:
        fit = fit_spheres(g)
        total += len(fit.spheres)
        assert all(s.link == g.link for s in fit.spheres)
        assert np.max(outside(g.vertices, fit.spheres)) <= 1e-9, g.source
        assert np.max(outside(face_samples(g, per_face, rng), fit.spheres)) <= 1e-9, g.source
    assert total <= most


def test_a_smaller_tolerance_gives_more_spheres_and_less_excess(panda_arm) -> None:
    g = next(g for g in panda_arm.geometry if g.source == "panda_link3")
    coarse, fine = fit_spheres(g, 0.02), fit_spheres(g, 0.003, max_spheres=16)
    assert len(fine.spheres) > len(coarse.spheres)
    assert fine.excess <= 0.003 < coarse.excess


def _true_surface(shape: coal.CollisionGeometry, n: int, rng: np.random.Generator) -> np.ndarray:
    """Random points on the exact surface of a cylinder, sphere or capsule (along z)."""
    r = shape.radius
    h = getattr(shape, "halfLength", 0.0)
    a = rng.uniform(0, 2 * np.pi, n)
    side = np.column_stack([r * np.cos(a), r * np.sin(a), rng.uniform(-h, h, n)])
    d = rng.normal(size=(n, 3))
    ball = r * d / np.linalg.norm(d, axis=1, keepdims=True)
    if isinstance(shape, coal.Cylinder):
        rr = r * np.sqrt(rng.random(n))
        caps = np.column_stack([rr * np.cos(a), rr * np.sin(a), np.sign(ball[:, 2]) * h])
        return np.vstack([side, caps])
    ball[:, 2] += np.sign(ball[:, 2]) * h  # sphere (h = 0) or the capsule's two half balls
    return np.vstack([side, ball]) if h else ball


@pytest.mark.parametrize(
    "shape", [coal.Cylinder(0.05, 0.4), coal.Sphere(0.07), coal.Capsule(0.04, 0.3)]
)
def test_spheres_cover_the_exact_surface_of_primitives(shape: coal.CollisionGeometry) -> None:
    s = surface(shape)
    fit = fit_spheres(LinkGeometry("link1", s.vertices, s.triangles, "l1"))
    pts = _true_surface(shape, 4000, np.random.default_rng(2))
    assert np.max(outside(pts, fit.spheres)) <= 1e-9


def test_fit_rejects_bad_options(panda_arm) -> None:
    g = panda_arm.geometry[0]
    with pytest.raises(InputError, match="tolerance"):
        fit_spheres(g, -0.01)
    with pytest.raises(InputError, match="max_spheres"):
        fit_spheres(g, 0.01, max_spheres=0)


def test_two_parts_with_a_gap_get_no_sphere_in_the_gap() -> None:
    box = surface(coal.Box(0.1, 0.1, 0.1))
    far = box.vertices + np.array([1.0, 0.0, 0.0])
    g = LinkGeometry(
        "link1", np.vstack([box.vertices, far]), np.vstack([box.triangles, box.triangles + 8]), "l1"
    )
    fit = fit_spheres(g, 0.001, max_spheres=4)
    assert np.max(outside(g.vertices, fit.spheres)) <= 1e-9
    centres = np.array([s.centre for s in fit.spheres])
    assert np.all((centres[:, 0] < 0.06) | (centres[:, 0] > 0.94))  # none in the gap
