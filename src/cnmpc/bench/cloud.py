"""Dense obstacle clouds around a scenario's obstacle points, as workspace monitoring gives."""

from __future__ import annotations

import dataclasses

import numpy as np

from cnmpc._validate import nonneg, positive
from cnmpc.errors import InputError, ScenarioError
from cnmpc.ocp.obstacles import Obstacles
from cnmpc.scenarios.scenario import Scenario

#: Radius of the small spheres the cloud is sampled on [m]: a few centimetres of "surface"
#: around each point, well inside the test points' minimum distances (0.2 and 0.6 m).
CLOUD_RADIUS = 0.03


def sphere_offsets(
    n_centres: int, n: int, radius: float = CLOUD_RADIUS, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """``n`` points on spheres of ``radius`` [m] around ``n_centres`` centres, shared out in
    turn (centre 0, 1, …, 0, 1, …), uniformly distributed on each sphere, reproducible.

    Returns:
        the owning centre of each point (n,) and its offset from that centre (n, 3) [m].
    """
    n = int(nonneg("cloud size", n))
    radius = positive("cloud radius", radius)
    if n and n_centres < 1:
        raise InputError(f"a cloud of {n} points needs at least one centre, got {n_centres}")
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))  # normalised Gaussian: uniform directions
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return np.arange(n) % max(n_centres, 1), radius * d


def with_cloud(scenario: Scenario, n: int, radius: float = CLOUD_RADIUS, seed: int = 0) -> Scenario:
    """``scenario`` with ``n`` extra obstacle points on small spheres around its own points.

    The cloud moves with the points it surrounds (their velocities are inherited), so the
    scenario's obstacles stay where they were and only get denser. ``n = 0`` returns the
    scenario unchanged.
    """
    if scenario.obstacles is None:
        raise ScenarioError(f"scenario {scenario.name!r} has no obstacles to put a cloud around")
    if n == 0:
        return scenario
    base = scenario.obstacles
    n_centres = len(base(0.0))
    owner, offsets = sphere_offsets(n_centres, n, radius, seed)

    def source(t: float) -> Obstacles:
        obs = base(t)
        if len(obs) != n_centres:
            raise ScenarioError(
                f"the cloud needs a fixed number of obstacle points ({n_centres}), "
                f"got {len(obs)} at t = {t} s"
            )
        pts = np.concatenate([obs.points, obs.points[owner] + offsets])
        vel = obs.velocities
        return Obstacles(pts, None if vel is None else np.concatenate([vel, vel[owner]]))

    return dataclasses.replace(scenario, obstacles=source)
