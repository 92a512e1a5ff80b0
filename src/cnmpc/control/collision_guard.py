"""What the clearance guard checks beyond the obstacle points: the robot's sphere pairs and its
spheres against the scene's primitives, at a configuration."""

from __future__ import annotations

import numpy as np

from cnmpc.control.clearance_guard import Clearances
from cnmpc.ocp.transcription import Transcription


def collision_clearances(tr: Transcription) -> Clearances | None:
    """``Q (m, n) -> (m, k)`` clearances [m] at m configurations of every pair the OCP
    constrains (all sphere pairs, not only the slotted ones; every sphere against every
    primitive), or ``None`` if there are none."""
    col = tr.collision
    if col is None or not col.has_constraints:
        return None
    bodies = col.bodies
    use_self = bool(col.self_constraint and col.n_self)
    use_scene = bool(col.scene_constraint and col.n_prims)

    def clearances(Q: np.ndarray) -> np.ndarray:
        own, scene = bodies.clearances_along(np.atleast_2d(Q))  # one CasADi call
        parts = []
        if use_self:
            parts.append(own)
        if use_scene:
            parts.append(scene.reshape(len(scene), -1))
        return np.concatenate(parts, axis=1)

    return clearances
