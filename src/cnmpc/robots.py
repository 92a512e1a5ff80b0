"""Robot presets of the paper: the KUKA LWR IV, fixed and on an omnidirectional platform."""

from __future__ import annotations

import numpy as np

from cnmpc.robot import RobotModel, TestPoint
from cnmpc.robot import transforms as tf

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

#: OmniRob platform, not published in the paper: a 1.2 × 0.7 × 0.7 m box (x × y × z) whose
#: frame sits on the floor at its centre; the arm stands on its top, 0.35 m ahead of the centre.
PLATFORM_SIZE = (1.2, 0.7, 0.7)
PLATFORM_MOUNT = tf.translation([0.35, 0.0, 0.7])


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
    return tuple(TestPoint(link, np.array(offset), d_min, c) for link, offset in spec)


def lwr4(*, home: np.ndarray | None = None) -> RobotModel:
    """7-DoF KUKA LWR IV on a fixed base, with eight test points of d_min 0.2 m."""
    return RobotModel.from_dh(
        LWR4_DH,
        q_min=-LWR4_Q_MAX,
        q_max=LWR4_Q_MAX,
        v_max=LWR4_V_MAX,
        home=home,
        name="lwr4",
        test_points=lwr4_test_points(),
    )


def mobile_lwr4() -> RobotModel:
    """10-DoF mobile manipulator: prismatic x, y and revolute yaw, then the LWR IV on top.

    Two platform test points (d_min 0.6 m, c = 1.0) at the front and back of the box, and the
    eight arm points (d_min 0.2 m, c = 0.1), as in the paper's Fig. 2. Platform speed limits:
    0.8 m/s per axis and 1.0 rad/s.
    """
    platform_points = (
        TestPoint("platform", np.array([0.3, 0.0, 0.35]), 0.6, 1.0),
        TestPoint("platform", np.array([-0.3, 0.0, 0.35]), 0.6, 1.0),
    )
    return lwr4().with_omni_base(
        PLATFORM_MOUNT, platform_points=platform_points, name="mobile-lwr4"
    )
