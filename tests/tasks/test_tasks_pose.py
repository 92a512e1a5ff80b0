"""Tests of cnmpc.tasks.pose: conversions and validation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cnmpc import Pose
from cnmpc.errors import InputError


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def test_from_rpy_closed_form_and_scipy():
    rng = np.random.default_rng(0)
    for _ in range(30):
        p = rng.normal(size=3)
        roll, pitch, yaw = rng.uniform(-np.pi, np.pi, size=3)
        pose = Pose.from_rpy(p, [roll, pitch, yaw])
        np.testing.assert_allclose(pose.p, p)
        np.testing.assert_allclose(pose.R, _rz(yaw) @ _ry(pitch) @ _rx(roll), atol=1e-14)
        ref = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix()  # intrinsic z-y-x
        np.testing.assert_allclose(pose.R, ref, atol=1e-14)
        deg = Pose.from_rpy(p, np.rad2deg([roll, pitch, yaw]), degrees=True)
        np.testing.assert_allclose(deg.R, pose.R, atol=1e-12)


def test_from_quat_against_scipy():
    rng = np.random.default_rng(1)
    for q in rng.normal(size=(30, 4)):  # (w, x, y, z), not normalised
        pose = Pose.from_quat([1.0, 2.0, 3.0], q)
        ref = Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix()
        np.testing.assert_allclose(pose.R, ref, atol=1e-14)
        np.testing.assert_allclose(Pose.from_quat(np.zeros(3), -q).R, ref, atol=1e-14)
    # w first: (1, 0, 0, 0) is the identity, (0, 0, 0, 1) a half turn about z.
    np.testing.assert_allclose(Pose.from_quat(np.zeros(3), [1, 0, 0, 0]).R, np.eye(3), atol=0)
    np.testing.assert_allclose(Pose.from_quat(np.zeros(3), [0, 0, 0, 1]).R, _rz(np.pi), atol=1e-15)


def test_from_matrix_and_back():
    rng = np.random.default_rng(2)
    for R in Rotation.random(10, random_state=3).as_matrix():
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, rng.normal(size=3)
        pose = Pose.from_matrix(T)
        np.testing.assert_allclose(pose.R, R)
        np.testing.assert_allclose(pose.p, T[:3, 3])
        np.testing.assert_allclose(pose.matrix(), T)


def test_invalid_rotation_raises():
    R = Rotation.random(random_state=4).as_matrix()
    for bad in (2.0 * R, -R, R @ np.diag([1.0, 1.0, -1.0]), R + 1e-3, np.zeros((3, 3))):
        with pytest.raises(InputError, match="pose rotation"):
            Pose(np.zeros(3), bad)
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, 1.0])
    with pytest.raises(InputError, match="pose rotation"):
        Pose.from_matrix(T)
    # Within tolerance is accepted.
    Pose(np.zeros(3), R + 1e-9)


def test_zero_quaternion_raises():
    with pytest.raises(InputError, match=r"quaternion \(w, x, y, z\) must be non-zero"):
        Pose.from_quat(np.zeros(3), [0.0, 0.0, 0.0, 0.0])
    with pytest.raises(InputError, match="non-zero"):
        Pose.from_quat(np.zeros(3), [1e-12, 0.0, 0.0, 0.0])


@pytest.mark.parametrize(
    ("make", "name"),
    [
        (lambda: Pose(np.zeros(2), np.eye(3)), "pose position"),
        (lambda: Pose(np.zeros((3, 1)), np.eye(3)), "pose position"),
        (lambda: Pose(np.zeros(3), np.eye(4)), "pose rotation"),
        (lambda: Pose(np.zeros(3), np.eye(3).ravel()), "pose rotation"),
        (lambda: Pose.from_matrix(np.eye(3)), "pose matrix"),
        (lambda: Pose.from_quat(np.zeros(3), [1.0, 0.0, 0.0]), "quaternion"),
        (lambda: Pose.from_quat(np.zeros(4), [1.0, 0.0, 0.0, 0.0]), "pose position"),
        (lambda: Pose.from_rpy(np.zeros(3), [0.0, 0.0]), "roll-pitch-yaw"),
        (lambda: Pose.from_rpy(np.zeros(2), [0.0, 0.0, 0.0]), "pose position"),
        (lambda: Pose(["a", "b", "c"], np.eye(3)), "pose position"),
    ],
)
def test_wrong_shapes_raise_naming_the_argument(make, name):
    with pytest.raises(InputError, match=name):
        make()


@pytest.mark.parametrize(
    ("make", "name"),
    [
        (lambda: Pose(np.array([0.0, np.nan, 0.0]), np.eye(3)), "pose position"),
        (lambda: Pose(np.zeros(3), np.where(np.eye(3) > 0, np.nan, 0.0)), "pose rotation"),
        (lambda: Pose(np.array([np.inf, 0.0, 0.0]), np.eye(3)), "pose position"),
        (lambda: Pose.from_quat(np.zeros(3), [np.nan, 0.0, 0.0, 1.0]), "quaternion"),
        (lambda: Pose.from_rpy(np.zeros(3), [0.0, np.nan, 0.0]), "roll-pitch-yaw"),
        (lambda: Pose.from_matrix(np.full((4, 4), np.nan)), "pose matrix"),
    ],
)
def test_nan_raises_naming_the_argument(make, name):
    with pytest.raises(InputError, match=f"{name}.*must be finite"):
        make()


def test_input_error_is_a_value_error():
    with pytest.raises(ValueError):
        Pose(np.zeros(2), np.eye(3))
