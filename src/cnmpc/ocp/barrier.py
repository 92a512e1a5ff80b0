"""The obstacle barrier c/(d² − d_min²) (35) as a squared residual, continued below a margin."""

from __future__ import annotations

import casadi as cs


def barrier(s: cs.SX, c: float, s0: float) -> cs.SX:
    """``c/s`` for ``s ≥ s0``; below, its 2nd-order Taylor polynomial at ``s0``.

    ``s = d² − d_min²`` [m²]. The result is C², positive everywhere and decreasing in s, so
    inside the minimum distance it is finite and still has a gradient pointing out. The paper
    sets the cost to +∞ there, which leaves a solver nothing to work with.
    """
    ds = s - s0
    taylor = c / s0 - c / s0**2 * ds + c / s0**3 * ds**2
    # Strict ">": at s == s0 the Taylor branch has the exact derivatives (fmax splits a tie).
    return cs.if_else(s > s0, c / cs.fmax(s, s0), taylor)


def barrier_residual(s: cs.SX, c: float, s0: float) -> cs.SX:
    """``r`` with ``r² = barrier(s)``: a least-squares form for Gauss–Newton (Hessian 2JᵀJ ⪰ 0)."""
    return cs.sqrt(barrier(s, c, s0))
