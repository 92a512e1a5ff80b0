"""The collision geometry of a URDF chain, as triangle surfaces in our link frames.

:func:`link_geometry` reads the URDF's ``<collision>`` elements with Pinocchio's collision
:class:`pinocchio.GeometryModel` (meshes and primitives as coal shapes, :mod:`.shapes`) and
expresses each in the RobotModel link frame it moves with (:mod:`cnmpc.robot.link_owner`):
geometry on links joined by fixed joints (the Panda's ``panda_link8`` and ``panda_hand``) goes
to the link frame they ride on (``panda_link7``); links hanging off the chain through joints
outside it (the fingers) are frozen at those joints' neutral positions (fingers closed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from cnmpc.collision.shapes import surface
from cnmpc.errors import RobotModelError
from cnmpc.robot.link_owner import chain_joint_links, owner_link
from cnmpc.robot.urdf_read import UrdfChain


class MeshError(RobotModelError):
    """A URDF's collision geometry cannot be read (a mesh file is missing or unreadable)."""


@dataclass(frozen=True, eq=False)
class LinkGeometry:
    """The collision geometry of one URDF link, as a triangle surface in our link frame.

    Attributes:
        link: our link frame name (``"base"``, a joint's ``link``) that it rides on.
        vertices: (m, 3) vertex positions in that frame [m].
        triangles: (k, 3) vertex indices of each triangle.
        source: the URDF link whose geometry this is, e.g. ``"panda_hand"`` (on
            ``"panda_link7"``).
    """

    link: str
    vertices: np.ndarray
    triangles: np.ndarray
    source: str


def collision_model(chain: UrdfChain) -> pin.GeometryModel:
    """Pinocchio's collision geometry of the whole URDF.

    Raises:
        MeshError: a mesh file is missing or unreadable.
    """
    try:
        return pin.buildGeomFromUrdf(
            chain.model, str(chain.path), pin.GeometryType.COLLISION, package_dirs=list(chain.dirs)
        )
    except (ValueError, RuntimeError) as e:
        detail = " ".join(str(e).split())
        raise MeshError(
            f"cannot read the collision geometry of URDF {str(chain.path)!r}: {detail}. Pass "
            "package_dirs= if meshes use package:// names"
        ) from None


def link_geometry(
    chain: UrdfChain, geom: pin.GeometryModel | None = None
) -> tuple[LinkGeometry, ...]:
    """Collision surfaces of ``chain``, one per URDF link with ``<collision>`` elements (all of
    them merged), in our link frames (module doc), in link order. Geometry above the base link
    is left out.

    Args:
        chain: the URDF chain.
        geom: its collision geometry; default :func:`collision_model`.
    """
    geom = collision_model(chain) if geom is None else geom
    model, names = chain.model, chain.link_names
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    links = chain_joint_links(model, chain.link_frames)
    parts: dict[tuple[int, str], list[tuple[np.ndarray, np.ndarray]]] = {}
    for obj in geom.geometryObjects:
        link = owner_link(model, obj.parentJoint, links)
        if link is None:
            continue
        # Placement in the link frame, at the neutral configuration of joints off the chain.
        world = data.oMi[obj.parentJoint] * obj.placement
        T = np.asarray((data.oMf[chain.link_frames[link]].inverse() * world).homogeneous)
        s = surface(obj.geometry)
        source = model.frames[obj.parentFrame].name
        vertices = s.vertices @ T[:3, :3].T + T[:3, 3]
        parts.setdefault((link, source), []).append((vertices, s.triangles))
    # Stable sort by link index keeps the URDF's order of links on one link frame.
    keys = sorted(parts, key=lambda k: k[0])
    return tuple(_merge(names[i], source, parts[(i, source)]) for i, source in keys)


def _merge(link: str, source: str, parts: list[tuple[np.ndarray, np.ndarray]]) -> LinkGeometry:
    """One surface from several: vertices stacked, triangle indices shifted."""
    offsets = np.cumsum([0, *(len(v) for v, _ in parts)])
    vertices = np.vstack([v for v, _ in parts])
    triangles = np.vstack([t + o for (_, t), o in zip(parts, offsets, strict=False)])
    return LinkGeometry(link, vertices, triangles.astype(int).reshape(-1, 3), source)
