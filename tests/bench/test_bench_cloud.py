"""Tests of cnmpc.bench.cloud: clouds on small spheres around a scenario's obstacle points."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cnmpc.bench import sphere_offsets, with_cloud
from cnmpc.errors import InputError, ScenarioError
from cnmpc.ocp.obstacles import Obstacles
from cnmpc.scenarios import get_scenario


def test_sphere_offsets_on_spheres_shared_in_turn_and_seeded():
    owner, off = sphere_offsets(3, 100, radius=0.05, seed=7)
    assert off.shape == (100, 3)
    np.testing.assert_allclose(np.linalg.norm(off, axis=1), 0.05, rtol=1e-12)
    np.testing.assert_array_equal(np.bincount(owner), [34, 33, 33])
    again = sphere_offsets(3, 100, radius=0.05, seed=7)
    np.testing.assert_array_equal(again[1], off)
    assert not np.allclose(sphere_offsets(3, 100, radius=0.05, seed=8)[1], off)
    # Directions cover the sphere: the mean of many unit vectors is near 0.
    _, many = sphere_offsets(1, 20000, radius=1.0)
    assert np.linalg.norm(many.mean(axis=0)) < 0.03


def test_with_cloud_keeps_the_points_and_adds_n_around_them():
    base = get_scenario("mobile-trajectory-constrained")
    original = base.obstacles(0.0).points
    dense = with_cloud(base, 100, radius=0.03)
    pts = dense.obstacles(1.0).points
    assert pts.shape == (106, 3)
    np.testing.assert_array_equal(pts[:6], original)
    # Each extra point is 3 cm from one of the original points.
    d = np.linalg.norm(pts[6:, None, :] - original[None], axis=-1).min(axis=1)
    np.testing.assert_allclose(d, 0.03, atol=1e-12)
    assert with_cloud(base, 0) is base


def test_with_cloud_follows_moving_points():
    base = get_scenario("fixed-pose-obstacles")
    p0 = base.obstacles(0.0).points
    vel = np.array([[0.1, 0.0, 0.0], [0.0, -0.2, 0.0]])
    moving = dataclasses.replace(base, obstacles=lambda t: Obstacles(p0 + t * vel, vel))
    dense = with_cloud(moving, 10, radius=0.02)
    a, b = dense.obstacles(0.0), dense.obstacles(2.0)
    np.testing.assert_allclose(b.points - a.points, 2.0 * b.velocities)
    np.testing.assert_array_equal(b.velocities[2::2], np.tile(vel[0], (5, 1)))


def test_with_cloud_errors():
    with pytest.raises(ScenarioError, match="no obstacles"):
        with_cloud(get_scenario("fixed-pose"), 10)
    with pytest.raises(InputError, match="cloud size"):
        with_cloud(get_scenario("fixed-pose-obstacles"), -1)
    with pytest.raises(InputError, match="cloud radius"):
        with_cloud(get_scenario("fixed-pose-obstacles"), 5, radius=0.0)
