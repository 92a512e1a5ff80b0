"""The DH presets and their symbolic kinematics against Pinocchio as an independent reference."""

from __future__ import annotations

import casadi as cs
import numpy as np
import pinocchio as pin
import pytest

from cnmpc.robot import RobotModel
from cnmpc.robot.urdf import bundled_urdf
from cnmpc.robots import PLATFORM_MOUNT, lwr4, mobile_lwr4

TOL = 1e-9
N_CONFIGS = 20
ARM_LINKS = [f"link{i}" for i in range(1, 8)]


def random_configs(robot: RobotModel, seed: int = 0) -> np.ndarray:
    """``N_CONFIGS`` configurations within the limits; unlimited joints in [-3, 3] (rad or m)."""
    rng = np.random.default_rng(seed)
    lo, hi = np.maximum(robot.q_min, -3.0), np.minimum(robot.q_max, 3.0)
    return rng.uniform(lo, hi, size=(N_CONFIGS, robot.n_joints))


def pin_poses(model: pin.Model, q: np.ndarray, frames: list[str]) -> list[np.ndarray]:
    """World poses (4×4) of Pinocchio body frames at Pinocchio configuration ``q``."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    return [data.oMf[model.getFrameId(f, pin.FrameType.BODY)].homogeneous for f in frames]


def assert_poses_close(ours: list[np.ndarray], ref: list[np.ndarray], names: list[str]) -> None:
    assert len(ours) == len(ref) == len(names)
    for T, R, name in zip(ours, ref, names, strict=True):
        np.testing.assert_allclose(T, R, atol=TOL, rtol=0, err_msg=f"frame {name}")


def mobile_pin_model() -> pin.Model:
    """Pinocchio model of the mobile LWR IV: PX, PY, RZ joints, then lwr4.urdf on the mount."""
    model = pin.Model()
    parent = 0
    for name, jm in (("base_x", pin.JointModelPX()), ("base_y", pin.JointModelPY())):
        parent = model.addJoint(parent, jm, pin.SE3.Identity(), name)
    yaw = model.addJoint(parent, pin.JointModelRZ(), pin.SE3.Identity(), "base_yaw")
    platform = model.addFrame(pin.Frame("platform", yaw, pin.SE3.Identity(), pin.FrameType.BODY))
    arm = pin.buildModelFromUrdf(str(bundled_urdf("lwr4")))
    return pin.appendModel(model, arm, platform, pin.SE3(PLATFORM_MOUNT))


def test_lwr4_every_link_frame_matches_pinocchio_urdf() -> None:
    robot = lwr4()
    model = pin.buildModelFromUrdf(str(bundled_urdf("lwr4")))
    assert model.nq == robot.n_joints == 7
    names = ["base_link", *ARM_LINKS, "link7"]
    for q in random_configs(robot):
        assert_poses_close(robot.frames(q), pin_poses(model, q, names), list(robot.link_names))


def test_mobile_lwr4_every_link_frame_matches_pinocchio() -> None:
    robot = mobile_lwr4()
    model = mobile_pin_model()
    assert model.nq == robot.n_joints == 10
    data = model.createData()
    for q in random_configs(robot, seed=1):
        pin.framesForwardKinematics(model, data, q)
        platform = [np.eye(4), *(data.oMi[j].homogeneous for j in (1, 2, 3))]
        arm = pin_poses(model, q, [*ARM_LINKS, "link7"])
        assert_poses_close(robot.frames(q), platform + arm, list(robot.link_names))


def test_lwr4_limits_and_names_in_the_urdf_match_the_preset() -> None:
    robot, ref = RobotModel.from_urdf(bundled_urdf("lwr4"), tip_link="link7"), lwr4()
    assert robot.name == "lwr4"
    assert robot.link_names == ref.link_names
    assert [j.name for j in robot.joints] == [j.name for j in ref.joints]
    np.testing.assert_allclose(robot.q_min, ref.q_min, rtol=0, atol=1e-15)
    np.testing.assert_allclose(robot.q_max, ref.q_max, rtol=0, atol=1e-15)
    np.testing.assert_allclose(robot.v_max, ref.v_max, rtol=0, atol=1e-15)


def test_from_urdf_lwr4_matches_dh_preset_and_pinocchio() -> None:
    robot, ref = RobotModel.from_urdf(bundled_urdf("lwr4"), tip_link="link7"), lwr4()
    model = pin.buildModelFromUrdf(str(bundled_urdf("lwr4")))
    names = ["base_link", *ARM_LINKS, "link7"]
    for q in random_configs(ref, seed=2):
        ours = robot.frames(q)
        assert_poses_close(ours, ref.frames(q), list(ref.link_names))
        assert_poses_close(ours, pin_poses(model, q, names), list(ref.link_names))
        np.testing.assert_allclose(
            robot.test_point_positions(q, ref.test_points), ref.test_point_positions(q), atol=TOL
        )


# -- symbolic kinematics vs finite differences of the numeric FK ---------------------------------
def central_difference(f, q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """Jacobian (m, n) of the flattened ``f(q)`` by central differences with step ``h``."""
    cols = []
    for i in range(q.size):
        dq = np.zeros_like(q)
        dq[i] = h
        cols.append((np.ravel(f(q + dq)) - np.ravel(f(q - dq))) / (2 * h))
    return np.stack(cols, axis=1)


def sym_jacobian(robot: RobotModel, expr_of_q) -> cs.Function:
    q = cs.SX.sym("q", robot.n_joints)
    expr = cs.vec(expr_of_q(q))  # column-major
    return cs.Function("J", [q], [cs.jacobian(expr, q)])


@pytest.mark.parametrize("make", [lwr4, mobile_lwr4], ids=["lwr4", "mobile_lwr4"])
def test_point_sym_jacobian_matches_finite_differences(make) -> None:
    robot = make()
    for k, p in enumerate(robot.test_points):
        J = sym_jacobian(robot, lambda q, p=p: robot.point_sym(q, p.link, p.offset))
        for q in random_configs(robot, seed=10 + k)[:4]:

            def point(x: np.ndarray, p=p) -> np.ndarray:
                T = robot.fk(x, p.link)
                return T[:3, :3] @ p.offset + T[:3, 3]

            np.testing.assert_allclose(
                np.array(J(q)),
                central_difference(point, q),
                atol=1e-6,
                rtol=0,
                err_msg=f"test point on {p.link}",
            )


@pytest.mark.parametrize("make", [lwr4, mobile_lwr4], ids=["lwr4", "mobile_lwr4"])
def test_frame_sym_jacobian_matches_finite_differences(make) -> None:
    robot = make()
    for link in robot.link_names[1:]:
        J = sym_jacobian(robot, lambda q, link=link: robot.frame_sym(q, link)[:3, :])
        for q in random_configs(robot, seed=30)[:3]:
            # cs.vec is column-major: flatten the 3×4 block of T the same way.
            fd = central_difference(lambda x, link=link: robot.fk(x, link)[:3, :].T, q)
            np.testing.assert_allclose(
                np.array(J(q)), fd, atol=1e-6, rtol=0, err_msg=f"frame {link}"
            )


def test_frame_sym_equals_numeric_fk() -> None:
    robot = mobile_lwr4()
    q_sym = cs.SX.sym("q", robot.n_joints)
    f = cs.Function("T", [q_sym], [robot.frame_sym(q_sym)])
    for q in random_configs(robot, seed=40)[:5]:
        np.testing.assert_allclose(np.array(f(q)), robot.fk(q), atol=TOL, rtol=0)
