"""The example-robot-data presets (Panda, mobile Panda, xArm 7) against Pinocchio."""

from __future__ import annotations

import itertools
from collections.abc import Callable
from importlib.metadata import PackageNotFoundError

import numpy as np
import pinocchio as pin
import pytest

from cnmpc import robots
from cnmpc.robot import RobotModel
from cnmpc.robot import example_data as ed

BODY = pin.FrameType.BODY
LINK_RADIUS = 0.06  # [m] about the Panda's and xArm's link radius
#: preset, URDF, its base link and tip link.
ARMS = {
    "panda": (robots.panda, robots.PANDA_URDF, "panda_link0", "panda_hand_tcp"),
    "xarm7": (robots.xarm7, robots.XARM7_URDF, "world", "link7"),
}


def pin_model(urdf: str) -> pin.Model:
    return pin.buildModelFromUrdf(str(ed.example_robot_urdf(urdf)))


def pin_poses(model: pin.Model, robot: RobotModel, q: np.ndarray, links: list[str]) -> list:
    """World poses of URDF links, with our joints set by name (the fingers stay at 0)."""
    qp = pin.neutral(model)
    for j, qi in zip(robot.joints, q, strict=True):
        qp[model.idx_qs[model.getJointId(j.name)]] = qi
    data = model.createData()
    pin.framesForwardKinematics(model, data, qp)
    return [data.oMf[model.getFrameId(name, BODY)].homogeneous for name in links]


def random_q(robot: RobotModel, n: int = 20, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(np.maximum(robot.q_min, -3.0), np.minimum(robot.q_max, 3.0), (n, 7))


@pytest.mark.parametrize("arm", list(ARMS))
def test_every_link_frame_matches_pinocchio(arm: str) -> None:
    make, urdf, base, tip = ARMS[arm]
    robot, model = make(), pin_model(urdf)
    assert robot.n_joints == 7 and robot.name == arm
    links = [base, *robot.link_names[1:-1], tip]
    for q in random_q(robot):
        for T, ref, name in zip(
            robot.frames(q), pin_poses(model, robot, q, links), links, strict=True
        ):
            np.testing.assert_allclose(T, ref, atol=1e-9, err_msg=f"{arm} {name}")


@pytest.mark.parametrize("arm", list(ARMS))
def test_limits_come_from_the_urdf(arm: str) -> None:
    make, urdf, *_ = ARMS[arm]
    robot, model = make(), pin_model(urdf)
    for j in robot.joints:
        i = model.idx_qs[model.getJointId(j.name)]
        assert (j.lower, j.upper) == (model.lowerPositionLimit[i], model.upperPositionLimit[i])
        assert j.velocity == model.velocityLimit[model.idx_vs[model.getJointId(j.name)]]
    assert np.all(robot.home >= robot.q_min) and np.all(robot.home <= robot.q_max)


def test_mobile_panda_is_the_panda_on_the_platform() -> None:
    robot, model = robots.mobile_panda(), pin_model(robots.PANDA_URDF)
    arm = robots.panda()
    assert robot.n_joints == 10 and robot.n_platform == 3
    assert len(robot.test_points) == 2 + len(arm.test_points)
    rng = np.random.default_rng(3)
    for qa in random_q(arm, n=10, seed=4):
        x, y, yaw = rng.uniform(-2.0, 2.0, 3)
        platform = np.eye(4)
        platform[:2, :2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]
        platform[:2, 3] = x, y
        (tool,) = pin_poses(model, arm, qa, ["panda_hand_tcp"])
        q = np.concatenate([[x, y, yaw], qa])
        np.testing.assert_allclose(robot.fk(q), platform @ robots.PLATFORM_MOUNT @ tool, atol=1e-9)
        # The test points ride along: the arm's are the fixed Panda's, moved with the platform.
        arm_pts = arm.test_point_positions(qa)
        moved = (platform @ robots.PLATFORM_MOUNT)[:3, :3] @ arm_pts.T
        moved = moved.T + (platform @ robots.PLATFORM_MOUNT)[:3, 3]
        np.testing.assert_allclose(robot.test_point_positions(q)[2:], moved, atol=1e-9)


def _distance_to_polyline(p: np.ndarray, pts: np.ndarray) -> float:
    best = np.inf
    for a, b in itertools.pairwise(pts):
        s = np.clip(np.dot(p - a, b - a) / max(np.dot(b - a, b - a), 1e-12), 0.0, 1.0)
        best = min(best, float(np.linalg.norm(p - (a + s * (b - a)))))
    return best


@pytest.mark.parametrize("make", [robots.panda, robots.xarm7], ids=["panda", "xarm7"])
def test_test_points_sit_on_the_arm_and_leave_no_gap(make: Callable[[], RobotModel]) -> None:
    """Every point lies on the skeleton through the joint origins (within 5 cm, link offsets),
    and consecutive points are close enough that an obstacle point touching a 6 cm thick link
    between them is within d_min of one: gap < 2·√(d_min² − r²), in several configurations."""
    robot = make()
    for q in [robot.home, *random_q(robot, n=5, seed=7)]:
        skeleton = np.array([T[:3, 3] for T in robot.frames(q)])
        pts = robot.test_point_positions(q)
        for p, tp in zip(pts, robot.test_points, strict=True):
            assert _distance_to_polyline(p, skeleton) < 0.05, tp.link
        gaps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        d_min = min(tp.d_min for tp in robot.test_points)
        assert np.all(gaps < 2 * np.sqrt(d_min**2 - LINK_RADIUS**2)), gaps
        # The last point is at the flange or the tool.
        assert np.linalg.norm(pts[-1] - skeleton[-1]) < 1e-9


def test_missing_package_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    def missing(name: str) -> None:
        raise PackageNotFoundError(name)

    monkeypatch.setattr(ed, "distribution", missing)
    with pytest.raises(ed.MissingExtraError, match=r"pip install 'cnmpc\[robots\]'"):
        robots.panda()
    with pytest.raises(ImportError):  # also an ImportError, for code that expects one
        robots.xarm7()


def test_unknown_file_of_the_package_raises() -> None:
    with pytest.raises(ed.RobotModelError, match=r"example-robot-data has no file 'nope\.urdf'"):
        ed.example_robot_urdf("nope.urdf")
