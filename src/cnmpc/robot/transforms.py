"""Homogeneous transforms, numeric (NumPy) and symbolic (CasADi SX), with one set of formulas.

Every function takes either floats/NumPy or CasADi SX and returns the same kind, so the numeric
and the symbolic kinematics cannot drift apart.
"""

from __future__ import annotations

import casadi as cs
import numpy as np

Matrix = np.ndarray | cs.SX


def _is_sym(*xs: object) -> bool:
    return any(isinstance(x, cs.SX | cs.MX) for x in xs)


def translation(p: np.ndarray) -> np.ndarray:
    """4×4 pure translation by the constant vector ``p`` [m]."""
    T = np.eye(4)
    T[:3, 3] = np.asarray(p, dtype=float)
    return T


def rot_x(a: float) -> np.ndarray:
    """4×4 rotation about x by the constant angle ``a`` [rad]."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def rot_z(a: float) -> np.ndarray:
    """4×4 rotation about z by the constant angle ``a`` [rad]."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def skew(a: np.ndarray) -> np.ndarray:
    """3×3 cross-product matrix of a constant vector."""
    return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0.0]])


def revolute(axis: np.ndarray, q: float | cs.SX) -> Matrix:
    """4×4 rotation by ``q`` [rad] about the constant unit ``axis`` (Rodrigues' formula)."""
    K = skew(axis)
    if _is_sym(q):
        R = cs.DM.eye(3) + cs.sin(q) * cs.DM(K) + (1 - cs.cos(q)) * cs.DM(K @ K)
        return cs.vertcat(cs.horzcat(R, cs.DM.zeros(3, 1)), cs.DM([[0, 0, 0, 1]]))
    T = np.eye(4)
    T[:3, :3] = np.eye(3) + np.sin(q) * K + (1 - np.cos(q)) * (K @ K)
    return T


def prismatic(axis: np.ndarray, q: float | cs.SX) -> Matrix:
    """4×4 translation by ``q`` [m] along the constant unit ``axis``."""
    if _is_sym(q):
        return cs.vertcat(cs.horzcat(cs.DM.eye(3), q * cs.DM(axis)), cs.DM([[0, 0, 0, 1]]))
    return translation(np.asarray(axis) * q)


def compose(A: Matrix, B: Matrix) -> Matrix:
    """A · B for 4×4 transforms of either kind."""
    if _is_sym(A, B):
        return cs.mtimes(A, B)
    return A @ B


_RTOL = 1e-5  # np.allclose's default relative tolerance, kept on the diagonal


def is_rotation(R: np.ndarray, tol: float = 1e-6) -> bool:
    """True when ``R`` is a proper rotation matrix to ``tol``.

    ``RᵀR = I`` is ``np.allclose(RᵀR, I, atol=tol)`` written out (``|a − b| ≤ atol +
    rtol·|b|``, NaN never close), and ``|det R − 1| < tol``. A pose is checked on every
    reference, so the nine entries are checked as Python floats: NumPy's calls (a product,
    a comparison, a determinant) cost 5× the arithmetic on a 3×3 matrix.
    """
    R = np.asarray(R, dtype=float)
    if R.shape != (3, 3):
        return False
    (a, b, c), (d, e, f), (g, h, i) = R.tolist()
    diag = tol + _RTOL
    gram = (  # the entries of RᵀR: columns' dot products
        (a * a + d * d + g * g - 1.0, diag),
        (b * b + e * e + h * h - 1.0, diag),
        (c * c + f * f + i * i - 1.0, diag),
        (a * b + d * e + g * h, tol),
        (a * c + d * f + g * i, tol),
        (b * c + e * f + h * i, tol),
    )
    if not all(abs(x) <= bound for x, bound in gram):  # False for NaN
        return False
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    return abs(det - 1.0) < tol


def is_transform(T: np.ndarray, tol: float = 1e-6) -> bool:
    """True when ``T`` is a 4×4 rigid transform to ``tol``."""
    T = np.asarray(T, dtype=float)
    return (
        T.shape == (4, 4)
        and is_rotation(T[:3, :3], tol)
        and np.allclose(T[3], [0, 0, 0, 1], atol=tol)
    )
