"""cnmpc.robot.urdf: chains read from URDF files, checked against Pinocchio."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from cnmpc.errors import InputError, RobotModelError
from cnmpc.robot import JointKind, RobotModel, TestPoint
from cnmpc.robot.urdf import bundled_urdf, load_urdf

TOL = 1e-9
BODY = pin.FrameType.BODY

# world -> slider (prismatic x) -> tilt (revolute about 0.6 0 0.8) -> mid (fixed) -> spin
# (continuous about y) -> wrist (revolute about -z, no velocity) -> flange (fixed) -> tip,
# and a side branch from "tilt" that is not on the chain to the tip.
TEST_URDF = """<?xml version="1.0"?>
<robot name="testbot">
  <link name="world"/> <link name="slider"/> <link name="tilt"/> <link name="mid"/>
  <link name="spin"/> <link name="wrist"/> <link name="flange"/> <link name="side"/>
  <joint name="j_slide" type="prismatic">
    <parent link="world"/> <child link="slider"/>
    <origin xyz="0.1 -0.2 0.3" rpy="0.1 0.2 0.3"/> <axis xyz="1 0 0"/>
    <limit lower="-0.5" upper="0.7" velocity="0.3" effort="10"/>
  </joint>
  <joint name="j_tilt" type="revolute">
    <parent link="slider"/> <child link="tilt"/>
    <origin xyz="0 0.3 0.05" rpy="0 0 0.5"/> <axis xyz="0.6 0 0.8"/>
    <limit lower="-1.2" upper="2.1" velocity="1.5" effort="10"/>
  </joint>
  <joint name="f_mid" type="fixed">
    <parent link="tilt"/> <child link="mid"/> <origin xyz="0 0 0.4" rpy="0.3 -0.2 0.1"/>
  </joint>
  <joint name="j_spin" type="continuous">
    <parent link="mid"/> <child link="spin"/>
    <origin xyz="0.2 0 0" rpy="0 0.4 0"/> <axis xyz="0 1 0"/>
    <limit velocity="2.5" effort="10"/>
  </joint>
  <joint name="j_wrist" type="revolute">
    <parent link="spin"/> <child link="wrist"/>
    <origin xyz="0.15 0.05 0" rpy="-0.7 0 0.2"/> <axis xyz="0 0 -1"/>
    <limit lower="-2" upper="1" velocity="0" effort="10"/>
  </joint>
  <joint name="f_flange" type="fixed">
    <parent link="wrist"/> <child link="flange"/> <origin xyz="0 0.02 0.1" rpy="0 0 1"/>
  </joint>
  <joint name="f_side" type="fixed">
    <parent link="tilt"/> <child link="side"/> <origin xyz="0.3 0 0" rpy="0 0 0"/>
  </joint>
</robot>
"""
CHAIN_LINKS = ["slider", "tilt", "spin", "wrist"]


@pytest.fixture
def test_urdf(tmp_path: Path) -> Path:
    path = tmp_path / "testbot.urdf"
    path.write_text(TEST_URDF)
    return path


def write(tmp_path: Path, text: str, name: str = "robot.urdf") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def pin_q(model: pin.Model, robot: RobotModel, q: np.ndarray) -> np.ndarray:
    """Pinocchio configuration for our ``q``: continuous joints as (cos q, sin q)."""
    qp = pin.neutral(model)
    for j, qi in zip(robot.joints, q, strict=True):
        jid = model.getJointId(j.name)
        i = model.idx_qs[jid]
        if model.nqs[jid] == 2:
            qp[i : i + 2] = np.cos(qi), np.sin(qi)
        else:
            qp[i] = qi
    return qp


def pin_frames(model: pin.Model, qp: np.ndarray, links: list[str]) -> list[np.ndarray]:
    """World poses (4×4) of URDF links at Pinocchio configuration ``qp``."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, qp)
    return [data.oMf[model.getFrameId(name, BODY)].homogeneous for name in links]


def random_configs(robot: RobotModel, seed: int = 0, n: int = 20) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo, hi = np.maximum(robot.q_min, -3.0), np.minimum(robot.q_max, 3.0)
    return rng.uniform(lo, hi, size=(n, robot.n_joints))


def test_fk_of_every_link_matches_pinocchio(test_urdf: Path) -> None:
    robot = load_urdf(test_urdf, tip_link="flange")
    model = pin.buildModelFromUrdf(str(test_urdf))
    assert robot.link_names == ("base", *CHAIN_LINKS, "tool")
    for q in random_configs(robot):
        ref = pin_frames(model, pin_q(model, robot, q), ["world", *CHAIN_LINKS, "flange"])
        for T, R, name in zip(robot.frames(q), ref, robot.link_names, strict=True):
            np.testing.assert_allclose(T, R, atol=TOL, rtol=0, err_msg=f"frame {name}")


def test_joint_kinds_axes_limits_and_velocities(test_urdf: Path) -> None:
    robot = load_urdf(test_urdf, tip_link="flange", v_max_default=0.7)
    slide, tilt, spin, wrist = robot.joints
    assert [j.name for j in robot.joints] == ["j_slide", "j_tilt", "j_spin", "j_wrist"]
    assert [j.kind for j in robot.joints] == [JointKind.PRISMATIC] + [JointKind.REVOLUTE] * 3
    axes = [(1, 0, 0), (0.6, 0, 0.8), (0, 1, 0), (0, 0, -1)]
    for j, axis in zip(robot.joints, axes, strict=True):
        np.testing.assert_allclose(j.axis, axis, atol=1e-12)
        np.testing.assert_allclose(j.post, np.eye(4), atol=1e-15)
    assert (slide.lower, slide.upper, slide.velocity) == (-0.5, 0.7, 0.3)
    assert (tilt.lower, tilt.upper, tilt.velocity) == (-1.2, 2.1, 1.5)
    assert (spin.lower, spin.upper, spin.velocity) == (-np.inf, np.inf, 2.5)  # continuous
    assert (wrist.lower, wrist.upper, wrist.velocity) == (-2.0, 1.0, 0.7)  # velocity 0 -> default


def test_placements_fold_fixed_joints_and_tool_is_fixed_tail(test_urdf: Path) -> None:
    robot = load_urdf(test_urdf, tip_link="flange")
    model = pin.buildModelFromUrdf(str(test_urdf))
    ref = pin_frames(model, pin.neutral(model), ["tilt", "mid", "spin", "wrist", "flange"])
    tilt, _, spin, wrist, flange = ref
    # the fixed joint "f_mid" is part of j_spin's placement; "f_flange" is the tool
    np.testing.assert_allclose(robot.joints[2].placement, np.linalg.inv(tilt) @ spin, atol=TOL)
    np.testing.assert_allclose(robot.tool, np.linalg.inv(wrist) @ flange, atol=TOL)


def test_tip_link_of_a_moving_joint_has_identity_tool(test_urdf: Path) -> None:
    robot = load_urdf(test_urdf, tip_link="spin")
    assert robot.n_joints == 3
    np.testing.assert_allclose(robot.tool, np.eye(4), atol=1e-15)


def test_base_link_option_matches_relative_pinocchio_pose(test_urdf: Path) -> None:
    robot = load_urdf(test_urdf, tip_link="flange", base_link="mid")
    model = pin.buildModelFromUrdf(str(test_urdf))
    assert [j.name for j in robot.joints] == ["j_spin", "j_wrist"]
    rng = np.random.default_rng(5)
    for q in random_configs(robot, seed=6):
        qp = pin_q(model, robot, q)
        qp[model.idx_qs[model.getJointId("j_slide")]] = rng.uniform(-0.5, 0.7)
        qp[model.idx_qs[model.getJointId("j_tilt")]] = rng.uniform(-1.2, 2.1)
        base, spin, wrist, tip = pin_frames(model, qp, ["mid", "spin", "wrist", "flange"])
        inv_base = np.linalg.inv(base)
        for T, R in zip(robot.frames(q), [base, spin, wrist, tip], strict=True):
            np.testing.assert_allclose(T, inv_base @ R, atol=TOL, rtol=0)


def test_from_urdf_passes_options(test_urdf: Path) -> None:
    point = TestPoint("tilt", np.array([0.0, 0.0, 0.1]), 0.2, 0.1)
    robot = RobotModel.from_urdf(
        test_urdf, "flange", name="tb", home=[0.1, 0.2, 0.3, 0.4], test_points=[point]
    )
    assert robot.name == "tb"
    np.testing.assert_allclose(robot.home, [0.1, 0.2, 0.3, 0.4])
    assert robot.test_points == (point,)
    assert load_urdf(test_urdf, tip_link="flange").name == "testbot"


def test_links_named_base_or_tool_are_renamed(tmp_path: Path) -> None:
    text = """<robot name="clash">
      <link name="root"/> <link name="base"/> <link name="tool"/> <link name="urdf_tool"/>
      <joint name="a" type="revolute"><parent link="root"/><child link="base"/>
        <axis xyz="0 0 1"/><limit lower="-1" upper="1" velocity="1" effort="1"/></joint>
      <joint name="b" type="prismatic"><parent link="base"/><child link="tool"/>
        <origin xyz="0 0 0.5"/><axis xyz="0 0 1"/>
        <limit lower="0" upper="0.2" velocity="0.1" effort="1"/></joint>
      <joint name="c" type="fixed"><parent link="tool"/><child link="urdf_tool"/></joint>
    </robot>"""
    robot = load_urdf(write(tmp_path, text), tip_link="urdf_tool")
    assert robot.link_names == ("base", "urdf_base", "urdf_urdf_tool", "tool")
    np.testing.assert_allclose(robot.fk([0.3, 0.1])[:3, 3], [0, 0, 0.6], atol=1e-12)


def test_bundled_lwr4_urdf_exists_and_unknown_name_raises() -> None:
    assert bundled_urdf("lwr4").name == "lwr4.urdf"
    with pytest.raises(RobotModelError, match="nope"):
        bundled_urdf("nope")


# -- errors --------------------------------------------------------------------------------------
def assert_model_error(excinfo: pytest.ExceptionInfo, *needles: str) -> None:
    err = excinfo.value
    assert isinstance(err, RobotModelError)
    assert isinstance(err, InputError)
    assert isinstance(err, ValueError)
    assert "\n" not in str(err)
    for needle in needles:
        assert needle in str(err)


def test_missing_file_raises(tmp_path: Path) -> None:
    missing = tmp_path / "missing.urdf"
    with pytest.raises(RobotModelError) as excinfo:
        load_urdf(missing, tip_link="x")
    assert_model_error(excinfo, "missing.urdf", "does not exist")


def test_directory_raises(tmp_path: Path) -> None:
    with pytest.raises(RobotModelError) as excinfo:
        load_urdf(tmp_path, tip_link="x")
    assert_model_error(excinfo, str(tmp_path))


@pytest.mark.parametrize(
    "text", ['<robot name="x"><link name="a"/', "hello, not xml", "<robot><link/></robot>"]
)
def test_malformed_urdf_raises(tmp_path: Path, text: str) -> None:
    path = write(tmp_path, text, "bad.urdf")
    with pytest.raises(RobotModelError) as excinfo:
        load_urdf(path, tip_link="a")
    assert_model_error(excinfo, "bad.urdf", "not a valid URDF")


def test_unknown_tip_link_raises_and_lists_links(test_urdf: Path) -> None:
    with pytest.raises(RobotModelError) as excinfo:
        load_urdf(test_urdf, tip_link="hand")
    assert_model_error(excinfo, "'hand'", "tip_link", "flange", "slider")


def test_unknown_base_link_raises(test_urdf: Path) -> None:
    with pytest.raises(RobotModelError) as excinfo:
        load_urdf(test_urdf, tip_link="flange", base_link="floor")
    assert_model_error(excinfo, "'floor'", "base_link")


def test_base_link_not_an_ancestor_raises(test_urdf: Path) -> None:
    with pytest.raises(RobotModelError) as excinfo:
        load_urdf(test_urdf, tip_link="flange", base_link="side")
    assert_model_error(excinfo, "'side'", "not an ancestor", "'flange'")


def test_no_moving_joint_raises(test_urdf: Path) -> None:
    for base, tip in (("tilt", "mid"), ("wrist", "wrist")):
        with pytest.raises(RobotModelError) as excinfo:
            load_urdf(test_urdf, tip_link=tip, base_link=base)
        assert_model_error(excinfo, f"{base!r}", f"{tip!r}", "no moving joint")


@pytest.mark.parametrize(
    ("joint", "label"),
    [
        ('<joint name="bad" type="floating">', "floating"),
        ('<joint name="bad" type="planar"><axis xyz="0 0 1"/>', "planar"),
    ],
)
def test_unsupported_joint_type_raises(tmp_path: Path, joint: str, label: str) -> None:
    text = f"""<robot name="u"><link name="a"/><link name="b"/>
      {joint}<parent link="a"/><child link="b"/></joint></robot>"""
    with pytest.raises(RobotModelError) as excinfo:
        load_urdf(write(tmp_path, text), tip_link="b")
    assert_model_error(excinfo, "'bad'", label, "revolute")


def test_mimic_joint_raises(tmp_path: Path) -> None:
    limit = '<axis xyz="0 0 1"/><limit lower="-1" upper="1" velocity="1" effort="1"/>'
    text = f"""<robot name="m"><link name="a"/><link name="b"/><link name="c"/>
      <joint name="lead" type="revolute"><parent link="a"/><child link="b"/>{limit}</joint>
      <joint name="follow" type="revolute"><parent link="b"/><child link="c"/>{limit}
        <mimic joint="lead" multiplier="2"/></joint></robot>"""
    with pytest.raises(RobotModelError) as excinfo:
        load_urdf(write(tmp_path, text), tip_link="c")
    assert_model_error(excinfo, "'follow'", "mimic")
    assert load_urdf(write(tmp_path, text), tip_link="b").n_joints == 1


def test_bad_v_max_default_raises(test_urdf: Path) -> None:
    with pytest.raises(InputError, match="v_max_default"):
        load_urdf(test_urdf, tip_link="flange", v_max_default=0.0)
