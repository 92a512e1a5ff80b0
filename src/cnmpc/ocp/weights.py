"""Cost weights of eq. (16), (17), (30), (31), (36): diagonal, positive semi-definite."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cnmpc import limits
from cnmpc._validate import as_nonneg_vector, in_range
from cnmpc.errors import InputError

ArrayLike = float | list[float] | tuple[float, ...] | np.ndarray


@dataclass(frozen=True, eq=False)
class Weights:
    """Diagonal weights; a scalar applies to every entry.

    Attributes:
        Qv: joint velocities, per joint [1/(rad/s)² or 1/(m/s)²].
        Qa: joint velocity changes ``v_k − v_{k−1}`` from one stage to the next, per joint
            [1/(rad/s)² or 1/(m/s)²]: smooths the motion without penalising moving at all
            (``Qv`` does, which makes trajectory tracking lag).
        Qq: joint positions away from home ``q_h``, per joint.
        Qe: pose error ``(x, y, z, rx, ry, rz)`` over the horizon [1/m², 1/rad²].
        Rq: joint positions at the end of the horizon.
        Re: pose error at the end of the horizon.
        q_vtheta: path speed ``v_θ²`` (path tasks).
        q_theta: path progress ``(θ − θ_max)²`` over the horizon (path tasks).
        r_theta: path progress at the end of the horizon (path tasks).
        r_O: obstacle cost at the end of the horizon, as a multiple of the stage cost (36).
    """

    Qv: ArrayLike = 1.0
    Qa: ArrayLike = 0.0
    Qq: ArrayLike = 0.01
    Qe: ArrayLike = 100.0
    Rq: ArrayLike = 0.0
    Re: ArrayLike = 1000.0
    q_vtheta: float = 0.0
    q_theta: float = 1.0
    r_theta: float = 10.0
    r_O: float = 1.0

    def __post_init__(self) -> None:
        # Shapes depend on the robot (checked by Problem); values can be checked now.
        for name in ("Qv", "Qa", "Qq", "Qe", "Rq", "Re"):
            value = getattr(self, name)
            if np.ndim(value) > 1:
                raise InputError(
                    f"weights.{name} must be a scalar or a 1-D diagonal, got shape {np.shape(value)}"
                )
            as_nonneg_vector(f"weights.{name}", value, max(np.size(value), 1), limits.WEIGHT)
        for name in ("q_vtheta", "q_theta", "r_theta", "r_O"):
            self.scalar(name)

    def per_joint(self, name: str, n: int) -> np.ndarray:
        """The joint-space weight ``name`` (Qv, Qa, Qq or Rq) as a checked vector of length n."""
        return as_nonneg_vector(f"weights.{name}", getattr(self, name), n, limits.WEIGHT)

    def pose(self, name: str) -> np.ndarray:
        """The pose weight ``name`` (Qe or Re) as a checked 6-vector."""
        return as_nonneg_vector(f"weights.{name}", getattr(self, name), 6, limits.WEIGHT)

    def scalar(self, name: str) -> float:
        """A scalar weight (q_vtheta, q_theta, r_theta, r_O), checked ≥ 0."""
        return in_range(f"weights.{name}", getattr(self, name), limits.WEIGHT)

    def check(self, n: int) -> Weights:
        """Validate every weight for a robot with n joints; return self."""
        for name in ("Qv", "Qa", "Qq", "Rq"):
            self.per_joint(name, n)
        for name in ("Qe", "Re"):
            self.pose(name)
        for name in ("q_vtheta", "q_theta", "r_theta", "r_O"):
            self.scalar(name)
        return self
