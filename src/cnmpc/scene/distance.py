"""Distances from points (robot sphere centres) to primitives, numeric and symbolic.

``signed_distance`` takes points (m, 3) as a numpy array (vectorised) or one point as a CasADi
SX (3×1), with one implementation per primitive. ``clearance_value`` is the form the OCP
constrains (≥ 0), in m² like the point constraints (37), so that the RTI screening compares
rows of every kind on one scale.
"""

from __future__ import annotations

import casadi as cs
import numpy as np

from cnmpc.scene import _ops
from cnmpc.scene._ops import Scalar
from cnmpc.scene.scene import Primitive
from cnmpc.scene.sphere import SphereObstacle

MIN_SCALE = 0.01  # [m] floor of the m → m² scale 2R of the linear rows


def _components(x: np.ndarray | cs.SX) -> list[Scalar]:
    if isinstance(x, cs.SX | cs.MX):
        return [x[0], x[1], x[2]]
    P = np.asarray(x, dtype=float).reshape(-1, 3)
    return [P[:, 0], P[:, 1], P[:, 2]]


def signed_distance(prim: Primitive, x: np.ndarray | cs.SX) -> np.ndarray | cs.SX:
    """Signed distance [m] of points ``x`` ((m, 3) array or 3×1 SX) to ``prim``: > 0 outside.

    Exact for half-spaces and spheres; for boxes the smoothed lower bound of :mod:`.box`.
    """
    return prim.distance(_components(x))


def clearance_value(prim: Primitive, x: np.ndarray | cs.SX, R: float | cs.SX) -> np.ndarray | cs.SX:
    """A smooth value [m²] that is ≥ 0 exactly when ``signed_distance(prim, x) ≥ R``.

    Spheres: ``‖x − c‖² − (r + R)²`` (as the point constraints, smooth everywhere). Half-spaces
    and boxes: ``2R·(d − R)``, which matches ``d² − R²`` to first order at ``d = R``.

    Args:
        R: required distance of ``x`` from the primitive [m] (robot sphere radius + d_min); a
            number or an SX parameter.
    """
    comp = _components(x)
    if isinstance(prim, SphereObstacle):
        return prim.squared_centre_distance(comp) - (prim.radius + R) ** 2
    return 2.0 * _ops.fmax(R, MIN_SCALE) * (prim.distance(comp) - R)
