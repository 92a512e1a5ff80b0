"""A 6-D pose: position [m] and rotation matrix, with conversions."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from cnmpc import limits
from cnmpc._validate import as_array
from cnmpc.errors import InputError
from cnmpc.robot.transforms import is_rotation


@dataclass(frozen=True, eq=False)
class Pose:
    """Position ``p`` [m], shape (3,), and rotation matrix ``R``, shape (3, 3), in the world frame."""

    p: np.ndarray
    R: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "p", as_array("pose position", self.p, (3,), limits.COORDINATE))
        R = as_array("pose rotation", self.R, (3, 3))
        if not is_rotation(R, 1e-6):
            raise InputError(
                f"pose rotation must be a proper rotation matrix (RᵀR = I, det R = 1), got {R}"
            )
        object.__setattr__(self, "R", R)

    @classmethod
    def from_matrix(cls, T: object) -> Pose:
        """From a 4×4 homogeneous transform."""
        T = as_array("pose matrix", T, (4, 4))
        return cls(T[:3, 3], T[:3, :3])

    @classmethod
    def from_quat(cls, p: object, quat_wxyz: object) -> Pose:
        """From a position [m] and a quaternion ``(w, x, y, z)`` (normalised here)."""
        q = as_array("quaternion (w, x, y, z)", quat_wxyz, (4,), limits.COORDINATE)
        if np.linalg.norm(q) < 1e-9:
            raise InputError(f"quaternion (w, x, y, z) must be non-zero, got {q}")
        return cls(np.asarray(p, dtype=float), Rotation.from_quat(q[[1, 2, 3, 0]]).as_matrix())

    @classmethod
    def from_rpy(cls, p: object, rpy: object, degrees: bool = False) -> Pose:
        """From a position [m] and roll-pitch-yaw: ``R = Rz(yaw)·Ry(pitch)·Rx(roll)``."""
        rpy = as_array("roll-pitch-yaw", rpy, (3,), limits.COORDINATE)
        return cls(
            np.asarray(p, dtype=float), Rotation.from_euler("xyz", rpy, degrees=degrees).as_matrix()
        )

    def matrix(self) -> np.ndarray:
        """4×4 homogeneous transform."""
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = self.R, self.p
        return T


def check_poses(name: str, poses: object) -> list[Pose]:
    """``poses`` as a list of :class:`Pose`, or an :class:`InputError` naming the bad entry."""
    items = list(poses) if isinstance(poses, list | tuple) else None
    if items is None:
        raise InputError(f"{name} must be a list of cnmpc.Pose, got {type(poses).__name__}")
    for i, p in enumerate(items):
        if not isinstance(p, Pose):
            raise InputError(f"{name}[{i}] must be a cnmpc.Pose, got {type(p).__name__}")
    return items
