"""Tests of cnmpc.tasks.spline: PoseSpline, numeric (SciPy) and symbolic (CasADi SX)."""

from __future__ import annotations

import casadi as cs
import numpy as np
import pytest
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation

from cnmpc.errors import InputError
from cnmpc.tasks.spline import PoseSpline, matrices_to_quats, quat_to_matrix

EPS = 1e-7


def _data(m: int, seed: int):
    rng = np.random.default_rng(seed)
    knots = np.cumsum(rng.uniform(0.3, 1.5, size=m)) - 0.5
    P = rng.normal(size=(m, 3))
    # Rotations that stay well below 180° apart from one knot to the next.
    rv = np.cumsum(rng.normal(scale=0.4, size=(m, 3)), axis=0)
    R = Rotation.from_rotvec(rv).as_matrix()
    return knots, P, R


def _sym_functions(spline: PoseSpline):
    """Value, 1st, 2nd and 3rd derivatives of the SX position and (flattened) rotation."""
    s = cs.SX.sym("s")
    p, R = spline.pose_sym(s)
    r = cs.reshape(R, 9, 1)
    outs = []
    for expr in (p, r):
        d1 = cs.jacobian(expr, s)
        d2 = cs.jacobian(d1, s)
        d3 = cs.jacobian(d2, s)
        outs.append(cs.Function("f", [s], [expr, d1, d2, d3]))
    return outs


def _eval(f: cs.Function, s: float) -> list[np.ndarray]:
    return [np.array(o).ravel() for o in f(s)]


@pytest.mark.parametrize("m", [2, 3, 4, 7])
def test_fit_interpolates_knots_exactly(m):
    knots, P, R = _data(m, seed=m)
    spline = PoseSpline.fit(knots, P, R)
    fp, fr = _sym_functions(spline)
    for i, s in enumerate(knots):
        p_num, R_num = spline.pose(s)
        np.testing.assert_allclose(p_num, P[i], atol=1e-12)
        np.testing.assert_allclose(R_num, R[i], atol=1e-12)
        np.testing.assert_allclose(_eval(fp, s)[0], P[i], atol=1e-12)
        np.testing.assert_allclose(_eval(fr, s)[0].reshape(3, 3, order="F"), R[i], atol=1e-12)


@pytest.mark.parametrize("m", [2, 3, 5, 9])
def test_numeric_pose_is_scipys_bit_for_bit(m):
    """pose() evaluates both splines' pieces itself: the same bits as SciPy's CubicSpline
    calls, at random parameters, at every knot and at both ends."""
    knots, P, R = _data(m, seed=20 + m)
    spline = PoseSpline.fit(knots, P, R)
    rng = np.random.default_rng(m)
    for s in [*rng.uniform(knots[0], knots[-1], size=50), *knots]:
        p, Rm = spline.pose(s)
        np.testing.assert_array_equal(p, spline.position(s))
        np.testing.assert_array_equal(Rm, quat_to_matrix(spline.orientation(s)))


@pytest.mark.parametrize("m", [2, 3, 5, 9])
def test_many_poses_at_once_are_each_poses_bits(m):
    """poses() at once: the bits of pose() at each parameter, knots and both sides of the
    range (clamped) included."""
    knots, P, R = _data(m, seed=40 + m)
    spline = PoseSpline.fit(knots, P, R)
    s = np.concatenate([np.random.default_rng(m).uniform(knots[0] - 1, knots[-1] + 1, 60), knots])
    positions, rotations = spline.poses(s)
    assert positions.shape == (len(s), 3) and rotations.shape == (len(s), 3, 3)
    for si, p, Rm in zip(s, positions, rotations, strict=True):
        p1, R1 = spline.pose(si)
        np.testing.assert_array_equal(p, p1)
        np.testing.assert_array_equal(Rm, R1)


@pytest.mark.parametrize("m", [2, 3, 5, 9])
def test_symbolic_equals_numeric_at_random_s(m):
    knots, P, R = _data(m, seed=10 + m)
    spline = PoseSpline.fit(knots, P, R)
    s = cs.SX.sym("s")
    f = cs.Function("pose", [s], list(spline.pose_sym(s)))
    rng = np.random.default_rng(m)
    for si in rng.uniform(knots[0], knots[-1], size=50):
        p_sym, R_sym = (np.array(o) for o in f(si))
        p_num, R_num = spline.pose(si)
        np.testing.assert_allclose(p_sym.ravel(), p_num, atol=1e-10)
        np.testing.assert_allclose(R_sym, R_num, atol=1e-10)
        # Independent reference: a fresh SciPy spline with the same boundary conditions.
        bc = "not-a-knot" if m > 3 else "natural"
        np.testing.assert_allclose(p_num, CubicSpline(knots, P, bc_type=bc)(si), atol=1e-12)


def test_numeric_pose_is_clamped_outside_range():
    knots, P, R = _data(5, seed=3)
    spline = PoseSpline.fit(knots, P, R)
    for s, i in ((knots[0] - 2.0, 0), (knots[-1] + 3.0, -1)):
        p, Rm = spline.pose(s)
        np.testing.assert_allclose(p, P[i], atol=1e-12)
        np.testing.assert_allclose(Rm, R[i], atol=1e-12)


def test_c2_continuity_at_knots_third_derivative_jumps():
    m = 7
    knots, P, R = _data(m, seed=21)
    spline = PoseSpline.fit(knots, P, R)
    fp, fr = _sym_functions(spline)
    d3 = spline.position.derivative(3)
    jumps = 0
    for b in knots[1:-1]:
        for f in (fp, fr):
            left, right = _eval(f, b - EPS), _eval(f, b + EPS)
            # Value, 1st, 2nd derivative: continuous (differences O(EPS) times the next one).
            for order in range(3):
                scale = 1.0 + np.max(np.abs(left[order + 1])) + np.max(np.abs(right[order + 1]))
                np.testing.assert_allclose(left[order], right[order], atol=4 * EPS * scale)
        # The symbolic 3rd derivative matches SciPy's piecewise constant one on either side ...
        left, right = _eval(fp, b - EPS), _eval(fp, b + EPS)
        np.testing.assert_allclose(left[3], d3(b - 1e-4), rtol=1e-8, atol=1e-8)
        np.testing.assert_allclose(right[3], d3(b + 1e-4), rtol=1e-8, atol=1e-8)
        # ... and the 1st/2nd ones match SciPy's too.
        for order in (1, 2):
            ref = spline.position.derivative(order)(b)
            np.testing.assert_allclose(left[order], ref, rtol=1e-6, atol=1e-6)
        if np.max(np.abs(left[3] - right[3])) > 1e-6:
            jumps += 1
    # not-a-knot: no jump at the 2nd and 2nd-to-last knots, generically one at the others.
    assert jumps == m - 4


def test_rotation_is_proper_everywhere():
    knots, P, R = _data(8, seed=31)
    spline = PoseSpline.fit(knots, P, R)
    s = cs.SX.sym("s")
    f = cs.Function("R", [s], [spline.pose_sym(s)[1]])
    for si in np.linspace(knots[0], knots[-1], 400):
        for Rm in (np.array(f(si)), spline.pose(si)[1]):
            np.testing.assert_allclose(Rm.T @ Rm, np.eye(3), atol=1e-12)
            assert abs(np.linalg.det(Rm) - 1.0) < 1e-12


def test_quat_to_matrix_matches_scipy_and_ignores_scale():
    rng = np.random.default_rng(41)
    for q in rng.normal(size=(20, 4)):
        ref = Rotation.from_quat(q[[1, 2, 3, 0]]).as_matrix()
        np.testing.assert_allclose(quat_to_matrix(q), ref, atol=1e-12)
        np.testing.assert_allclose(quat_to_matrix(-3.0 * q), ref, atol=1e-12)


def test_quaternion_sign_alignment_short_way():
    # 30° steps about a fixed axis through a full turn: scipy's quaternions flip sign on the way
    # (the rotation angle passes 180°), the spline must still take 30° per step.
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    step = np.deg2rad(30.0)
    angles = step * np.arange(12)
    R = Rotation.from_rotvec(angles[:, None] * axis).as_matrix()
    raw = Rotation.from_matrix(R).as_quat()
    assert np.any(np.sum(raw[1:] * raw[:-1], axis=1) < 0), "test data should contain a sign flip"
    quats = matrices_to_quats(R)
    assert np.all(np.sum(quats[1:] * quats[:-1], axis=1) > 0)
    knots = np.arange(12, dtype=float)
    spline = PoseSpline.fit(knots, np.zeros((12, 3)), R)
    for k in range(11):
        for frac in (0.25, 0.5, 0.75):
            Rm = spline.pose(k + frac)[1]
            # Angle from the knot before and after: a fraction of one step, never the long way.
            a0 = Rotation.from_matrix(R[k].T @ Rm).magnitude()
            a1 = Rotation.from_matrix(R[k + 1].T @ Rm).magnitude()
            assert a0 < step and a1 < step
            np.testing.assert_allclose(a0 + a1, step, rtol=0.05)
            # The rotation stays about the same axis.
            rv = Rotation.from_matrix(R[k].T @ Rm).as_rotvec()
            assert abs(abs(rv @ axis) - a0) < 0.02 * step


@pytest.mark.parametrize(
    "knots",
    [
        [0.0, 1.0, 1.0, 2.0],  # repeated
        [0.0, 2.0, 1.0, 3.0],  # not increasing
        [3.0, 2.0, 1.0, 0.0],  # decreasing
        [0.0],  # too few
        [[0.0, 1.0], [2.0, 3.0]],  # not 1-D
    ],
)
def test_bad_knots_raise(knots):
    m = int(np.size(knots))
    R = np.repeat(np.eye(3)[None], m, axis=0)
    with pytest.raises(InputError, match="knots"):
        PoseSpline.fit(np.asarray(knots), np.zeros((m, 3)), R)
