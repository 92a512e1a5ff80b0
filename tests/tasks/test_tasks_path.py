"""Tests of cnmpc.tasks.path: the arc-length parametrised Path."""

from __future__ import annotations

import casadi as cs
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cnmpc import Path, Pose
from cnmpc.errors import InputError
from cnmpc.scenarios.paper import mobile_path_task


def _helix_poses(m: int = 9) -> list[Pose]:
    a = np.linspace(0.0, np.pi, m)
    return [
        Pose(
            np.array([np.cos(t), np.sin(t), 0.2 * t]),
            Rotation.from_rotvec([0.0, 0.0, 0.3 * t]).as_matrix(),
        )
        for t in a
    ]


@pytest.fixture(scope="module")
def helix_path() -> Path:
    return Path.from_poses(_helix_poses())


@pytest.fixture(scope="module")
def paper_path() -> Path:
    return mobile_path_task()


def _polyline_length(path: Path, n: int = 40001) -> float:
    _, P = path.sample(n)
    return float(np.linalg.norm(np.diff(P, axis=0), axis=1).sum())


def _speed_fun(path: Path) -> cs.Function:
    th = cs.SX.sym("th")
    p, _ = path.pose_sym(th)
    return cs.Function("dp", [th], [cs.jacobian(p, th)])


@pytest.mark.parametrize("which", ["helix_path", "paper_path"])
def test_theta_max_is_arc_length(which, request):
    path = request.getfixturevalue(which)
    assert path.theta_min == 0.0
    L = _polyline_length(path)
    assert abs(path.theta_max - L) / L < 1e-4


@pytest.mark.parametrize("which", ["helix_path", "paper_path"])
def test_unit_speed_along_the_path(which, request):
    path = request.getfixturevalue(which)
    f = _speed_fun(path)
    ths = np.linspace(path.theta_min, path.theta_max, 300)
    speeds = np.array([np.linalg.norm(np.array(f(t))) for t in ths])
    np.testing.assert_allclose(speeds, 1.0, atol=1e-2)
    # Cross-check the symbolic derivative with a finite difference of the numeric pose.
    h = 1e-6
    for t in ths[1:-1:37]:
        fd = (path.pose(t + h).p - path.pose(t - h).p) / (2 * h)
        np.testing.assert_allclose(fd, np.array(f(t)).ravel(), atol=1e-6)


def test_interpolates_the_poses(helix_path):
    poses = _helix_poses()
    # Knots are arc lengths, increasing; each pose is hit at some θ in order.
    th, P = helix_path.sample(20001)
    prev = -1
    for pose in poses:
        i = int(np.argmin(np.linalg.norm(P - pose.p, axis=1)))
        assert i > prev
        prev = i
        exact = helix_path.pose(th[i])
        assert np.linalg.norm(exact.p - pose.p) < 2e-4
    np.testing.assert_allclose(helix_path.pose(helix_path.theta_min).p, poses[0].p, atol=1e-12)
    np.testing.assert_allclose(helix_path.pose(helix_path.theta_max).p, poses[-1].p, atol=1e-12)
    np.testing.assert_allclose(helix_path.pose(helix_path.theta_max).R, poses[-1].R, atol=1e-12)


def test_pose_clamps_outside_range(helix_path):
    lo, hi = helix_path.pose(helix_path.theta_min), helix_path.pose(helix_path.theta_max)
    for th in (-1.0, -1e-3, -100.0):
        pose = helix_path.pose(helix_path.theta_min + th)
        np.testing.assert_allclose(pose.p, lo.p, atol=0)
        np.testing.assert_allclose(pose.R, lo.R, atol=0)
    for th in (1e-3, 1.0, 100.0):
        pose = helix_path.pose(helix_path.theta_max + th)
        np.testing.assert_allclose(pose.p, hi.p, atol=0)
        np.testing.assert_allclose(pose.R, hi.R, atol=0)
    assert isinstance(lo, Pose)


def test_distance_to_points_on_and_off_the_path(helix_path):
    rng = np.random.default_rng(0)
    f = _speed_fun(helix_path)
    for th in rng.uniform(0.3, helix_path.theta_max - 0.3, size=8):
        p = helix_path.pose(th).p
        assert helix_path.distance_to(p) < 1e-4
        # Offset along a normal of the curve, shorter than the radius of curvature (~1 m).
        t = np.array(f(th)).ravel()
        t /= np.linalg.norm(t)
        nrm = np.cross(t, rng.normal(size=3))
        nrm /= np.linalg.norm(nrm)
        for d in (0.02, 0.1):
            assert abs(helix_path.distance_to(p + d * nrm) - d) < 1e-4
    # Beyond the end: distance to the end point.
    end = helix_path.pose(helix_path.theta_max).p
    t_end = np.array(f(helix_path.theta_max)).ravel()
    t_end /= np.linalg.norm(t_end)
    assert abs(helix_path.distance_to(end + 0.3 * t_end) - 0.3) < 1e-4


def test_rotation_only_segment_still_advances():
    R0 = np.eye(3)
    R1 = Rotation.from_rotvec([0.0, 0.0, 0.5]).as_matrix()
    poses = [Pose(np.zeros(3), R0), Pose(np.zeros(3), R1), Pose(np.array([1.0, 0, 0]), R1)]
    path = Path.from_poses(poses, rotation_length=0.2)
    assert path.theta_max > 1.0  # the turn counts 0.2 m/rad × 0.5 rad on top of ≈ 1 m
    np.testing.assert_allclose(path.pose(path.theta_max).p, [1.0, 0, 0], atol=1e-12)


def test_from_callable():
    def helix(th):
        p = cs.vertcat(cs.cos(th), cs.sin(th), 0.1 * th)
        c, s = cs.cos(th), cs.sin(th)
        R = cs.vertcat(cs.horzcat(c, -s, 0), cs.horzcat(s, c, 0), cs.horzcat(0, 0, 1))
        return p, R

    path = Path.from_callable(helix, theta_max=3.0, theta_min=-1.0)
    assert (path.theta_min, path.theta_max) == (-1.0, 3.0)
    for th in (-1.0, 0.0, 0.7, 2.5, 3.0):
        pose = path.pose(th)
        np.testing.assert_allclose(pose.p, [np.cos(th), np.sin(th), 0.1 * th], atol=1e-14)
        np.testing.assert_allclose(pose.R, Rotation.from_rotvec([0, 0, th]).as_matrix(), atol=1e-14)
    np.testing.assert_allclose(path.pose(10.0).p, [np.cos(3.0), np.sin(3.0), 0.3], atol=1e-14)
    np.testing.assert_allclose(path.pose(-5.0).p, [np.cos(-1.0), np.sin(-1.0), -0.1], atol=1e-14)
    th, P = path.sample(5)
    np.testing.assert_allclose(th, np.linspace(-1, 3, 5))
    np.testing.assert_allclose(P[:, 2], 0.1 * th, atol=1e-14)
    assert path.duration == 0.0


def test_errors():
    pose = Pose(np.zeros(3), np.eye(3))
    with pytest.raises(InputError, match="at least 2 poses"):
        Path.from_poses([pose])
    with pytest.raises(InputError, match="at least 2 poses"):
        Path.from_poses([])
    with pytest.raises(InputError, match="differ"):
        Path.from_poses([pose, Pose(np.zeros(3), np.eye(3)), Pose(np.ones(3), np.eye(3))])
    with pytest.raises(InputError, match="callable"):
        Path.from_callable("not a function", theta_max=1.0)
    with pytest.raises(InputError, match="theta_max"):
        Path.from_callable(lambda th: (cs.vertcat(th, 0, 0), cs.SX.eye(3)), theta_max=0.0)
    with pytest.raises(InputError, match="rotation_length"):
        Path.from_poses([pose, Pose(np.ones(3), np.eye(3))], rotation_length=0.0)


def test_from_poses_rejects_non_poses_with_input_error():
    with pytest.raises(InputError, match="Pose"):
        Path.from_poses([np.eye(4), 2 * np.eye(4)])
