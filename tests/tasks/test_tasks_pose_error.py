"""Tests of cnmpc.tasks.pose_error: the residual-based pose error."""

from __future__ import annotations

import itertools

import casadi as cs
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from cnmpc.tasks.pose_error import (
    N_RESIDUAL,
    orientation_error_angle,
    pose_residual,
    residual_weights,
)


def _random_rotations(n: int, seed: int) -> np.ndarray:
    return Rotation.random(n, random_state=seed).as_matrix()


def _eo2(R: np.ndarray, R_d: np.ndarray) -> float:
    """‖e_o‖² from the library residual (orientation part only)."""
    r = pose_residual(np.zeros(3), R, np.zeros(3), R_d)
    return float(np.sum(r[3:] ** 2))


def _classic_error(R: np.ndarray, R_d: np.ndarray) -> np.ndarray:
    """The classic ½(n×n_d + s×s_d + a×a_d) orientation error (Siciliano, Luh/Walker/Paul)."""
    return 0.5 * sum(np.cross(R[:, i], R_d[:, i]) for i in range(3))


def _rot_about(axis: np.ndarray, angle: float) -> np.ndarray:
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    return Rotation.from_rotvec(angle * axis).as_matrix()


def test_residual_shape_and_position_part():
    rng = np.random.default_rng(0)
    p, p_d = rng.normal(size=3), rng.normal(size=3)
    R, R_d = _random_rotations(2, seed=1)
    r = pose_residual(p, R, p_d, R_d)
    assert r.shape == (N_RESIDUAL,) == (12,)
    np.testing.assert_allclose(r[:3], p_d - p, atol=1e-15)
    # Orientation part is vec_col(R_d − R)/√2: column 0 first.
    expected = np.concatenate([(R_d - R)[:, i] for i in range(3)]) / np.sqrt(2.0)
    np.testing.assert_allclose(r[3:], expected, atol=1e-15)


def test_residual_zero_iff_rotations_equal():
    rots = _random_rotations(50, seed=2)
    rng = np.random.default_rng(3)
    for R in rots:
        p = rng.normal(size=3)
        np.testing.assert_allclose(pose_residual(p, R, p.copy(), R.copy()), 0.0, atol=1e-15)
    # Every other pair: the residual is non-zero, and its norm matches the angle.
    for R, R_d in itertools.pairwise(rots):
        theta = Rotation.from_matrix(R_d.T @ R).magnitude()
        assert theta > 1e-6
        assert np.linalg.norm(pose_residual(np.zeros(3), R, np.zeros(3), R_d)) > 0.0


def test_norm_is_two_minus_two_cos_theta():
    R_all = _random_rotations(100, seed=4)
    Rd_all = _random_rotations(100, seed=5)
    for R, R_d in zip(R_all, Rd_all, strict=True):
        # Independent angle: scipy's rotation vector of the relative rotation.
        theta = Rotation.from_matrix(R_d.T @ R).magnitude()
        assert abs(orientation_error_angle(R, R_d) - theta) < 1e-6
        assert abs(_eo2(R, R_d) - (2.0 - 2.0 * np.cos(theta))) < 1e-12


def test_monotone_in_angle():
    rng = np.random.default_rng(6)
    R_d = _random_rotations(1, seed=7)[0]
    for _ in range(5):
        axis = rng.normal(size=3)
        angles = np.linspace(0.0, np.pi, 200)
        vals = np.array([_eo2(R_d @ _rot_about(axis, a), R_d) for a in angles])
        assert vals[0] < 1e-28
        assert np.all(np.diff(vals) > 0)
        np.testing.assert_allclose(vals, 2 - 2 * np.cos(angles), atol=1e-12)


def test_maximal_at_half_turn_while_classic_error_vanishes():
    rng = np.random.default_rng(8)
    for R_d in _random_rotations(10, seed=9):
        axis = rng.normal(size=3)
        R = R_d @ _rot_about(axis, np.pi)
        assert abs(orientation_error_angle(R, R_d) - np.pi) < 1e-6
        # Maximum 4 of 2 − 2 cos θ over all rotations, reached at θ = π.
        assert abs(_eo2(R, R_d) - 4.0) < 1e-12
        # The classic cross-product error is blind at θ = π ...
        np.testing.assert_allclose(_classic_error(R, R_d), 0.0, atol=1e-12)
        # ... though not at, e.g., θ = π/2, where it is sin θ · axis (norm 1).
        R90 = R_d @ _rot_about(axis, np.pi / 2)
        assert abs(np.linalg.norm(_classic_error(R90, R_d)) - 1.0) < 1e-12
    # And random rotations never exceed the half-turn value.
    pairs = zip(_random_rotations(200, seed=10), _random_rotations(200, seed=11), strict=True)
    for R, R_d in pairs:
        assert _eo2(R, R_d) <= 4.0 + 1e-12


def test_unique_minimum_cost_positive_away_from_target():
    R_d = _random_rotations(1, seed=12)[0]
    for R in _random_rotations(200, seed=13):
        theta = Rotation.from_matrix(R_d.T @ R).magnitude()
        cost = _eo2(R, R_d)
        assert cost > 0.0
        # A strictly positive lower bound in terms of the angle (2 − 2cos θ ≥ 4θ²/π²).
        assert cost >= 4 * theta**2 / np.pi**2 - 1e-12


def test_small_angle_approximation():
    rng = np.random.default_rng(14)
    R_d = _random_rotations(1, seed=15)[0]
    for theta in (1e-1, 1e-2, 1e-3, 1e-4):
        R = R_d @ _rot_about(rng.normal(size=3), theta)
        eo2 = _eo2(R, R_d)
        # 2 − 2 cos θ = θ² − θ⁴/12 + …
        assert abs(eo2 - theta**2) <= theta**4 / 12 * 1.01 + 1e-15
        assert abs(eo2 / theta**2 - 1) < max(theta**2, 1e-8)


def test_residual_weights_layout():
    Qe = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    w = residual_weights(Qe)
    np.testing.assert_array_equal(w, [1, 2, 3, 4, 4, 4, 5, 5, 5, 6, 6, 6])
    assert w.shape == (N_RESIDUAL,)
    # The weighted cost equals Σ w_p e_p² + Σ_i w_i ‖(R_d − R) e_i‖² / 2 (column i).
    rng = np.random.default_rng(16)
    R, R_d = _random_rotations(2, seed=17)
    p, p_d = rng.normal(size=3), rng.normal(size=3)
    r = pose_residual(p, R, p_d, R_d)
    ref = np.sum(Qe[:3] * (p_d - p) ** 2) + sum(
        Qe[3 + i] * np.sum((R_d - R)[:, i] ** 2) / 2 for i in range(3)
    )
    assert abs(np.sum(w * r**2) - ref) < 1e-12


def test_symbolic_and_numeric_residual_agree():
    p, p_d = cs.SX.sym("p", 3), cs.SX.sym("pd", 3)
    R, R_d = cs.SX.sym("R", 3, 3), cs.SX.sym("Rd", 3, 3)
    f = cs.Function("res", [p, R, p_d, R_d], [pose_residual(p, R, p_d, R_d)])
    rng = np.random.default_rng(18)
    pairs = zip(_random_rotations(20, seed=19), _random_rotations(20, seed=20), strict=True)
    for R_n, Rd_n in pairs:
        p_n, pd_n = rng.normal(size=3), rng.normal(size=3)
        sym = np.array(f(p_n, R_n, pd_n, Rd_n)).ravel()
        num = pose_residual(p_n, R_n, pd_n, Rd_n)
        np.testing.assert_allclose(sym, num, atol=1e-14)
    # Mixed: symbolic pose, numeric (DM) reference, as in the OCP.
    g = cs.Function("res2", [p, R], [pose_residual(p, R, cs.DM.zeros(3, 1), cs.DM.eye(3))])
    R_n = _random_rotations(1, seed=21)[0]
    ref = pose_residual(np.ones(3), R_n, np.zeros(3), np.eye(3))
    np.testing.assert_allclose(np.array(g(np.ones(3), R_n)).ravel(), ref, atol=1e-14)


_unit = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)
_quat = st.tuples(_unit, _unit, _unit, _unit).filter(lambda q: np.linalg.norm(q) > 1e-3)


@settings(max_examples=200, deadline=None)
@given(q1=_quat, q2=_quat)
def test_property_random_quaternions(q1, q2):
    R = Rotation.from_quat(np.array(q1)).as_matrix()
    R_d = Rotation.from_quat(np.array(q2)).as_matrix()
    # Relative angle from the quaternions: θ = 2 arccos |⟨q1, q2⟩| (unit quaternions).
    u1, u2 = np.array(q1) / np.linalg.norm(q1), np.array(q2) / np.linalg.norm(q2)
    theta = 2 * np.arccos(np.clip(abs(u1 @ u2), 0.0, 1.0))
    eo2 = _eo2(R, R_d)
    assert abs(eo2 - (2 - 2 * np.cos(theta))) < 1e-9
    assert 0.0 <= eo2 <= 4.0 + 1e-12
    # Symmetric in R, R_d.
    assert abs(eo2 - _eo2(R_d, R)) < 1e-12
    # Invariant under a common rotation: ‖(G R_d − G R)‖ = ‖R_d − R‖.
    G = Rotation.from_quat(np.array(q1[::-1]) + np.array([0, 0, 0, 2.0])).as_matrix()
    assert abs(_eo2(G @ R, G @ R_d) - eo2) < 1e-9
