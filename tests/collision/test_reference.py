"""Sphere distances never exceed the coal distances of the URDF meshes they cover."""

from __future__ import annotations

import numpy as np
import pytest

from cnmpc import robots
from cnmpc.collision.reference import MeshDistances
from cnmpc.errors import InputError
from cnmpc.robot.example_data import example_robot_urdf
from cnmpc.robot.link_owner import urdf_link_names


def _sphere_distance(robot, frames, links_a: str, links_b: str) -> float:
    """Smallest distance between the spheres on two link frames [m] (< 0: overlapping)."""
    W, r, link = [], [], []
    for s in robot.collision.spheres:
        T = frames[robot.link_index(s.link)]
        W.append(T[:3, :3] @ s.centre + T[:3, 3])
        r.append(s.radius)
        link.append(s.link)
    W, r, link = np.array(W), np.array(r), np.array(link)
    ia, ib = np.flatnonzero(link == links_a), np.flatnonzero(link == links_b)
    d = np.linalg.norm(W[ia, None] - W[None, ib], axis=2) - r[ia, None] - r[None, ib]
    return float(d.min())


@pytest.mark.parametrize(
    ("arm", "preset", "srdf"),
    [("panda_arm", robots.panda, robots.PANDA_SRDF), ("xarm_arm", robots.xarm7, robots.XARM7_SRDF)],
)
def test_sphere_distances_are_at_most_the_mesh_distances(
    arm: str, preset, srdf: str, request: pytest.FixtureRequest
) -> None:
    chain = request.getfixturevalue(arm).chain
    ref = MeshDistances(chain, example_robot_urdf(srdf))
    owner = urdf_link_names(chain.model, chain.link_frames, chain.link_names)
    robot = preset()
    rng = np.random.default_rng(3)
    touching = 0
    for _ in range(80):
        q = rng.uniform(robot.q_min, robot.q_max)
        frames = robot.frames(q)
        for d in ref.distances(q):
            spheres = _sphere_distance(robot, frames, owner[d.link1], owner[d.link2])
            assert spheres <= d.distance + 1e-9, (d, spheres)
            touching += d.distance <= 0
    assert touching > 0  # some samples do collide, so the ≤ 0 side is checked too


def test_the_panda_home_pose_is_clear_of_itself_on_the_meshes() -> None:
    ref = MeshDistances.from_urdf(
        example_robot_urdf(robots.PANDA_URDF),
        "panda_hand_tcp",
        srdf=example_robot_urdf(robots.PANDA_SRDF),
    )
    assert ref.min_distance(robots.PANDA_HOME).distance > 0.1


def test_the_mobile_reference_ignores_the_platform_and_finds_the_closest_step() -> None:
    arm, mobile = robots.mesh_reference("panda"), robots.mesh_reference("mobile-panda")
    q = robots.PANDA_HOME
    assert mobile.min_distance(np.r_[1.0, -2.0, 0.5, q]) == arm.min_distance(q)
    folded = q.copy()
    folded[3] = -0.1  # the elbow stretched: the hand moves away from the body
    run = np.array([q, folded, q])
    best, k = arm.min_along(run)
    assert best == min(arm.min_distance(x) for x in run) and best == arm.min_distance(run[k])
    with pytest.raises(InputError, match="mesh_reference"):
        robots.mesh_reference("lwr4")
