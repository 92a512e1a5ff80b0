"""The rigid bodies a viewer draws, each fixed in a link frame: capsules, boxes, meshes.

They sit below :mod:`cnmpc.viz.scene` (which places them) and :mod:`cnmpc.viz.meshes` (which
makes meshes from URDF visuals), so neither of those imports the other's types.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cnmpc.viz import style


@dataclass(frozen=True, eq=False)
class Capsule:
    """A capsule fixed in link frame ``link``: axis along the local z of ``pose``, centred.

    Attributes:
        name: unique node name.
        link: index into :meth:`RobotModel.frames` (0 = base, n + 1 = tool).
        pose: 4×4 placement in the link frame [m].
        length: distance between the two cap centres [m].
        radius: [m].
    """

    name: str
    link: int
    pose: np.ndarray
    length: float
    radius: float


@dataclass(frozen=True, eq=False)
class Box:
    """A box centred at ``pose`` in link frame ``link``, ``size`` (x, y, z) [m]."""

    name: str
    link: int
    pose: np.ndarray
    size: tuple[float, float, float]
    color: style.RGB = style.PLATFORM


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangle mesh placed at ``pose`` in link frame ``link`` (a URDF visual, see
    :mod:`cnmpc.viz.meshes`).

    Attributes:
        vertices: (V, 3) in the mesh frame [m], scale applied.
        faces: (F, 3) vertex indices.
        color: RGB 0–255.
        opacity: 0–1, or None for opaque.
    """

    name: str
    link: int
    pose: np.ndarray
    vertices: np.ndarray
    faces: np.ndarray
    color: style.RGB = style.ROBOT
    opacity: float | None = None


Body = Capsule | Box | Mesh
