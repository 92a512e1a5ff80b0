"""Tests of cnmpc.ocp.barrier: c/s continued C² below s0."""

from __future__ import annotations

import casadi as cs
import numpy as np
import pytest

from cnmpc.ocp.barrier import barrier, barrier_residual

CASES = [(0.1, 0.002), (1.0, 0.018), (0.5, 1.0)]  # (c, s0): arm and platform points, and unit


def _funs(c: float, s0: float) -> tuple[cs.Function, cs.Function]:
    s = cs.SX.sym("s")
    b = barrier(s, c, s0)
    d1 = cs.jacobian(b, s)
    d2 = cs.jacobian(d1, s)
    return cs.Function("b", [s], [b, d1, d2]), cs.Function("r", [s], [barrier_residual(s, c, s0)])


def _ev(f: cs.Function, s: float) -> np.ndarray:
    return np.array([float(o) for o in f(s)])


@pytest.mark.parametrize(("c", "s0"), CASES)
def test_equals_c_over_s_above_s0(c, s0):
    f, _ = _funs(c, s0)
    for s in s0 * np.array([1.0 + 1e-9, 1.5, 3.0, 10.0, 1e3, 1e6]):
        val, d1, d2 = _ev(f, s)
        np.testing.assert_allclose(val, c / s, rtol=1e-13)
        np.testing.assert_allclose(d1, -c / s**2, rtol=1e-12)
        np.testing.assert_allclose(d2, 2 * c / s**3, rtol=1e-12)


@pytest.mark.parametrize(("c", "s0"), CASES)
def test_derivatives_exactly_at_s0(c, s0):
    f, _ = _funs(c, s0)
    val, d1, d2 = _ev(f, s0)
    np.testing.assert_allclose(val, c / s0, rtol=1e-13)
    # Both branches have slope −c/s0² and curvature 2c/s0³ there.
    np.testing.assert_allclose(d1, -c / s0**2, rtol=1e-12)
    np.testing.assert_allclose(d2, 2 * c / s0**3, rtol=1e-12)


@pytest.mark.parametrize(("c", "s0"), CASES)
def test_c2_at_s0(c, s0):
    f, _ = _funs(c, s0)
    h = 1e-7 * s0
    left, right = _ev(f, s0 - h), _ev(f, s0 + h)
    exact = np.array([c / s0, -c / s0**2, 2 * c / s0**3])
    third = 6 * c / s0**4  # |d³/ds³ c/s| at s0, bounds the change of the 2nd derivative
    for order in range(3):
        scale = abs(exact[min(order + 1, 2)]) if order < 2 else third
        assert abs(left[order] - right[order]) <= 3 * h * scale
        np.testing.assert_allclose(left[order], exact[order], rtol=1e-5)
        np.testing.assert_allclose(right[order], exact[order], rtol=1e-5)
    # The 3rd derivative jumps (Taylor branch: 0), which is what C² allows.
    s = cs.SX.sym("s")
    d3 = cs.Function("d3", [s], [cs.jacobian(cs.jacobian(cs.jacobian(barrier(s, c, s0), s), s), s)])
    assert abs(float(d3(s0 - h))) < 1e-9 * third
    np.testing.assert_allclose(float(d3(s0 + h)), -6 * c / (s0 + h) ** 4, rtol=1e-9)


@pytest.mark.parametrize(("c", "s0"), CASES)
def test_below_s0_is_the_taylor_polynomial(c, s0):
    f, _ = _funs(c, s0)
    for s in (s0 / 2, 0.0, -s0, -10.0):
        ds = s - s0
        np.testing.assert_allclose(
            _ev(f, s)[0], c / s0 - c / s0**2 * ds + c / s0**3 * ds**2, rtol=1e-13
        )


@pytest.mark.parametrize(("c", "s0"), CASES)
def test_positive_and_decreasing_everywhere(c, s0):
    f, _ = _funs(c, s0)
    d_min2 = 0.36  # e.g. d_min = 0.6 m: s = d² − d_min² ≥ −d_min²; go well beyond that too
    grid = np.concatenate(
        [
            -np.logspace(3, -6, 200),
            [0.0, -d_min2, -2 * d_min2],
            np.linspace(-d_min2, 2 * s0, 300),
            s0 + np.logspace(-8, 4, 200),
        ]
    )
    grid = np.unique(grid)
    vals = np.array([_ev(f, s) for s in grid])
    assert np.all(np.isfinite(vals))
    assert np.all(vals[:, 0] > 0)
    assert np.all(vals[:, 1] < 0)
    assert np.all(np.diff(vals[:, 0]) < 0)
    # Independent check of the slope sign: finite differences of the value.
    h = 1e-6
    for s in (-5.0, -d_min2, 0.0, s0 / 3):
        fd = (_ev(f, s + h)[0] - _ev(f, s - h)[0]) / (2 * h)
        assert fd < 0
        np.testing.assert_allclose(fd, _ev(f, s)[1], rtol=1e-6)


@pytest.mark.parametrize(("c", "s0"), CASES)
def test_residual_squared_is_barrier(c, s0):
    f, r = _funs(c, s0)
    s = cs.SX.sym("s")
    dr = cs.Function("dr", [s], [cs.jacobian(barrier_residual(s, c, s0), s)])
    for si in np.concatenate([np.linspace(-1.0, 3 * s0, 41), [s0, 1e3]]):
        res = float(r(si))
        assert res > 0
        np.testing.assert_allclose(res**2, _ev(f, si)[0], rtol=1e-13)
        # The residual is differentiable everywhere (the barrier never reaches 0).
        assert np.isfinite(float(dr(si)))
