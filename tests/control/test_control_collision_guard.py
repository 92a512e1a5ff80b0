"""The clearance guard on sphere pairs and primitives (control/collision_guard.py)."""

from __future__ import annotations

import numpy as np

from cnmpc.control.clearance_guard import guard_velocity
from cnmpc.control.collision_guard import collision_clearances
from cnmpc.ocp import transcribe
from cnmpc.ocp.obstacles import Obstacles
from cnmpc.scene import signed_distance


def _reference(pb, q: np.ndarray, centres) -> np.ndarray:
    """Every pair's and every sphere–primitive clearance [m] from the numeric frames."""
    model = pb.robot.collision
    C, r = centres(pb.robot, np.asarray(q, dtype=float)), model.radii()
    pairs = np.array(model.pairs)
    d = np.linalg.norm(C[pairs[:, 0]] - C[pairs[:, 1]], axis=-1)
    own = d - r[pairs[:, 0]] - r[pairs[:, 1]] - pb.obstacles.self_margin
    moving = np.array([s.link != "base" for s in model.spheres])  # the base cannot move away
    scene = [
        (signed_distance(p, C) - r - pb.obstacles.scene_d_min)[moving] for p in pb.scene.primitives
    ]
    return np.concatenate([own, *scene])


def test_guard_keeps_clear_pairs_clear_and_depth_from_growing(
    collision_problem, sphere_centres
) -> None:
    pb = collision_problem(mode="constraint")
    tr = transcribe(pb)
    extra = collision_clearances(tr)
    np.testing.assert_allclose(
        extra(np.array([[0.1, 0.2, 0.3]]))[0], _reference(pb, [0.1, 0.2, 0.3], sphere_centres)
    )
    rng = np.random.default_rng(11)
    scaled = 0
    for _ in range(200):
        q = rng.uniform(-2.5, 2.5, 3)
        v = rng.uniform(-15.0, 15.0, 3)
        v_out, alpha = guard_velocity(
            lambda Q: np.zeros((len(Q), 0, 3)),
            np.zeros(0),
            Obstacles.coerce(None),
            q,
            v,
            pb.Ts,
            extra=extra,
        )
        now = _reference(pb, q, sphere_centres)
        after = _reference(pb, q + pb.Ts * v_out, sphere_centres)
        clear = now >= 0
        assert np.all(after[clear] >= -1e-6)
        assert np.maximum(-after[~clear], 0).sum() <= -now[~clear].sum() + 1e-6
        scaled += alpha < 1.0
    assert scaled > 10  # the check is not vacuous
