"""Standard Denavit–Hartenberg chains: ``T_{i-1,i} = Rz(θ_i)·Tz(d_i)·Tx(a_i)·Rx(α_i)``."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cnmpc import limits
from cnmpc._validate import as_array, as_vector
from cnmpc.errors import RobotModelError
from cnmpc.robot import transforms as tf
from cnmpc.robot.joint import Joint, JointKind

_EZ = np.array([0.0, 0.0, 1.0])


def dh_transform(a: float, alpha: float, d: float, theta: float) -> np.ndarray:
    """Standard DH link transform for constant parameters [m, rad, m, rad]."""
    return tf.rot_z(theta) @ tf.translation([0, 0, d]) @ tf.translation([a, 0, 0]) @ tf.rot_x(alpha)


def dh_joints(
    rows: Sequence[Sequence[float]],
    *,
    kinds: Sequence[str] | None = None,
    q_min: Sequence[float] | None = None,
    q_max: Sequence[float] | None = None,
    v_max: Sequence[float] | float = 1.0,
) -> tuple[Joint, ...]:
    """Joints of a DH chain; rows are ``(a, alpha, d, theta)``.

    A revolute joint adds ``q_i`` to ``θ_i`` and a prismatic one adds it to ``d_i``. Both act
    about/along the previous frame's z axis, so ``motion(q)`` comes first and the constant DH
    transform goes to ``post``: ``Rz(θ+q) = Rz(q)Rz(θ)`` and ``Rz(θ)Tz(d+q) = Tz(q)Rz(θ)Tz(d)``.
    """
    table = as_array("DH rows", rows, (None, 4), limits.COORDINATE)
    n = len(table)
    if n == 0:
        raise RobotModelError("DH rows must have at least one row (a, alpha, d, theta)")
    kinds = ["revolute"] * n if kinds is None else list(kinds)
    if len(kinds) != n:
        raise RobotModelError(f"kinds must have {n} entries (one per DH row), got {len(kinds)}")
    allowed = {k.value for k in JointKind}
    for k in kinds:
        if k not in allowed:
            raise RobotModelError(f"joint kind must be one of {sorted(allowed)}, got {k!r}")
    lo = np.full(n, -np.inf) if q_min is None else _limits("q_min", q_min)
    hi = np.full(n, np.inf) if q_max is None else _limits("q_max", q_max)
    if lo.shape != (n,) or hi.shape != (n,) or np.isnan(lo).any() or np.isnan(hi).any():
        raise RobotModelError(f"q_min and q_max must have {n} entries (one per DH row)")
    vel = as_vector("v_max", v_max, n)
    too_fast = [v for v in vel if not limits.VELOCITY.contains(float(v))]
    if too_fast:
        raise RobotModelError(f"v_max must lie in {limits.VELOCITY.text()}, got {too_fast[0]:g}")
    return tuple(
        Joint(
            name=f"joint{i + 1}",
            kind=JointKind(kinds[i]),
            axis=_EZ,
            post=dh_transform(*table[i]),
            lower=float(lo[i]),
            upper=float(hi[i]),
            velocity=float(vel[i]),
            link=f"link{i + 1}",
        )
        for i in range(n)
    )


def _limits(name: str, value: object) -> np.ndarray:
    """Position limits as floats (±inf allowed: unlimited)."""
    try:
        return np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise RobotModelError(
            f"{name} must be numbers [rad or m] (±inf: unlimited), got {value!r}"
        ) from None
