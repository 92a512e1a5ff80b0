"""RobotModel.collision: validated, carried onto a platform, loaded from URDFs."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from cnmpc import robots
from cnmpc.collision.handmade import box_spheres
from cnmpc.collision.sphere import CollisionModel, CollisionSphere
from cnmpc.errors import InputError, RobotModelError
from cnmpc.robot.example_data import example_robot_urdf
from cnmpc.robot.urdf import bundled_urdf, load_urdf


def _world(robot, q) -> np.ndarray:
    F = robot.frames(q)
    return np.array(
        [
            F[robot.link_index(s.link)][:3, :3] @ s.centre + F[robot.link_index(s.link)][:3, 3]
            for s in robot.collision.spheres
        ]
    )


def test_a_sphere_on_an_unknown_link_is_an_error_naming_it() -> None:
    bad = CollisionModel((CollisionSphere("gripper", np.zeros(3), 0.05),))
    with pytest.raises(RobotModelError, match="'gripper'"):
        dataclasses.replace(robots.lwr4(), collision=bad)
    with pytest.raises(RobotModelError, match="CollisionModel"):
        dataclasses.replace(robots.lwr4(), collision=[1, 2])


@pytest.mark.parametrize(
    ("arm", "mobile"), [(robots.lwr4, robots.mobile_lwr4), (robots.panda, robots.mobile_panda)]
)
def test_on_a_platform_arm_spheres_stay_put_and_the_platform_pairs_with_the_arm(
    arm, mobile
) -> None:
    fixed, moving = arm(), mobile()
    n_arm = len(fixed.collision.spheres)
    # Same world spheres at the arm's home with the platform at rest: the mount shifts them.
    world_fixed = _world(fixed, fixed.home) + robots.PLATFORM_MOUNT[:3, 3]
    np.testing.assert_allclose(_world(moving, moving.home)[:n_arm], world_fixed, atol=1e-12)
    assert moving.collision.pairs[: len(fixed.collision.pairs)] == fixed.collision.pairs
    platform = set(range(n_arm, len(moving.collision.spheres)))
    partners = {
        moving.collision.spheres[i].link for i, j in moving.collision.pairs if j in platform
    }
    first = moving.joints[3].link
    arm_links = {s.link for s in fixed.collision.spheres} - {"base", first}
    assert partners == arm_links


def test_box_spheres_cover_the_box_and_reach_out_as_documented() -> None:
    size, centre = (1.2, 0.7, 0.7), (0.0, 0.0, 0.35)
    spheres = box_spheres("platform", size, centre, (4, 2, 2))
    rng = np.random.default_rng(0)
    pts = rng.uniform(-0.5, 0.5, (20000, 3)) * size + centre
    corners = np.array([[x, y, z] for x in (-0.6, 0.6) for y in (-0.35, 0.35) for z in (0.0, 0.7)])
    c = np.array([s.centre for s in spheres])
    r = np.array([s.radius for s in spheres])
    for p in (pts, corners):
        assert np.max(np.min(np.linalg.norm(p[:, None] - c[None], axis=2) - r, axis=1)) <= 1e-9
    reach = max(np.max(c + r[:, None], axis=0) - (np.array(centre) + np.array(size) / 2))
    assert reach == pytest.approx(np.linalg.norm([0.3, 0.35, 0.35]) / 2 - 0.15)


def test_urdf_without_collision_geometry_has_no_model_and_can_be_asked_for_none() -> None:
    assert load_urdf(bundled_urdf("lwr4"), tip_link="link7").collision is None
    assert robots.panda().collision is not None
    panda = load_urdf(
        example_robot_urdf(robots.PANDA_URDF), tip_link="panda_hand_tcp", collision=False
    )
    assert panda.collision is None


def test_a_missing_collision_mesh_warns_and_leaves_no_model(tmp_path: Path) -> None:
    urdf = tmp_path / "r.urdf"
    urdf.write_text(
        '<robot name="r"><link name="a"><collision><geometry><mesh filename="gone.stl"/>'
        '</geometry></collision></link><link name="b"/><joint name="j" type="revolute">'
        '<parent link="a"/><child link="b"/><axis xyz="0 0 1"/>'
        '<limit lower="-1" upper="1" velocity="1" effort="1"/></joint></robot>'
    )
    with pytest.warns(UserWarning, match="no collision model"):
        robot = load_urdf(urdf, tip_link="b", visuals=False)
    assert robot.collision is None


def test_a_chain_from_a_middle_link_drops_the_links_above_it_and_their_srdf_pairs() -> None:
    urdf = example_robot_urdf(robots.XARM7_URDF)
    srdf = example_robot_urdf(robots.XARM7_SRDF)
    robot = load_urdf(urdf, tip_link="link7", base_link="link2", srdf=srdf, visuals=False)
    links = {s.link for s in robot.collision.spheres}
    assert "base" in links and "link3" in links  # link2's geometry rides on our base
    full = robots.xarm7().collision
    assert len(robot.collision.spheres) == len(full.spheres) - sum(
        s.link in ("base", "link1") for s in full.spheres
    )


def test_a_bad_collision_tolerance_is_an_error_naming_it() -> None:
    with pytest.raises(InputError, match="collision_tolerance"):
        load_urdf(bundled_urdf("lwr4"), tip_link="link7", collision_tolerance=0.0)


def test_platform_spheres_must_be_on_the_platform() -> None:
    wrong = (CollisionSphere("base", np.zeros(3), 0.3),)
    with pytest.raises(RobotModelError, match=r"platform_spheres.*'platform'"):
        robots.lwr4().with_omni_base(robots.PLATFORM_MOUNT, platform_spheres=wrong)
