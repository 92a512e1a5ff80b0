"""URDF visuals in the robot model, checked against Pinocchio's own geometry placements."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from cnmpc import robots
from cnmpc.robot import RobotModel
from cnmpc.robot.urdf import load_urdf

# A base box (coloured), a cylinder on the revolute joint's link, a mesh (relative path,
# scaled, coloured) and a sphere on a link fixed to it, a mesh after a prismatic joint, and a
# box on a side link hanging off the chain through a revolute joint outside it.
URDF = """<robot name="probe">
  <material name="red"><color rgba="1 0 0 1"/></material>
  <link name="root"><visual><origin xyz="0 0 0.05"/><geometry><box size="0.2 0.3 0.1"/>
    </geometry><material name="red"/></visual></link>
  <joint name="j1" type="revolute"><parent link="root"/><child link="l1"/>
    <origin xyz="0 0 0.1" rpy="0.3 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" velocity="1" effort="1"/></joint>
  <link name="l1"><visual><origin xyz="0 0 0.1" rpy="0 0.2 0"/>
    <geometry><cylinder radius="0.04" length="0.2"/></geometry></visual></link>
  <joint name="f" type="fixed"><parent link="l1"/><child link="l1b"/>
    <origin xyz="0.1 0 0.2" rpy="0 0 0.5"/></joint>
  <link name="l1b">
    <visual><origin xyz="0.01 0 0" rpy="0.1 0.2 0.3"/>
      <geometry><mesh filename="meshes/cube.stl" scale="2 1 1"/></geometry>
      <material name="green"><color rgba="0 1 0 0.5"/></material></visual>
    <visual><geometry><sphere radius="0.03"/></geometry></visual></link>
  <joint name="side" type="revolute"><parent link="l1b"/><child link="side_link"/>
    <origin xyz="0 0.1 0"/><axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" velocity="1" effort="1"/></joint>
  <link name="side_link"><visual><origin xyz="0 0 0.02"/><geometry><box size="0.01 0.02 0.03"/>
    </geometry></visual></link>
  <joint name="j2" type="prismatic"><parent link="l1b"/><child link="l2"/>
    <origin xyz="0 0 0.1" rpy="0 0.4 0"/><axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" velocity="1" effort="1"/></joint>
  <link name="l2"><visual><origin xyz="0 0 0.03"/>
    <geometry><mesh filename="meshes/cube.stl"/></geometry></visual></link>
</robot>
"""


def _probe(tmp_path: Path, urdf: str = URDF) -> Path:
    import trimesh

    (tmp_path / "meshes").mkdir()
    trimesh.creation.box((0.1, 0.1, 0.1)).export(tmp_path / "meshes" / "cube.stl")
    path = tmp_path / "probe.urdf"
    path.write_text(urdf)
    return path


def _pinocchio_poses(
    robot: RobotModel, urdf: Path, dirs: list[str], base: str, q: np.ndarray
) -> list[np.ndarray]:
    """Pinocchio's world poses of every visual geometry (relative to ``base``) at our ``q``,
    joints outside our chain at their neutral positions."""
    model = pin.buildModelFromUrdf(str(urdf))
    geom = pin.buildGeomFromUrdf(model, str(urdf), pin.GeometryType.VISUAL, package_dirs=dirs)
    qp = pin.neutral(model)
    for qi, joint in zip(q, robot.joints, strict=True):
        qp[model.idx_qs[model.getJointId(joint.name)]] = qi
    data, gdata = model.createData(), geom.createData()
    pin.framesForwardKinematics(model, data, qp)
    pin.updateGeometryPlacements(model, data, geom, gdata)
    inv = data.oMf[model.getFrameId(base)].inverse()
    return [(inv * oMg).homogeneous for oMg in gdata.oMg]


def _our_poses(robot: RobotModel, q: np.ndarray) -> list[np.ndarray]:
    frames = robot.frames(q)
    return [frames[robot.link_index(v.link)] @ v.origin for v in robot.visuals]


def test_panda_visuals_sit_where_pinocchio_puts_them() -> None:
    from cnmpc.robot.example_data import example_robot_urdf, robots_dir

    robot = robots.panda()
    assert [v.path.name for v in robot.visuals] == [
        *(f"link{i}.dae" for i in range(8)),
        "hand.dae",
        "finger.dae",
        "finger.dae",
    ]
    assert all(v.kind == "mesh" and v.path.is_file() for v in robot.visuals)
    assert {v.link for v in robot.visuals[-3:]} == {"panda_link7"}  # hand, fingers: rigid there
    urdf = example_robot_urdf(robots.PANDA_URDF)
    share = str(robots_dir().parents[1])  # package://example-robot-data/... lives here
    rng = np.random.default_rng(7)
    for _ in range(3):
        q = rng.uniform(robot.q_min, robot.q_max)
        ref = _pinocchio_poses(robot, urdf, [share], "panda_link0", q)
        np.testing.assert_allclose(_our_poses(robot, q), ref, atol=1e-12)


def test_primitives_colours_fixed_joints_and_side_links(tmp_path: Path) -> None:
    urdf = _probe(tmp_path)
    robot = load_urdf(urdf, tip_link="l2")
    kinds = [(v.link, v.kind) for v in robot.visuals]
    assert kinds == [
        ("base", "box"),
        ("l1", "cylinder"),
        ("l1", "mesh"),  # l1b is fixed to l1: merged
        ("l1", "sphere"),
        ("l2", "mesh"),
        ("l1", "box"),  # side_link, frozen at its joint's zero (Pinocchio's order)
    ]
    box, cyl, mesh, sphere, last, _ = robot.visuals
    assert box.size == pytest.approx((0.2, 0.3, 0.1)) and box.rgba == (1.0, 0.0, 0.0, 1.0)
    assert cyl.size == pytest.approx((0.04, 0.2)) and cyl.rgba is None
    assert sphere.size == pytest.approx((0.03,))
    assert mesh.scale == (2.0, 1.0, 1.0) and mesh.rgba == (0.0, 1.0, 0.0, 0.5)
    assert mesh.path.resolve() == (tmp_path / "meshes" / "cube.stl").resolve()
    assert last.path.is_file() and last.scale == (1.0, 1.0, 1.0)
    rng = np.random.default_rng(3)
    for _ in range(3):
        q = rng.uniform(robot.q_min, robot.q_max)
        ref = _pinocchio_poses(robot, urdf, [str(tmp_path)], "root", q)
        np.testing.assert_allclose(_our_poses(robot, q), ref, atol=1e-12)


def test_visuals_ride_on_the_mobile_platform(tmp_path: Path) -> None:
    robot = load_urdf(_probe(tmp_path), tip_link="l2")
    mount = np.eye(4)
    mount[:3, 3] = [0.3, 0.1, 0.7]
    mobile = robot.with_omni_base(mount)
    assert len(mobile.visuals) == len(robot.visuals)
    assert mobile.visuals[0].link == "platform"
    q_arm = np.array([0.4, 0.2])
    yaw = 0.8
    platform = np.eye(4)
    platform[:2, :2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]
    platform[:3, 3] = [1.0, -2.0, 0.0]
    ours = _our_poses(mobile, np.array([1.0, -2.0, yaw, *q_arm]))
    fixed = [platform @ mount @ T for T in _our_poses(robot, q_arm)]
    np.testing.assert_allclose(ours, fixed, atol=1e-12)


def test_a_missing_mesh_warns_and_keeps_the_kinematics(tmp_path: Path) -> None:
    urdf = _probe(tmp_path, URDF.replace("meshes/cube.stl", "meshes/gone.stl"))
    with pytest.warns(UserWarning, match="gone.stl"):
        robot = load_urdf(urdf, tip_link="l2")
    assert robot.visuals == () and robot.n_joints == 2
    assert load_urdf(urdf, tip_link="l2", visuals=False).visuals == ()
