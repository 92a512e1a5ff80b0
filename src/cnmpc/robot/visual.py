"""Visual geometry of a robot's links (URDF ``<visual>``): meshes and primitive shapes.

:func:`urdf_visuals` reads them with Pinocchio's visual :class:`pinocchio.GeometryModel` and
expresses each one in the :class:`~cnmpc.robot.model.RobotModel` link frame it moves with.
Pinocchio places a geometry in its *joint* frame (fixed joints already composed in); our link
frame ``i`` is joint ``i``'s child link frame, so the placement is re-expressed there. A visual
on a link hanging off the chain through joints outside it (the Panda's fingers) is frozen at
those joints' neutral positions.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import pinocchio as pin

from cnmpc.errors import RobotModelError
from cnmpc.robot.link_owner import chain_joint_links, owner_link

VisualKind = Literal["mesh", "box", "cylinder", "sphere"]
KINDS: tuple[str, ...] = ("mesh", "box", "cylinder", "sphere")
#: Pinocchio's ``meshPath`` of URDF primitives → our kind.
_PRIMITIVES = {"BOX": "box", "CYLINDER": "cylinder", "SPHERE": "sphere"}


@dataclass(frozen=True, eq=False)
class Visual:
    """One visual shape, rigid in link frame ``link``.

    Attributes:
        link: the RobotModel link frame name (``"base"``, a joint's ``link``; ``"platform"``
            for an arm base's visuals once on a mobile platform).
        kind: ``"mesh"``, ``"box"``, ``"cylinder"`` (along its local z) or ``"sphere"``.
        origin: 4×4 placement of the shape (mesh frame, or primitive centre) in the link frame [m].
        path: the mesh file (absolute), for a mesh; else None.
        size: box (x, y, z) edge lengths, cylinder (radius, length), sphere (radius,) [m];
            empty for a mesh.
        scale: mesh scale per axis (x, y, z).
        rgba: the URDF material colour (0–1 each), or None (a mesh keeps its own colours).
    """

    link: str
    kind: VisualKind
    origin: np.ndarray
    path: Path | None = None
    size: tuple[float, ...] = ()
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    rgba: tuple[float, float, float, float] | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise RobotModelError(f"visual kind must be one of {KINDS}, got {self.kind!r}")
        origin = np.asarray(self.origin, dtype=float)
        if origin.shape != (4, 4):
            raise RobotModelError(f"visual origin must be a 4×4 transform, got {origin.shape}")
        object.__setattr__(self, "origin", origin)
        if (self.kind == "mesh") != (self.path is not None):
            raise RobotModelError("a mesh visual needs a path, and only a mesh has one")


def package_dirs(urdf: Path, extra: Sequence[str | os.PathLike[str]] = ()) -> list[str]:
    """Where Pinocchio looks for mesh files: ``extra``, the URDF's folder (for paths relative
    to it) and each folder above it (``package://NAME/...`` finds an ancestor folder NAME, as
    with example-robot-data's ``share/example-robot-data``)."""
    here = urdf.resolve().parent
    return [*(str(Path(d)) for d in extra), str(here), *(str(p) for p in here.parents)]


def urdf_visuals(
    model: pin.Model,
    urdf: Path,
    link_frames: Sequence[int],
    link_names: Sequence[str],
    dirs: Sequence[str],
) -> tuple[Visual, ...]:
    """The visuals of the chain whose link frames 0..n are Pinocchio frames ``link_frames``
    (base link, then each moving joint's child link) named ``link_names``.

    Visuals above the base link are left out. If Pinocchio cannot build the geometry (a mesh
    file is missing or unreadable) there are none, with a warning: kinematics do not need them.
    Results are cached per file version: Pinocchio loads every mesh (0.7 s for the Panda).
    """
    stat = urdf.stat()
    key = (str(urdf.resolve()), stat.st_mtime_ns, stat.st_size)
    key += (tuple(link_frames), tuple(link_names), tuple(dirs))
    if key not in _CACHE:
        _CACHE[key] = _read(model, urdf, link_frames, link_names, dirs)
    return _CACHE[key]


_CACHE: dict[tuple[object, ...], tuple[Visual, ...]] = {}


def _read(
    model: pin.Model,
    urdf: Path,
    link_frames: Sequence[int],
    link_names: Sequence[str],
    dirs: Sequence[str],
) -> tuple[Visual, ...]:
    try:
        geom = pin.buildGeomFromUrdf(model, str(urdf), pin.GeometryType.VISUAL, package_dirs=dirs)
    except (ValueError, RuntimeError) as e:
        detail = " ".join(str(e).split())
        warnings.warn(
            f"the visuals of URDF {str(urdf)!r} are not loaded ({detail}); the viewer draws "
            "capsules. Pass package_dirs= to load_urdf if meshes use package:// names",
            stacklevel=4,
        )
        return ()
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    links = chain_joint_links(model, link_frames)
    visuals = []
    for obj in geom.geometryObjects:
        link = owner_link(model, obj.parentJoint, links)
        if link is None:
            continue
        world = data.oMi[obj.parentJoint] * obj.placement  # at the neutral configuration
        origin = (data.oMf[link_frames[link]].inverse() * world).homogeneous
        visuals.append(_visual(obj, link_names[link], np.array(origin)))
    return tuple(visuals)


def _visual(obj: pin.GeometryObject, link: str, origin: np.ndarray) -> Visual:
    """A :class:`Visual` from a Pinocchio geometry object (coal shape)."""
    rgba = tuple(float(c) for c in obj.meshColor) if obj.overrideMaterial else None
    kind = _PRIMITIVES.get(obj.meshPath)
    g = obj.geometry
    if kind == "box":
        size: tuple[float, ...] = tuple(2.0 * float(h) for h in g.halfSide)
    elif kind == "cylinder":
        size = (float(g.radius), 2.0 * float(g.halfLength))
    elif kind == "sphere":
        size = (float(g.radius),)
    else:
        scale = tuple(float(s) for s in obj.meshScale)
        return Visual(link, "mesh", origin, Path(obj.meshPath), (), scale, rgba)  # type: ignore[arg-type]
    return Visual(link, kind, origin, None, size, (1.0, 1.0, 1.0), rgba)  # type: ignore[arg-type]
