"""C² pose splines, evaluated numerically (SciPy) and symbolically (CasADi SX) from one set of
coefficients.

Position: a cubic interpolating spline per coordinate (``scipy.interpolate.CubicSpline``), C².
Orientation: a cubic spline through sign-aligned unit quaternions, mapped to a rotation matrix
by ``R(q)/‖q‖²``, which is smooth wherever the spline stays away from zero (it does for knots
less than 180° apart after sign alignment).

For CasADi a cubic spline is written in the truncated-power basis,
``S(s) = P_0(s − b_0) + Σ_i Δc_i · max(s − b_i, 0)³``, which is exactly the piecewise cubic and
is C² by construction, without lookup tables (SX has no symbolic indexing).
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass
from functools import cached_property

import casadi as cs
import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation

from cnmpc.errors import InputError


def quat_to_matrix(q: cs.SX | np.ndarray | list[float]) -> cs.SX | np.ndarray:
    """Rotation matrix of a (not necessarily unit) quaternion ``(w, x, y, z)`` (Python floats
    are the fastest numeric input)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    n2 = w * w + x * x + y * y + z * z
    rows = [
        [w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z],
    ]
    if isinstance(q, cs.SX | cs.MX):
        return cs.vertcat(*[cs.horzcat(*r) for r in rows]) / n2
    return np.array(rows, dtype=float) / n2


def quats_to_matrices(q: np.ndarray) -> np.ndarray:
    """:func:`quat_to_matrix` of each row of ``q`` (k, 4), the same bits (each product
    formed once, as the scalar code forms it): (k, 3, 3)."""
    w, x, y, z = q.T
    ww, xx, yy, zz = w * w, x * x, y * y, z * z
    xy, xz, yz, wx, wy, wz = x * y, x * z, y * z, w * x, w * y, w * z
    out = np.empty((len(q), 3, 3))
    out[:, 0, 0] = ww + xx - yy - zz
    out[:, 0, 1] = 2 * (xy - wz)
    out[:, 0, 2] = 2 * (xz + wy)
    out[:, 1, 0] = 2 * (xy + wz)
    out[:, 1, 1] = ww - xx + yy - zz
    out[:, 1, 2] = 2 * (yz - wx)
    out[:, 2, 0] = 2 * (xz - wy)
    out[:, 2, 1] = 2 * (yz + wx)
    out[:, 2, 2] = ww - xx - yy + zz
    out /= (ww + xx + yy + zz)[:, None, None]
    return out


def matrices_to_quats(rotations: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(w, x, y, z)`` of a sequence of rotation matrices, sign-aligned so that
    consecutive quaternions have a non-negative dot product (the short way round)."""
    xyzw = Rotation.from_matrix(rotations).as_quat()
    quats = np.column_stack([xyzw[:, 3], xyzw[:, :3]])
    for i in range(1, len(quats)):
        if quats[i] @ quats[i - 1] < 0:
            quats[i] = -quats[i]
    return quats


def _spline_sym(s: cs.SX, spline: CubicSpline) -> cs.SX:
    """A CubicSpline as a CasADi SX expression in ``s`` (truncated-power basis)."""
    b, c = spline.x, spline.c  # c[k, i, :] multiplies (s - b_i)^(3 - k)
    d = s - b[0]
    out = cs.DM(c[0, 0]) * d**3 + cs.DM(c[1, 0]) * d**2 + cs.DM(c[2, 0]) * d + cs.DM(c[3, 0])
    for i in range(1, len(b) - 1):
        jump = c[0, i] - c[0, i - 1]
        if np.any(jump != 0):
            out = out + cs.DM(jump) * cs.fmax(s - b[i], 0) ** 3
    return out


@dataclass(frozen=True, eq=False)
class PoseSpline:
    """A C² curve of poses over a scalar parameter ``s`` (time [s] or path length [m]).

    Outside ``[s[0], s[-1]]`` the end pose is held (numerically); the symbolic form extends the
    end cubic, and callers bound ``s``.
    """

    knots: np.ndarray
    position: CubicSpline
    orientation: CubicSpline

    @classmethod
    def fit(cls, knots: np.ndarray, positions: np.ndarray, rotations: np.ndarray) -> PoseSpline:
        """Interpolate positions (m, 3) [m] and rotation matrices (m, 3, 3) at strictly
        increasing knots (m,)."""
        knots = np.asarray(knots, dtype=float)
        if knots.ndim != 1 or len(knots) < 2 or np.any(np.diff(knots) <= 0):
            raise InputError(f"spline knots must be ≥ 2 strictly increasing numbers, got {knots}")
        bc = "not-a-knot" if len(knots) > 3 else "natural"
        pos = CubicSpline(knots, positions, axis=0, bc_type=bc)
        rot = CubicSpline(knots, matrices_to_quats(rotations), axis=0, bc_type=bc)
        return cls(knots=knots, position=pos, orientation=rot)

    @property
    def s_min(self) -> float:
        return float(self.knots[0])

    @property
    def s_max(self) -> float:
        return float(self.knots[-1])

    def pose(self, s: float) -> tuple[np.ndarray, np.ndarray]:
        """Position (3,) [m] and rotation matrix (3, 3) at ``s``, clamped to the knot range.

        Both splines' pieces are evaluated at once, as SciPy's ``PPoly`` does it
        (``c₃ + c₂·x + c₁·x² + c₀·x³``, the powers built by multiplication): the same bits
        as the two ``CubicSpline`` calls, which cost 5× more on every control step.
        """
        s = min(max(float(s), self.s_min), self.s_max)  # np.clip of a scalar, 5× cheaper
        knots, coeffs = self.pieces
        i = min(max(bisect.bisect_right(knots, s) - 1, 0), len(knots) - 2)
        x = s - knots[i]
        x2 = x * x
        c = coeffs[:, i]  # (4, 3 + 4): position, then quaternion
        v = c[3] + c[2] * x + c[1] * x2 + c[0] * (x2 * x)
        return v[:3], quat_to_matrix(v[3:].tolist())

    def poses(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`pose` at each of ``s`` (k,) at once, the same bits: positions (k, 3) [m] and
        rotation matrices (k, 3, 3). About 70 µs whatever k (NumPy's calls), against 10 µs
        per :meth:`pose`."""
        s = np.clip(np.asarray(s, dtype=float), self.s_min, self.s_max)
        coeffs = self.pieces[1]
        i = np.clip(np.searchsorted(self.knots, s, side="right") - 1, 0, len(self.knots) - 2)
        x = (s - self.knots[i])[:, None]
        x2 = x * x
        c = coeffs[:, i]  # (4, k, 7)
        v = c[3] + c[2] * x + c[1] * x2 + c[0] * (x2 * x)
        return v[:, :3], quats_to_matrices(v[:, 3:])

    @cached_property
    def pieces(self) -> tuple[list[float], np.ndarray]:
        """The knots (m) and both splines' coefficients side by side, C-contiguous
        (4, m − 1, 7): ``[p, i, :]`` multiplies ``(s − knots[i])^(3 − p)`` on piece i, for the
        position (3), then the quaternion ``(w, x, y, z)`` (4)."""
        c = np.concatenate([self.position.c, self.orientation.c], axis=2)
        return self.knots.tolist(), np.ascontiguousarray(c)

    def pose_sym(self, s: cs.SX) -> tuple[cs.SX, cs.SX]:
        """Symbolic position (3×1) and rotation (3×3) at symbolic ``s``."""
        return _spline_sym(s, self.position), quat_to_matrix(_spline_sym(s, self.orientation))
