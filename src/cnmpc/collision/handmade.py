"""Hand-made collision spheres: the KUKA LWR IV (a DH model, no meshes) and a box platform."""

from __future__ import annotations

import itertools

import numpy as np

from cnmpc.collision.sphere import CollisionSphere

#: LWR IV spheres (link frame, centre [m], radius [m]) on the DH frames of ``robots.lwr4``.
#: The arm is a chain of ~0.14 m wide cylinders between its joint-axis crossings: the base
#: column (z0 up to the shoulder at 0.3105 m), the upper arm (z2 from the shoulder to the elbow,
#: 0.40 m), the forearm (z4 from the elbow to the wrist, 0.39 m) and the wrist to the flange
#: (z6, 0.078 m). Spheres on a joint's own axis do not move with that joint, so each sits on the
#: link frame whose motion it follows; the joint housings (shoulder, elbow, wrist) get the
#: frames between their two neighbours. The spheres touch each other all along the arm; the
#: flange's overlaps the wrist's (0.078 m apart), so pair sampling leaves that pair out.
LWR4_SPHERES: tuple[tuple[str, tuple[float, float, float], float], ...] = (
    ("base", (0.0, 0.0, 0.07), 0.10),  # foot
    ("base", (0.0, 0.0, 0.17), 0.09),  # column
    ("link1", (0.0, 0.0, 0.0), 0.09),  # shoulder (axis 2)
    ("link2", (0.0, 0.0, 0.13), 0.075),  # upper arm
    ("link2", (0.0, 0.0, 0.26), 0.075),
    ("link3", (0.0, 0.0, 0.0), 0.08),  # elbow (axis 4)
    ("link4", (0.0, 0.0, 0.13), 0.075),  # forearm
    ("link4", (0.0, 0.0, 0.26), 0.07),
    ("link5", (0.0, 0.0, 0.0), 0.075),  # wrist (axis 6)
    ("link7", (0.0, 0.0, 0.0), 0.06),  # flange
)


def lwr4_spheres() -> tuple[CollisionSphere, ...]:
    """The LWR IV's spheres (:data:`LWR4_SPHERES`)."""
    return tuple(CollisionSphere(link, np.array(c), r) for link, c, r in LWR4_SPHERES)


def box_spheres(
    link: str,
    size: tuple[float, float, float],
    centre: tuple[float, float, float],
    cells: tuple[int, int, int],
) -> tuple[CollisionSphere, ...]:
    """Spheres covering an axis-aligned box: the box is cut into ``cells`` equal cells and
    each cell gets the sphere through its corners, so every point of the box is covered.

    Args:
        link: the link frame of the box.
        size: edge lengths (x, y, z) [m].
        centre: the box centre in the link frame [m].
        cells: cells along x, y and z (≥ 1 each).

    A sphere reaches beyond the box faces by at most ``R − min(cell)/2``, with
    ``R = |cell| / 2`` the half diagonal of a cell [m].
    """
    size_a, centre_a, n = np.asarray(size, float), np.asarray(centre, float), np.asarray(cells)
    cell = size_a / n
    radius = float(np.linalg.norm(cell) / 2)
    ranges = [range(k) for k in cells]
    return tuple(
        CollisionSphere(link, centre_a - size_a / 2 + (np.array(ijk) + 0.5) * cell, radius)
        for ijk in itertools.product(*ranges)
    )
