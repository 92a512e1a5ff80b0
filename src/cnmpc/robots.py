"""Robot presets of the paper: the KUKA LWR IV, fixed and on an omnidirectional platform.

Each has a collision model (:mod:`cnmpc.collision`): the Panda's and xArm 7's spheres are fitted
to their URDF collision meshes, pairs from their SRDFs; the LWR IV's and the platform's are
hand-made (:mod:`cnmpc.collision.handmade`), the LWR IV's pairs sampled.
"""

from __future__ import annotations

import functools
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from cnmpc.collision.handmade import box_spheres, lwr4_spheres
from cnmpc.collision.pairs import sampled_model
from cnmpc.collision.parts import PartSpheres
from cnmpc.collision.sphere import CollisionModel, CollisionSphere
from cnmpc.errors import InputError
from cnmpc.robot import RobotModel, TestPoint
from cnmpc.robot import transforms as tf

if TYPE_CHECKING:
    from cnmpc.collision.reference import MeshDistances

#: LWR IV standard DH (a, alpha, d, theta): 0.3105 m base to axis 2, 0.078 m to the flange.
LWR4_DH = (
    (0.0, np.pi / 2, 0.3105, 0.0),
    (0.0, -np.pi / 2, 0.0, 0.0),
    (0.0, -np.pi / 2, 0.40, 0.0),
    (0.0, np.pi / 2, 0.0, 0.0),
    (0.0, np.pi / 2, 0.39, 0.0),
    (0.0, -np.pi / 2, 0.0, 0.0),
    (0.0, 0.0, 0.078, 0.0),
)
LWR4_Q_MAX = np.deg2rad([170, 120, 170, 120, 170, 120, 170])
LWR4_V_MAX = np.deg2rad([110, 110, 128, 128, 204, 184, 184])
#: KUKA publishes no acceleration or jerk limits for the LWR IV. A conservative choice: the
#: smallest of Franka's per-joint limits for the Panda, an arm of the same size and payload
#: class (7.5 rad/s², 3750 rad/s³), for every joint.
LWR4_A_MAX = np.full(7, 7.5)
LWR4_J_MAX = np.full(7, 3750.0)

#: OmniRob platform, not published in the paper: a 1.2 × 0.7 × 0.7 m box (x × y × z) whose
#: frame sits on the floor at its centre; the arm stands on its top, 0.35 m ahead of the centre.
PLATFORM_SIZE = (1.2, 0.7, 0.7)
PLATFORM_MOUNT = tf.translation([0.35, 0.0, 0.7])
#: Platform limits (none published for the OmniRob): 0.8 m/s and 1.0 rad/s as in the paper's
#: runs; 1.0 m/s² and 20 m/s³ per translation axis, 1.5 rad/s² and 30 rad/s³ in yaw, gentle
#: values for a ~250 kg omnidirectional base carrying an arm (these let the stream reach up to
#: 0.05 m/s and 0.075 rad/s more per 0.1 s sample).
PLATFORM_LIMITS = {
    "v_xy": 0.8,
    "v_yaw": 1.0,
    "a_xy": 1.0,
    "a_yaw": 1.5,
    "j_xy": 20.0,
    "j_yaw": 30.0,
}
#: The box is covered by 4 × 2 × 2 spheres of radius 0.296 m, one per 0.3 × 0.35 × 0.35 m cell;
#: they reach at most 0.15 m beyond its faces.
PLATFORM_CELLS = (4, 2, 2)


def lwr4_test_points(d_min: float = 0.2, c: float = 0.1) -> tuple[TestPoint, ...]:
    """Eight points along the LWR IV, from the base column to the flange (paper Fig. 1)."""
    spec = (
        ("base", (0.0, 0.0, 0.15)),
        ("link1", (0.0, 0.0, 0.0)),  # shoulder (axis 2)
        ("link2", (0.0, 0.0, 0.2)),  # upper arm
        ("link3", (0.0, 0.0, 0.0)),  # elbow (axis 4)
        ("link4", (0.0, 0.0, 0.2)),  # forearm
        ("link5", (0.0, 0.0, 0.0)),  # wrist (axis 6)
        ("link7", (0.0, 0.0, 0.0)),  # flange
        ("link7", (0.0, 0.0, 0.12)),  # tool
    )
    return _points(spec, d_min, c)


def lwr4(*, home: np.ndarray | None = None) -> RobotModel:
    """7-DoF KUKA LWR IV on a fixed base, with eight test points of d_min 0.2 m."""
    robot = RobotModel.from_dh(
        LWR4_DH,
        q_min=-LWR4_Q_MAX,
        q_max=LWR4_Q_MAX,
        v_max=LWR4_V_MAX,
        a_max=LWR4_A_MAX,
        j_max=LWR4_J_MAX,
        home=home,
        name="lwr4",
        test_points=lwr4_test_points(),
    )
    return replace(robot, collision=_lwr4_collision(tuple(robot.home)))


@functools.cache
def _lwr4_collision(home: tuple[float, ...]) -> CollisionModel:
    """The LWR IV's hand-made spheres, pairs sampled (once per home configuration)."""
    robot = RobotModel.from_dh(LWR4_DH, q_min=-LWR4_Q_MAX, q_max=LWR4_Q_MAX, home=home)
    return sampled_model(robot, PartSpheres.of_links(lwr4_spheres()))


def mobile_lwr4() -> RobotModel:
    """10-DoF mobile manipulator: prismatic x, y and revolute yaw, then the LWR IV on top.

    Two platform test points (d_min 0.6 m, c = 1.0) at the front and back of the box, and the
    eight arm points (d_min 0.2 m, c = 0.1), as in the paper's Fig. 2. Platform limits:
    :data:`PLATFORM_LIMITS`.
    """
    return lwr4().with_omni_base(
        PLATFORM_MOUNT,
        platform_points=_omni_platform_points(),
        platform_spheres=omni_platform_spheres(),
        name="mobile-lwr4",
        **PLATFORM_LIMITS,
    )


def omni_platform_spheres() -> tuple[CollisionSphere, ...]:
    """Spheres covering the OmniRob box (:data:`PLATFORM_SIZE`, :data:`PLATFORM_CELLS`)."""
    centre = (0.0, 0.0, PLATFORM_SIZE[2] / 2)
    return box_spheres("platform", PLATFORM_SIZE, centre, PLATFORM_CELLS)


def _points(
    spec: tuple[tuple[str, tuple[float, float, float]], ...], d_min: float, c: float
) -> tuple[TestPoint, ...]:
    """Test points from (link, offset [m]) pairs, all with ``d_min`` [m] and weight ``c``."""
    return tuple(TestPoint(link, np.array(offset), d_min, c) for link, offset in spec)


def _omni_platform_points() -> tuple[TestPoint, ...]:
    """The OmniRob box's two test points (d_min 0.6 m, c = 1.0), front and back."""
    return (
        TestPoint("platform", np.array([0.3, 0.0, 0.35]), 0.6, 1.0),
        TestPoint("platform", np.array([-0.3, 0.0, 0.35]), 0.6, 1.0),
    )


# -- robots of the optional example-robot-data package (pip install 'cnmpc[robots]') ----------
PANDA_URDF = "panda_description/urdf/panda.urdf"
PANDA_SRDF = "panda_description/srdf/panda.srdf"
#: Franka's "ready" configuration, mid-range in every joint (q = 0 violates joint 4's limits).
PANDA_HOME = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])
#: Franka's published joint limits for the Panda ("Robot and interface specifications").
PANDA_A_MAX = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])  # [rad/s²]
PANDA_J_MAX = np.array([7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0])  # [rad/s³]
XARM7_URDF = "xarm_description/urdf/xarm7.urdf"
XARM7_SRDF = "xarm_description/srdf/xarm7.srdf"
#: xArm 7 with the forearm level and the flange pointing down (q = 0 folds the forearm down).
XARM7_HOME = np.array([0.0, 0.0, 0.0, np.pi / 2, 0.0, np.pi / 2, 0.0])
#: UFACTORY's joint-motion maxima for the xArm series: 1146 °/s² and 28647 °/s³.
XARM7_A_MAX = np.full(7, 20.0)  # [rad/s²]
XARM7_J_MAX = np.full(7, 500.0)  # [rad/s³]


def panda_test_points(d_min: float = 0.15, c: float = 0.1) -> tuple[TestPoint, ...]:
    """Nine points along the Panda (URDF link frames): the base column, shoulder, the middle
    of the 0.316 m upper arm, elbow, the middle of the 0.384 m forearm, wrist, flange, hand and
    finger tips (the tool frame is the hand's TCP, 0.1034 m beyond the hand flange)."""
    spec = (
        ("base", (0.0, 0.0, 0.15)),
        ("panda_link2", (0.0, 0.0, 0.0)),  # shoulder, 0.333 m above the base
        ("panda_link2", (0.0, -0.158, 0.0)),  # upper arm
        ("panda_link4", (0.0, 0.0, 0.0)),  # elbow
        ("panda_link4", (-0.041, 0.192, 0.0)),  # forearm
        ("panda_link5", (0.0, 0.0, 0.0)),  # wrist
        ("panda_link7", (0.0, 0.0, 0.0)),  # flange
        ("tool", (0.0, 0.0, -0.06)),  # hand
        ("tool", (0.0, 0.0, 0.0)),  # finger tips
    )
    return _points(spec, d_min, c)


def panda(*, home: np.ndarray | None = None) -> RobotModel:
    """7-DoF Franka Emika Panda from example-robot-data's URDF; tool frame ``panda_hand_tcp``.

    Needs ``pip install 'cnmpc[robots]'``; home defaults to Franka's ready pose.
    """
    home = PANDA_HOME if home is None else home
    return _example_robot(
        PANDA_URDF, PANDA_SRDF, "panda_hand_tcp", "panda", home, panda_test_points()
    ).with_limits(a_max=PANDA_A_MAX, j_max=PANDA_J_MAX)


def mobile_panda() -> RobotModel:
    """10-DoF mobile Panda: the Panda on the OmniRob-sized platform of :func:`mobile_lwr4`
    (same mount, speed limits and two platform test points)."""
    return panda().with_omni_base(
        PLATFORM_MOUNT,
        platform_points=_omni_platform_points(),
        platform_spheres=omni_platform_spheres(),
        name="mobile-panda",
        **PLATFORM_LIMITS,
    )


def xarm7_test_points(d_min: float = 0.15, c: float = 0.1) -> tuple[TestPoint, ...]:
    """Seven points along the xArm 7 (URDF link frames): base column, shoulder, the middle of
    the 0.293 m upper arm, elbow, the middle of the 0.35 m forearm, wrist and flange."""
    spec = (
        ("base", (0.0, 0.0, 0.15)),
        ("link2", (0.0, 0.0, 0.0)),  # shoulder, 0.267 m above the base
        ("link2", (0.0, -0.147, 0.0)),  # upper arm
        ("link4", (0.0, 0.0, 0.0)),  # elbow
        ("link4", (0.039, -0.171, 0.0)),  # forearm
        ("link5", (0.0, 0.0, 0.0)),  # wrist
        ("link7", (0.0, 0.0, 0.0)),  # flange
    )
    return _points(spec, d_min, c)


def xarm7(*, home: np.ndarray | None = None) -> RobotModel:
    """7-DoF UFACTORY xArm 7 from example-robot-data's URDF; tool frame the flange ``link7``.

    Needs ``pip install 'cnmpc[robots]'``.
    """
    home = XARM7_HOME if home is None else home
    return _example_robot(
        XARM7_URDF, XARM7_SRDF, "link7", "xarm7", home, xarm7_test_points()
    ).with_limits(a_max=XARM7_A_MAX, j_max=XARM7_J_MAX)


def _example_robot(
    urdf: str,
    srdf: str,
    tip_link: str,
    name: str,
    home: np.ndarray,
    test_points: tuple[TestPoint, ...],
) -> RobotModel:
    """A robot from example-robot-data's ``urdf`` and ``srdf`` (paths inside the package)."""
    from cnmpc.robot.example_data import example_robot_urdf

    return RobotModel.from_urdf(
        example_robot_urdf(urdf),
        tip_link,
        name=name,
        home=home,
        test_points=test_points,
        srdf=example_robot_urdf(srdf),
    )


def mesh_reference(preset: str) -> MeshDistances:
    """Self distances on the URDF collision meshes of ``"panda"``, ``"mobile-panda"`` or
    ``"xarm7"``, pairs as in the robot's SRDF (:mod:`cnmpc.collision.reference`): the
    independent check of their sphere models."""
    from cnmpc.collision.reference import MeshDistances
    from cnmpc.robot.example_data import example_robot_urdf

    refs = {
        "panda": (PANDA_URDF, PANDA_SRDF, "panda_hand_tcp", 0),
        "mobile-panda": (PANDA_URDF, PANDA_SRDF, "panda_hand_tcp", 3),
        "xarm7": (XARM7_URDF, XARM7_SRDF, "link7", 0),
    }
    if preset not in refs:
        raise InputError(f"mesh_reference: preset must be one of {sorted(refs)}, got {preset!r}")
    urdf, srdf, tip, skip = refs[preset]
    return MeshDistances.from_urdf(
        example_robot_urdf(urdf), tip, srdf=example_robot_urdf(srdf), skip=skip
    )


#: Preset names (as in scenario files' ``[robot] preset``) → factories.
PRESETS = {
    "lwr4": lwr4,
    "mobile-lwr4": mobile_lwr4,
    "panda": panda,
    "mobile-panda": mobile_panda,
    "xarm7": xarm7,
}
