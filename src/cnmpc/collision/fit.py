"""Spheres that cover a link's collision surface: slices along its principal axis.

The method, for one link's triangle surface (:class:`~cnmpc.collision.geometry.LinkGeometry`):

1. The principal axis ``e₁`` of the vertices (PCA) and the coordinate ``t = (v − μ)·e₁``.
2. The surface is cut into slices ``a ≤ t ≤ b`` by planes normal to ``e₁``. The piece of a
   triangle inside a slice is a convex polygon whose corners are the triangle's vertices inside
   the slice and the points where its edges cross the planes ``t = a`` and ``t = b``. These
   *slice points* are computed exactly.
3. Each slice gets one sphere: its centre near that of the smallest ball holding the slice
   points (Bădoiu–Clarkson iterations from the middle of their bounding box), its radius the
   largest distance from there to a slice point. A ball is convex, so it holds
   the convex hull of the slice points, which holds every polygon of the slice and the solid
   they bound: **the spheres cover every point of the geometry, by construction**.
4. The *excess* of a sphere is ``R − ρ``, with ``ρ`` the radius of the cylinder along ``e₁``
   through the same centre that holds the slice points: how much the sphere is larger than
   the slice's cross-section needs, because the slice has a length. It falls to 0 as
   slices get thinner. Starting from one slice, the slice with the largest excess is halved
   until every excess is at most ``tolerance`` [m] or there are ``max_spheres``.

The excess does not bound how far spheres reach beyond a flat or square geometry (a sphere
around a box sticks out at the faces whatever its size); it bounds what slicing adds.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from cnmpc._validate import positive, positive_int
from cnmpc.collision.geometry import LinkGeometry
from cnmpc.collision.sphere import CollisionSphere

#: Default excess tolerance [m] and sphere budget per link.
TOLERANCE = 0.01
MAX_SPHERES = 8


class LinkFit(NamedTuple):
    """The spheres of one link's geometry.

    Attributes:
        spheres: the spheres, in the link frame of ``LinkGeometry.link``.
        excess: the largest sphere excess ``R − ρ`` [m] (module doc).
    """

    spheres: tuple[CollisionSphere, ...]
    excess: float


class _Slice(NamedTuple):
    a: float
    b: float
    centre: np.ndarray  # in principal-axes coordinates
    radius: float
    excess: float
    empty: bool = False  # no geometry in this slice (a gap between parts): no sphere


def fit_spheres(
    geometry: LinkGeometry, tolerance: float = TOLERANCE, max_spheres: int = MAX_SPHERES
) -> LinkFit:
    """Spheres covering ``geometry`` (module doc).

    Args:
        geometry: one link's surface.
        tolerance: the largest allowed sphere excess [m] (> 0).
        max_spheres: the most spheres (≥ 1); the tolerance may be missed at this count.
    """
    tol = positive("tolerance", tolerance)
    max_spheres = positive_int("max_spheres", max_spheres)
    V = np.asarray(geometry.vertices, dtype=float)
    if len(V) == 0:
        return LinkFit((), 0.0)
    mu = V.mean(axis=0)
    axes = _principal_axes(V - mu)
    P = (V - mu) @ axes  # principal coordinates; column 0 is t
    edges = _edges(geometry.triangles)
    slices = [_slice(P, edges, float(P[:, 0].min()), float(P[:, 0].max()))]
    while len(slices) < max_spheres:
        worst = max(range(len(slices)), key=lambda i: slices[i].excess)
        s = slices[worst]
        if s.excess <= tol or s.b - s.a <= 1e-9:
            break
        mid = 0.5 * (s.a + s.b)
        slices[worst : worst + 1] = [_slice(P, edges, s.a, mid), _slice(P, edges, mid, s.b)]
    spheres = tuple(
        CollisionSphere(geometry.link, mu + axes @ s.centre, s.radius)
        for s in slices
        if not s.empty
    )
    return LinkFit(spheres, max(s.excess for s in slices))


def slice_points(P: np.ndarray, edges: np.ndarray, a: float, b: float) -> np.ndarray:
    """Corners of the surface pieces in the slice ``a ≤ P[:, 0] ≤ b``: vertices inside it and
    edge crossings of its two planes (module doc), (m, 3) in the coordinates of ``P``."""
    t = P[:, 0]
    pts = [P[(t >= a) & (t <= b)]]
    for plane in (a, b):
        i, j = edges[:, 0], edges[:, 1]
        cross = (t[i] - plane) * (t[j] - plane) < 0
        i, j = i[cross], j[cross]
        w = ((plane - t[i]) / (t[j] - t[i]))[:, None]
        hit = P[i] + w * (P[j] - P[i])
        hit[:, 0] = plane  # exactly on the plane, whatever the rounding
        pts.append(hit)
    return np.vstack(pts)


def _slice(P: np.ndarray, edges: np.ndarray, a: float, b: float) -> _Slice:
    pts = slice_points(P, edges, a, b)
    if len(pts) == 0:
        return _Slice(a, b, np.array([0.5 * (a + b), 0.0, 0.0]), 0.0, 0.0, empty=True)
    centre = _small_ball_centre(_hull_points(pts), 0.5 * (pts.min(axis=0) + pts.max(axis=0)))
    d = pts - centre  # the radius from every slice point: the cover holds whatever the centre
    radius = float(np.sqrt(np.max(np.sum(d**2, axis=1))))
    rho = float(np.sqrt(np.max(np.sum(d[:, 1:] ** 2, axis=1))))
    return _Slice(a, b, centre, radius, radius - rho)


def _hull_points(pts: np.ndarray) -> np.ndarray:
    """The convex hull's vertices of ``pts`` (all of them if the hull is flat)."""
    try:
        return pts[ConvexHull(pts).vertices]
    except (QhullError, ValueError):
        return pts


def _small_ball_centre(pts: np.ndarray, start: np.ndarray, iterations: int = 120) -> np.ndarray:
    """A centre near that of the smallest ball holding ``pts``: Bădoiu–Clarkson steps towards
    the farthest point (step 1/(k+2)) from ``start``, keeping the best centre seen."""
    c, best = start.copy(), start.copy()
    best_r2 = float(np.max(np.sum((pts - start) ** 2, axis=1)))
    for k in range(iterations):
        d2 = np.sum((pts - c) ** 2, axis=1)
        far = int(np.argmax(d2))
        if d2[far] < best_r2:
            best_r2, best = float(d2[far]), c.copy()
        c = c + (pts[far] - c) / (k + 2)
    return best


def _principal_axes(X: np.ndarray) -> np.ndarray:
    """3×3 rotation whose columns are the principal axes of the rows of ``X``, largest first."""
    if len(X) < 2:
        return np.eye(3)
    _, vecs = np.linalg.eigh(X.T @ X)  # ascending eigenvalues
    axes = vecs[:, ::-1].copy()
    if np.linalg.det(axes) < 0:
        axes[:, 2] *= -1
    return axes


def _edges(triangles: np.ndarray) -> np.ndarray:
    """The unique edges (k, 2) of a triangle list."""
    T = np.asarray(triangles, dtype=int).reshape(-1, 3)
    e = np.vstack([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]])
    return np.unique(np.sort(e, axis=1), axis=0)
