"""A robot's collision model from its URDF: fitted spheres (cached) and the pairs to check."""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

from cnmpc.collision.cache import cached_spheres, spheres_key
from cnmpc.collision.fit import MAX_SPHERES, TOLERANCE, fit_spheres
from cnmpc.collision.geometry import MeshError, link_geometry
from cnmpc.collision.pairs import choose_pairs, collision_model
from cnmpc.collision.parts import PartSpheres
from cnmpc.collision.sphere import CollisionModel
from cnmpc.collision.srdf import disabled_pairs, read_srdf
from cnmpc.robot.link_owner import urdf_link_names
from cnmpc.robot.urdf_read import UrdfChain

if TYPE_CHECKING:  # the model builds on this package at run time
    from cnmpc.robot.model import RobotModel


class UrdfSpheres(NamedTuple):
    """Fitted spheres of a URDF chain.

    Attributes:
        spheres: the spheres, each labelled with its URDF link.
        cached: they came from the disk cache (:mod:`.cache`).
    """

    spheres: PartSpheres
    cached: bool


def urdf_spheres(
    chain: UrdfChain,
    tolerance: float = TOLERANCE,
    max_spheres: int = MAX_SPHERES,
    *,
    cache: bool = True,
) -> UrdfSpheres:
    """Spheres covering the collision geometry of each URDF link of ``chain``
    (:func:`~cnmpc.collision.fit.fit_spheres` per link), from the cache when there."""

    def fit() -> PartSpheres:
        out = PartSpheres((), ())
        for g in link_geometry(chain):
            spheres = fit_spheres(g, tolerance, max_spheres).spheres
            out = out.joined(PartSpheres(spheres, (g.source,) * len(spheres)))
        return out

    if not cache:
        return UrdfSpheres(fit(), False)
    key = spheres_key(chain, ("fit_spheres", float(tolerance), int(max_spheres)))
    return UrdfSpheres(*cached_spheres(chain.model.name or chain.path.stem, key, fit))


def urdf_collision(
    robot: RobotModel,
    chain: UrdfChain,
    *,
    tolerance: float = TOLERANCE,
    max_spheres: int = MAX_SPHERES,
    srdf: str | os.PathLike[str] | None = None,
    cache: bool = True,
) -> CollisionModel | None:
    """The collision model of ``robot`` read from ``chain``: fitted spheres; pairs from the
    SRDF's ``disable_collisions`` if given, else sampled (:mod:`.pairs`). None if the URDF
    has no collision geometry on the robot's links.

    Raises:
        RobotModelError: a mesh is unreadable, or the SRDF is invalid or names a link the URDF
            does not have.
    """
    spheres = urdf_spheres(chain, tolerance, max_spheres, cache=cache).spheres
    if not spheres.spheres:
        return None
    disabled = None
    if srdf is not None:
        modelled = urdf_link_names(chain.model, chain.link_frames, chain.link_names)
        every = [f.name for f in chain.model.frames]
        disabled = disabled_pairs(read_srdf(srdf), modelled, every, robot.name)
    return collision_model(spheres, choose_pairs(robot, spheres, disabled).checked)


def urdf_collision_or_warn(
    robot: RobotModel,
    chain: UrdfChain,
    *,
    tolerance: float = TOLERANCE,
    srdf: str | os.PathLike[str] | None = None,
) -> CollisionModel | None:
    """:func:`urdf_collision`, remembered per URDF, SRDF and robot version in this process;
    None with a warning if a collision mesh cannot be read (kinematics do not need it)."""
    key = (spheres_key(chain, (float(tolerance),)), _file_version(srdf), robot.home.tobytes())
    if key not in _MODELS:
        try:
            _MODELS[key] = urdf_collision(robot, chain, tolerance=tolerance, srdf=srdf)
        except MeshError as e:
            warnings.warn(f"{e}; robot {robot.name!r} has no collision model", stacklevel=3)
            _MODELS[key] = None
    return _MODELS[key]


_MODELS: dict[tuple[object, ...], CollisionModel | None] = {}


def _file_version(path: str | os.PathLike[str] | None) -> tuple[object, ...]:
    if path is None:
        return ()
    p = Path(path)
    try:
        st = p.stat()
    except OSError:
        return (str(p),)
    return (str(p.resolve()), st.st_mtime_ns, st.st_size)
