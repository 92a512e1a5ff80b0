"""One joint of a serial chain: its kind, axis, fixed placements and limits."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import casadi as cs
import numpy as np

from cnmpc.robot import transforms as tf


class JointKind(StrEnum):
    """Revolute joints rotate [rad], prismatic joints translate [m]."""

    REVOLUTE = "revolute"
    PRISMATIC = "prismatic"


@dataclass(frozen=True, eq=False)
class Joint:
    """A 1-DoF joint.

    The frame of the link it moves is ``parent_link · placement · motion(q) · post``.

    Attributes:
        name: joint name.
        kind: revolute or prismatic.
        axis: unit axis in the joint frame (after ``placement``).
        placement: 4×4 fixed transform from the parent link frame to the joint frame.
        post: 4×4 fixed transform from the moved joint frame to the child link frame
            (DH puts ``Rz(θ)·Tz(d)·Tx(a)·Rx(α)`` here; URDF leaves it the identity).
        lower, upper: position limits [rad or m]; ±inf when unlimited.
        velocity: velocity limit [rad/s or m/s], > 0.
        link: name of the child link frame.
    """

    name: str
    kind: JointKind
    axis: np.ndarray
    placement: np.ndarray = field(default_factory=lambda: np.eye(4))
    post: np.ndarray = field(default_factory=lambda: np.eye(4))
    lower: float = -np.inf
    upper: float = np.inf
    velocity: float = 1.0
    link: str = ""

    def motion(self, q: float | cs.SX) -> tf.Matrix:
        """The joint's own motion by ``q`` [rad or m] as a 4×4 transform."""
        if self.kind is JointKind.REVOLUTE:
            return tf.revolute(self.axis, q)
        return tf.prismatic(self.axis, q)
