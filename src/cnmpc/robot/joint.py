"""One joint of a serial chain: its kind, axis, fixed placements and limits."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import casadi as cs
import numpy as np

from cnmpc._validate import as_array
from cnmpc.errors import RobotModelError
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
        acceleration: acceleration limit [rad/s² or m/s²], > 0; ``None`` when not given (a
            URDF has none). A controller needs it (:class:`~cnmpc.ocp.problem.Problem`).
        jerk: jerk limit [rad/s³ or m/s³], > 0; ``None`` when not given.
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
    acceleration: float | None = None
    jerk: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str):
            raise RobotModelError(f"joint name must be a string, got {self.name!r}")
        try:
            object.__setattr__(self, "kind", JointKind(self.kind))
        except ValueError:
            raise RobotModelError(
                f"joint {self.name!r}: kind must be one of {[k.value for k in JointKind]}, "
                f"got {self.kind!r}"
            ) from None
        axis = as_array(f"joint {self.name!r} axis", self.axis, (3,))
        norm = float(np.linalg.norm(axis))
        if norm < 1e-9:
            raise RobotModelError(f"joint {self.name!r}: axis must be non-zero, got {axis}")
        object.__setattr__(self, "axis", axis / norm)
        for attr in ("placement", "post"):
            if not tf.is_transform(getattr(self, attr)):
                raise RobotModelError(f"joint {self.name!r}: {attr} must be a 4×4 rigid transform")
        if not isinstance(self.link, str):
            raise RobotModelError(f"joint {self.name!r}: link must be a string, got {self.link!r}")
        for attr, unit in (("acceleration", "rad/s² or m/s²"), ("jerk", "rad/s³ or m/s³")):
            value = getattr(self, attr)
            if value is None:
                continue
            if (
                isinstance(value, bool)
                or not isinstance(value, int | float | np.integer | np.floating)
                or not (np.isfinite(value) and value > 0)
            ):
                raise RobotModelError(
                    f"joint {self.name!r}: {attr} limit must be a finite number > 0 [{unit}], "
                    f"got {value!r}"
                )
            object.__setattr__(self, attr, float(value))

    def motion(self, q: float | cs.SX) -> tf.Matrix:
        """The joint's own motion by ``q`` [rad or m] as a 4×4 transform."""
        if self.kind is JointKind.REVOLUTE:
            return tf.revolute(self.axis, q)
        return tf.prismatic(self.axis, q)
