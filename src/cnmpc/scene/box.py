"""A box obstacle and its smooth, safe signed distance.

The exact distance to a box is only C¹ outside it (its Hessian jumps between the regions nearest
a face, an edge and a corner) and not differentiable at the box's planes of symmetry. The OCP
needs two derivatives, so :meth:`Box.distance` smooths it, from below:

    q_i = a(p_i) − h_i,   a(t) = √(t² + ε²) − ε ≤ |t|           (p: the point in the box frame)
    d̃  = √(Σ φ(q_i)² + ε²) − ε  −  φ(−m(q)),                    m(q) = LSE_{1/ε}(q) − ε·ln 3

with the C² ramp ``φ(t) = 0`` (t ≤ 0), ``t³/ε² − t⁴/(2ε³)`` (0 < t < ε), ``t − ε/2`` (t ≥ ε),
``0 ≤ φ(t) ≤ max(t, 0)``, and m a smooth lower bound of max_i q_i. Outside the box every
smoothing step can only lower the value, so ``d̃ ≤ d`` (never overestimates: safe), and
``d − d̃ ≤ ε·(1 + √3/2 + 1 + 1.1) < 4ε`` (the last term, ``φ(−m) ≤ φ(ε ln 3)``, only within
~1.1ε of the surface). Inside the box ``d̃ ≈ max_i q_i`` (≤ 0): the gradient points out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cnmpc._validate import as_array, as_vector, positive
from cnmpc.errors import InputError
from cnmpc.robot import transforms as tf
from cnmpc.scene import _ops
from cnmpc.scene._ops import Scalar

SMOOTHING = 1e-3  # ε [m]: the smoothed distance is within 4ε below the exact one outside


@dataclass(frozen=True, eq=False)
class Box:
    """A solid box.

    Attributes:
        centre: its centre in the world [m], shape (3,).
        half_extents: half its side lengths along its own axes [m], shape (3,), each > 0.
        rotation: 3×3 rotation from the box frame to the world (its columns are the box's
            axes); ``None``: axis-aligned.
        smoothing: ε [m] of the smooth distance (module docstring); error below 4ε.
    """

    centre: np.ndarray
    half_extents: np.ndarray
    rotation: np.ndarray | None = None  # None: axis-aligned
    smoothing: float = SMOOTHING

    def __post_init__(self) -> None:
        object.__setattr__(self, "centre", as_vector("Box.centre", self.centre, 3))
        h = as_vector("Box.half_extents", self.half_extents, 3)
        if np.any(h <= 0):
            raise InputError(f"Box.half_extents must all be > 0 [m], got {h.tolist()}")
        object.__setattr__(self, "half_extents", h)
        R = np.eye(3) if self.rotation is None else as_array("Box.rotation", self.rotation, (3, 3))
        T = np.eye(4)
        T[:3, :3] = R
        if not tf.is_transform(T):
            raise InputError("Box.rotation must be a 3×3 rotation matrix")
        object.__setattr__(self, "rotation", R)
        positive("Box.smoothing", self.smoothing)

    def local(self, x: list[Scalar]) -> list[Scalar]:
        """Points in the box frame: ``Rᵀ(x − centre)``."""
        d = [x[i] - self.centre[i] for i in range(3)]
        R = self.rotation
        return [R[0, i] * d[0] + R[1, i] * d[1] + R[2, i] * d[2] for i in range(3)]

    def distance(self, x: list[Scalar]) -> Scalar:
        """Smoothed signed distance d̃ [m] (module docstring): C², ``d − 4ε < d̃ ≤ d`` outside."""
        eps = self.smoothing
        p = self.local(x)
        q = [_ops.sqrt(p[i] ** 2 + eps**2) - eps - self.half_extents[i] for i in range(3)]
        outside = _ops.sqrt(sum(ramp(qi, eps) ** 2 for qi in q) + eps**2) - eps
        # Stabilised log-sum-exp with β = 1/ε; the shift by the exact max cancels in value and
        # derivatives.
        top = _ops.fmax(_ops.fmax(q[0], q[1]), q[2])
        lse = top + eps * _ops.log(sum(_ops.exp((qi - top) / eps) for qi in q))
        return outside - ramp(-(lse - eps * np.log(3.0)), eps)

    def exact_distance(self, points: np.ndarray) -> np.ndarray:
        """The exact signed distance (m,) [m] of points (m, 3), numpy only (for checks)."""
        P = (np.asarray(points, dtype=float) - self.centre) @ self.rotation
        q = np.abs(P) - self.half_extents
        return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)


def ramp(t: Scalar, eps: float) -> Scalar:
    """The C² ramp φ: 0 for t ≤ 0, ``t³/ε² − t⁴/(2ε³)`` on (0, ε), ``t − ε/2`` beyond;
    ``max(t, 0) − ε/2 ≤ φ(t) ≤ max(t, 0)``."""
    mid = t**3 / eps**2 - t**4 / (2 * eps**3)
    return _ops.where(t <= 0, 0 * t, _ops.where(t < eps, mid, t - eps / 2))
