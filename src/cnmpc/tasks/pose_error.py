"""The pose error (paper eq. 6, 7, 9) as a least-squares residual.

Position error: ``e_p = p_d − p`` [m]. Orientation error: ``e_o = (R_d − R) / √2``, the 3×3
matrix difference read column by column (9 entries). Why this choice:

* it is linear in ``R``, so it is C^∞ in ``q`` and exactly zero only at ``R = R_d``;
* ``‖e_o‖² = 2 − 2·cos θ`` grows monotonically with the rotation angle ``θ`` ∈ [0, π], so the
  cost has a unique minimum over all rotations: the common ``½(n×n_d + s×s_d + a×a_d)``
  vanishes at θ = 180° as well, and a quaternion error needs a sign choice;
* near the target ``‖e_o‖² ≈ θ²``, so an orientation weight has the same meaning as a weight on
  the angle [rad]: with per-axis weights ``w`` the cost is ``Σ_i w_i ‖(R_d − R) e_i‖² / 2``.
* it is a residual, so a Gauss–Newton Hessian needs no approximation of a nonlinear map.
"""

from __future__ import annotations

import casadi as cs
import numpy as np

INV_SQRT2 = 1.0 / np.sqrt(2.0)
N_RESIDUAL = 12  # 3 position + 9 orientation entries


def pose_residual(p: cs.SX | np.ndarray, R: cs.SX | np.ndarray, p_d, R_d) -> cs.SX | np.ndarray:
    """Residual (12,) ``[p_d − p, vec_col(R_d − R)/√2]`` for numeric or symbolic inputs."""
    if any(isinstance(x, cs.SX | cs.MX) for x in (p, R, p_d, R_d)):
        dR = (R_d - R) * INV_SQRT2
        return cs.vertcat(p_d - p, dR[:, 0], dR[:, 1], dR[:, 2])
    dR = (np.asarray(R_d) - np.asarray(R)) * INV_SQRT2
    return np.concatenate([np.asarray(p_d) - np.asarray(p), dR.T.ravel()])


def residual_weights(Qe: np.ndarray) -> np.ndarray:
    """Expand a 6-vector ``(x, y, z, rx, ry, rz)`` of pose weights to the 12 residual entries.

    The orientation weight of axis i multiplies the three entries of column i of ``R_d − R``.
    """
    Qe = np.asarray(Qe, dtype=float)
    return np.concatenate([Qe[:3], np.repeat(Qe[3:], 3)])


def orientation_error_angle(R: np.ndarray, R_d: np.ndarray) -> float:
    """Angle of the rotation between ``R`` and ``R_d`` [rad], in [0, π]."""
    c = (np.trace(np.asarray(R_d).T @ np.asarray(R)) - 1.0) / 2.0
    return float(np.arccos(np.clip(c, -1.0, 1.0)))
