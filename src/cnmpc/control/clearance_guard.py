"""A last check of each command against the obstacles, in the constraint modes, and against
self-collision (whenever the OCP has it) and the scene's primitives (constraint modes).

The soft constraints (37) are exact only while their slack weight exceeds the constraints'
multipliers. With large pose weights and a far target it may not, and the optimum then cuts
into a minimum distance to reduce the pose error (seen in the campaign: docs/reliability.md).
The guard makes "no test point enters a minimum distance at the next sample" hold anyway: it
scales the command down, ``v ← α·v`` with the largest α ∈ [0, 1] found by bisection, so that
no pair of test point and obstacle point that is clear now is inside after one sample, and the
total depth of the pairs that are inside now does not grow (escaping may take one of them
deeper for a step while the others leave). Standing still (α = 0) satisfies both for static
obstacles, so a scale is always found. Obstacles that move are checked at where
they will be after one sample; if even standing still would not keep clear of them, the
command is left to the optimiser, which predicts their motion.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from cnmpc.ocp.obstacles import Obstacles

BISECTIONS = 12  # α to within 2.4e-4 of the largest admissible scale
TOLERANCE = 1e-6  # [m] solver tolerance: active constraints end ~1e-9 m inside d_min

#: ``q -> (nR, 3)`` world positions of the test points [m].
Positions = Callable[[np.ndarray], np.ndarray]
#: ``q -> (k,)`` clearances of static pairs [m] (robot sphere pairs, spheres and primitives).
Clearances = Callable[[np.ndarray], np.ndarray]


def pair_clearances(P: np.ndarray, d_min: np.ndarray, obstacle_points: np.ndarray) -> np.ndarray:
    """``d_ij − d_min,i`` (nR, m) [m] for test points at ``P`` (nR, 3)."""
    d = np.linalg.norm(P[:, None, :] - obstacle_points[None, :, :], axis=-1)
    return d - d_min[:, None]


def guard_velocity(
    positions: Positions,
    d_min: np.ndarray,
    obstacles: Obstacles,
    q: np.ndarray,
    v: np.ndarray,
    Ts: float,
    extra: Clearances | None = None,
) -> tuple[np.ndarray, float]:
    """The command scaled so that no test point enters (or goes deeper into) a minimum
    distance after one sample of ``Ts`` [s], and the scale α applied (1.0: unchanged).

    Args:
        positions: test-point positions at a configuration, ``q -> (nR, 3)`` [m].
        d_min: their minimum distances (nR,) [m].
        obstacles: obstacle points now (with velocities, if known).
        q, v: measured configuration and the command [rad or m, rad/s or m/s].
        Ts: sample time [s].
        extra: clearances of further static pairs at a configuration, ``q -> (k,)`` [m]
            (sphere pairs of the robot, spheres against scene primitives); the same rule holds
            for them, together with the points.
    """
    use_points = len(obstacles) > 0 and len(d_min) > 0
    if not use_points and extra is None:
        return v, 1.0
    later = obstacles.points
    if obstacles.velocities is not None:
        later = later + Ts * obstacles.velocities

    def clearances(qq: np.ndarray, obstacle_points: np.ndarray) -> np.ndarray:
        parts = (
            [pair_clearances(positions(qq), d_min, obstacle_points).ravel()] if use_points else []
        )
        if extra is not None:
            parts.append(np.asarray(extra(qq), dtype=float).ravel())
        return np.concatenate(parts)

    now = clearances(q, obstacles.points)
    clear = now >= 0.0
    depth_now = -now[~clear].sum()

    def admissible(alpha: float) -> bool:
        after = clearances(q + alpha * Ts * v, later)
        if np.any(after[clear] < -TOLERANCE):
            return False
        return bool(np.maximum(-after[~clear], 0.0).sum() <= depth_now + TOLERANCE)

    if admissible(1.0):
        return v, 1.0
    if not admissible(0.0):
        return v, 1.0  # a moving obstacle closes in whatever we do: trust the prediction
    lo, hi = 0.0, 1.0
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if admissible(mid) else (lo, mid)
    return lo * v, lo
