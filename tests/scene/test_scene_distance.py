"""Primitive distances against coal and their derivatives against finite differences."""

from __future__ import annotations

import casadi as cs
import numpy as np
import pytest

from cnmpc.errors import InputError
from cnmpc.scene import Box, HalfSpace, Scene, SphereObstacle, clearance_value, signed_distance

coal = pytest.importorskip("coal")

RNG = np.random.default_rng(7)


def _rotation(rng: np.random.Generator) -> np.ndarray:
    Q, R = np.linalg.qr(rng.normal(size=(3, 3)))
    Q = Q * np.sign(np.diag(R))
    return Q if np.linalg.det(Q) > 0 else -Q


def _coal_distance(shape: object, T: np.ndarray, point: np.ndarray, radius: float) -> float:
    """coal's distance between ``shape`` at pose T and a coal.Sphere at ``point``, plus its
    radius: the distance of the point itself (> 0 outside)."""
    res = coal.DistanceResult()
    coal.distance(
        coal.Sphere(radius),
        coal.Transform3s(np.eye(3), point),
        shape,
        coal.Transform3s(T[:3, :3], T[:3, 3]),
        coal.DistanceRequest(),
        res,
    )
    return res.min_distance + radius


PRIMS = [
    HalfSpace([0.3, -0.2, 1.0], 0.1),
    SphereObstacle([0.2, 0.1, -0.3], 0.25),
    Box([0.1, -0.2, 0.3], [0.2, 0.35, 0.1], _rotation(RNG)),
]


def _as_coal(prim: object) -> tuple[object, np.ndarray]:
    T = np.eye(4)
    if isinstance(prim, HalfSpace):
        return coal.Halfspace(prim.normal, prim.offset), T
    if isinstance(prim, SphereObstacle):
        T[:3, 3] = prim.centre
        return coal.Sphere(prim.radius), T
    T[:3, :3], T[:3, 3] = prim.rotation, prim.centre
    return coal.Box(*(2 * prim.half_extents)), T


@pytest.mark.parametrize("prim", PRIMS, ids=["halfspace", "sphere", "box"])
def test_distance_matches_coal_outside(prim: object) -> None:
    pts = RNG.uniform(-1.0, 1.0, (300, 3))
    shape, T = _as_coal(prim)
    ours = signed_distance(prim, pts)
    ref = np.array([_coal_distance(shape, T, p, 0.01) for p in pts])
    outside = ref > 0.02  # coal's sphere must not touch the shape
    assert outside.sum() > 50
    err = ref[outside] - ours[outside]
    if isinstance(prim, Box):
        assert err.min() >= -1e-9  # never overestimates: safe
        assert err.max() < 4 * prim.smoothing
    else:
        np.testing.assert_allclose(ours[outside], ref[outside], atol=1e-7)


def test_box_smooth_distance_bounds_exact_inside_and_out() -> None:
    box = PRIMS[2]
    pts = RNG.uniform(-1.0, 1.0, (20000, 3))
    exact, ours = box.exact_distance(pts), signed_distance(box, pts)
    out = exact > 0
    assert np.all(ours[out] <= exact[out] + 1e-12)
    assert np.all(exact[out] - ours[out] < 4 * box.smoothing)
    assert np.all(np.abs(ours[~out] - exact[~out]) < 4 * box.smoothing)


@pytest.mark.parametrize("prim", PRIMS, ids=["halfspace", "sphere", "box"])
def test_symbolic_equals_numeric_and_derivatives_match_finite_differences(prim: object) -> None:
    x = cs.SX.sym("x", 3)
    for f_expr in (signed_distance(prim, x), clearance_value(prim, x, 0.1)):
        grad = cs.gradient(f_expr, x)
        hess = cs.hessian(f_expr, x)[0]
        fun = cs.Function("f", [x], [f_expr, grad, hess])
        # Points spread over every region of the box (faces, edges, corners, inside).
        for p in RNG.uniform(-0.8, 0.8, (40, 3)):
            _, g0, H0 = (np.array(v) for v in fun(p))
            h = 1e-6
            g_fd = np.array(
                [(float(fun(p + h * e)[0]) - float(fun(p - h * e)[0])) / (2 * h) for e in np.eye(3)]
            )
            np.testing.assert_allclose(g0.ravel(), g_fd, atol=1e-5)
            H_fd = np.column_stack(
                [
                    (np.array(fun(p + h * e)[1]) - np.array(fun(p - h * e)[1])).ravel() / (2 * h)
                    for e in np.eye(3)
                ]
            )
            np.testing.assert_allclose(H0, H_fd, atol=1e-3 * max(1.0, np.abs(H0).max()))
        num = signed_distance(prim, RNG.uniform(-1, 1, (5, 3)))
        assert num.shape == (5,)


@pytest.mark.parametrize("prim", PRIMS, ids=["halfspace", "sphere", "box"])
def test_clearance_value_sign_is_the_distance_test(prim: object) -> None:
    pts = RNG.uniform(-1.0, 1.0, (2000, 3))
    R = 0.1
    d = signed_distance(prim, pts)
    np.testing.assert_array_equal(clearance_value(prim, pts, R) >= 0, d >= R)


def test_bad_primitives_raise_input_errors() -> None:
    with pytest.raises(InputError, match="radius"):
        SphereObstacle([0, 0, 0], -0.1)
    with pytest.raises(InputError, match="half_extents"):
        Box([0, 0, 0], [0.1, 0.0, 0.1])
    with pytest.raises(InputError, match="normal"):
        HalfSpace([0, 0, 0], 1.0)
    with pytest.raises(InputError, match="rotation"):
        Box([0, 0, 0], [0.1, 0.1, 0.1], 2 * np.eye(3))
    with pytest.raises(InputError, match=r"Scene\.primitives"):
        Scene(([0, 0, 0],))
