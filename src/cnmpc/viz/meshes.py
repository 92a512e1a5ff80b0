"""Triangle meshes of a robot's URDF visuals (:attr:`RobotModel.visuals`), for the viewer.

Mesh files (STL, OBJ, DAE via pycollada, ...) are read with trimesh, scaled, and decimated to
at most :data:`MAX_FACES` triangles each, so that an HTML replay stays a few MB (the Panda's
visual meshes have 155 000 triangles, 11 MB of DAE). Loaded meshes are cached per file
version. A link whose mesh cannot be read falls back to capsules, with one warning.
"""

from __future__ import annotations

import contextlib
import re
import warnings
from functools import lru_cache
from pathlib import Path

import numpy as np

from cnmpc.robot import RobotModel
from cnmpc.robot.visual import Visual
from cnmpc.viz import style
from cnmpc.viz.bodies import Mesh

#: Triangle budget per mesh file; 4000 keeps the Panda's 11 meshes at ≈1 MB of HTML.
MAX_FACES = 4000


class MeshLoadError(ValueError):
    """A mesh file that trimesh cannot read (missing, unknown format, no pycollada, empty)."""


def visual_meshes(robot: RobotModel) -> tuple[tuple[Mesh, ...], tuple[str, ...]]:
    """The robot's visuals as meshes in their link frames, and the links left without any
    (a mesh failed to load: the warning names it). A link keeps all its visuals or none."""
    meshes: list[Mesh] = []
    failed: dict[str, str] = {}
    for k, v in enumerate(robot.visuals):
        if v.link in failed:
            continue
        try:
            vertices, faces = triangles(v)
        except MeshLoadError as e:
            failed[v.link] = str(e)
            continue
        rgb, opacity = _colour(v)
        name = f"visual{k}_{re.sub(r'[^A-Za-z0-9_]', '_', v.link)}"
        meshes.append(Mesh(name, robot.link_index(v.link), v.origin, vertices, faces, rgb, opacity))
    if failed:
        lines = "; ".join(f"{link}: {why}" for link, why in failed.items())
        warnings.warn(
            f"drawing capsules for links whose meshes did not load ({lines})", stacklevel=3
        )
    kept = tuple(m for m in meshes if robot.link_names[m.link] not in failed)
    return kept, tuple(failed)


def triangles(v: Visual) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) [m] and faces (F, 3) of one visual in its own frame (``v.origin``)."""
    import trimesh

    if v.kind == "box":
        m = trimesh.creation.box(extents=v.size)
    elif v.kind == "cylinder":
        m = trimesh.creation.cylinder(radius=v.size[0], height=v.size[1], sections=24)
    elif v.kind == "sphere":
        m = trimesh.creation.icosphere(subdivisions=2, radius=v.size[0])
    else:
        assert v.path is not None  # Visual checks it
        vertices, faces = _mesh_file(str(v.path), _version(v.path), MAX_FACES)
        return vertices * np.asarray(v.scale), faces
    return np.asarray(m.vertices, dtype=float), np.asarray(m.faces, dtype=np.int64)


def _version(path: Path) -> int:
    try:
        return path.stat().st_mtime_ns
    except OSError:
        raise MeshLoadError(f"mesh file {str(path)!r} does not exist") from None


@lru_cache(maxsize=128)
def _mesh_file(path: str, version: int, max_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """One mesh file as a single triangle mesh, decimated to ``max_faces`` (``version``: the
    file's mtime, so that an edited file is read again)."""
    import trimesh

    try:
        m = trimesh.load(path, force="mesh")
    except (OSError, ValueError, KeyError, IndexError, ImportError) as e:
        raise MeshLoadError(f"cannot read {Path(path).name!r}: {e}") from None
    if not isinstance(m, trimesh.Trimesh) or len(m.faces) == 0:
        raise MeshLoadError(f"{Path(path).name!r} has no triangles")
    # Geometry only (one colour is drawn), with vertices shared across texture seams: the
    # decimation needs a connected surface, else it shreds the mesh.
    m = trimesh.Trimesh(m.vertices, m.faces, process=True)
    if len(m.faces) > max_faces:
        # Without fast-simplification (a viz extra's dependency) the full mesh is drawn.
        with contextlib.suppress(ImportError):
            m = m.simplify_quadric_decimation(face_count=max_faces)
    return np.asarray(m.vertices, dtype=float), np.asarray(m.faces, dtype=np.int64)


def _colour(v: Visual) -> tuple[style.RGB, float | None]:
    """The URDF material colour (RGB 0–255, opacity if translucent), else the robot grey."""
    if v.rgba is None:
        return style.ROBOT, None
    r, g, b, a = v.rgba
    rgb = (round(255 * r), round(255 * g), round(255 * b))
    return rgb, (a if a < 1.0 else None)
