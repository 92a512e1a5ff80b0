"""Which obstacle points can matter to one of the guard's checks: a sound screen for clouds.

A test point that moves by at most ``r`` [m] during a checked motion, from ``p`` now, and an
obstacle point that moves by at most ``τ_max·‖v‖`` [m], from ``o`` now, stay at least
``‖p − o‖ − r − τ_max·‖v‖`` apart (the triangle inequality). A pair whose clearance now less
those two is still ≥ 0 is clear now and stays clear: it cannot break the guard's rule, nor
add to a rule's excess, so the guard leaves out every obstacle point whose pairs all are.
With a 1000-point cloud most points are left out; the guard's checks are then those of the
few points near the robot (docs/solvers-history.md, "The controller's kernels and dense clouds").
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

#: Below this many obstacle points the guard checks them all: the screen's own NumPy calls
#: would cost more than the pairs it leaves out.
SCREEN_FROM = 64
#: [m] slack on the screen's bound, for the rounding of the clearances (~3e-8 m at contact,
#: ``ocp.point_distances.pair_clearances``): a pair within it of the bound is kept.
SLACK = 1e-6


class Screen(NamedTuple):
    """The obstacle points kept for motions within ``reach`` and ``drift``.

    Attributes:
        reach: the test points' largest travel (nR,) [m] the screen holds for.
        drift: the obstacle points' largest travel (m,) [m] it holds for.
        keep: indices of the obstacle points kept (ascending).
    """

    reach: np.ndarray
    drift: np.ndarray
    keep: np.ndarray


def travel(P: np.ndarray, p0: np.ndarray) -> np.ndarray:
    """Each test point's largest distance (nR,) [m] from ``p0`` (nR, 3) over the positions
    ``P`` (m, nR, 3) [m] of a motion."""
    d = P - p0
    return np.sqrt(np.einsum("...i,...i->...", d, d).max(axis=0, initial=0.0))


def screen(now: np.ndarray, reach: np.ndarray, drift: np.ndarray) -> Screen:
    """The obstacle points that a motion whose test points travel at most ``reach`` may take
    a pair of inside its minimum distance.

    Args:
        now: the pairs' clearances now (nR, m) [m], less the guard's tracking margin.
        reach: each test point's largest travel (nR,) [m].
        drift: each obstacle point's largest travel (m,) [m] over the checked instants.
    """
    reach, drift = np.asarray(reach, dtype=float), np.asarray(drift, dtype=float)
    worst = (now - reach[:, None]).min(axis=0, initial=np.inf) - drift
    return Screen(reach, drift, np.flatnonzero(worst < SLACK))


def holds(s: Screen, reach: np.ndarray, drift: np.ndarray) -> bool:
    """Whether screen ``s`` holds for a motion whose test points travel ``reach`` (nR,) [m]
    and whose obstacle points travel ``drift`` (m,) [m]."""
    return bool(np.all(reach <= s.reach) and np.all(drift <= s.drift))
