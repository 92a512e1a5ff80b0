"""Self-collision pairs: never on one or adjacent links; SRDF pairs; MoveIt-style sampling."""

from __future__ import annotations

import numpy as np
import pytest

from cnmpc import robots
from cnmpc.collision.build import urdf_spheres
from cnmpc.collision.pairs import choose_pairs, collision_model, sphere_centres
from cnmpc.collision.parts import PartSpheres
from cnmpc.collision.reference import MeshDistances
from cnmpc.collision.sphere import CollisionSphere
from cnmpc.collision.srdf import disabled_pairs, read_srdf
from cnmpc.errors import InputError
from cnmpc.robot import RobotModel
from cnmpc.robot.example_data import example_robot_urdf
from cnmpc.robot.link_owner import urdf_link_names

#: A planar arm of three 0.5 m links, joints within ±2.5 rad.
PLANAR = RobotModel.from_dh([(0.5, 0.0, 0.0, 0.0)] * 3, q_min=[-2.5] * 3, q_max=[2.5] * 3)


def _sphere(link: str, r: float, centre=(0.0, 0.0, 0.0)) -> CollisionSphere:
    return CollisionSphere(link, np.array(centre), r)


def test_sampling_leaves_out_always_never_and_default_pairs_and_keeps_the_rest() -> None:
    spheres = PartSpheres(
        (
            _sphere("base", 0.1),
            _sphere("link3", 0.1),  # the tip: reaches the base only when folded
            _sphere("link2", 0.01),  # the second elbow: ≥ 0.315 m from the base
            _sphere("link1", 3.0, (-0.5, 0.0, 0.0)),  # huge, always touches link3's
        ),
        ("base", "tip", "elbow", "huge"),
    )
    choice = choose_pairs(PLANAR, spheres, samples=3000)
    assert choice.checked == {frozenset(("base", "tip"))}
    assert choice.left_out[frozenset(("base", "elbow"))] == "never"
    assert choice.left_out[frozenset(("huge", "tip"))] == "default"  # at home q = 0 already
    assert choice.left_out[frozenset(("base", "huge"))] == "adjacent"
    far = PartSpheres(
        (_sphere("link1", 3.0, (-0.5, 0, 0)), _sphere("link3", 0.1, (0, 0, 5))), ("a", "b")
    )
    assert choose_pairs(PLANAR, far).left_out[frozenset(("a", "b"))] == "never"


def test_always_counts_the_fraction_of_samples_in_collision() -> None:
    spheres = PartSpheres((_sphere("base", 0.1), _sphere("link3", 0.1)), ("base", "tip"))
    tight = choose_pairs(PLANAR, spheres, samples=500, always=0.001)
    assert tight.left_out[frozenset(("base", "tip"))] == "always"
    with pytest.raises(InputError, match="always"):
        choose_pairs(PLANAR, spheres, always=1.5)
    with pytest.raises(InputError, match="samples"):
        choose_pairs(PLANAR, spheres, samples=0)


def test_sphere_centres_match_the_link_frames() -> None:
    robot = robots.lwr4()
    spheres = PartSpheres.of_links(robot.collision.spheres)
    Q = np.random.default_rng(0).uniform(robot.q_min, robot.q_max, (4, robot.n_joints))
    W = sphere_centres(robot, spheres, Q)
    for k, q in enumerate(Q):
        F = robot.frames(q)
        for i, s in enumerate(spheres.spheres):
            T = F[robot.link_index(s.link)]
            np.testing.assert_allclose(W[k, i], T[:3, :3] @ s.centre + T[:3, 3], atol=1e-12)


@pytest.mark.parametrize("preset", [robots.lwr4, robots.panda, robots.xarm7, robots.mobile_panda])
def test_no_pair_on_one_link_or_adjacent_links(preset) -> None:
    robot = preset()
    m = robot.collision
    for i, j in m.pairs:
        a, b = (min(robot.link_index(m.spheres[k].link), robot.n_joints) for k in (i, j))
        assert abs(a - b) >= 2, (m.spheres[i].link, m.spheres[j].link)


def test_panda_pairs_are_the_srdf_enabled_pairs_of_the_reference(panda_arm) -> None:
    srdf = example_robot_urdf(robots.PANDA_SRDF)
    ref = MeshDistances(panda_arm.chain, srdf)
    chain = panda_arm.chain
    spheres = urdf_spheres(chain).spheres
    modelled = urdf_link_names(chain.model, chain.link_frames, chain.link_names)
    choice = choose_pairs(robots.panda(), spheres, disabled_pairs(read_srdf(srdf), modelled))
    assert choice.checked == {frozenset(p) for p in ref.pairs}
    assert frozenset(("panda_link5", "panda_leftfinger")) in choice.checked
    assert choice.left_out[frozenset(("panda_hand", "panda_link5"))] == "srdf"
    model = collision_model(spheres, choice.checked)
    assert len(model.pairs) == len(robots.panda().collision.pairs)


def test_presets_start_clear_of_themselves() -> None:
    for preset in (
        robots.lwr4,
        robots.mobile_lwr4,
        robots.panda,
        robots.xarm7,
        robots.mobile_panda,
    ):
        robot = preset()
        m = robot.collision
        F = robot.frames(robot.home)
        W = np.array(
            [
                F[robot.link_index(s.link)][:3, :3] @ s.centre + F[robot.link_index(s.link)][:3, 3]
                for s in m.spheres
            ]
        )
        i, j = np.array(m.pairs).T
        gap = np.linalg.norm(W[i] - W[j], axis=1) - m.radii()[i] - m.radii()[j]
        assert gap.min() > 0.02, robot.name
