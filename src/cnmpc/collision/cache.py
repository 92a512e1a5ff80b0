"""Fitted spheres kept on disk, so a robot's collision model is fitted once per URDF version.

The files live in ``collision/`` under the codegen cache (``$CNMPC_CACHE_DIR``, default
``~/.cache/cnmpc``), one small JSON file per key. The key hashes the URDF text, the bytes of
every collision mesh it names, the chain (its link frames and names), the fitting options and
:data:`FIT_VERSION`: changing any of them fits again. A file that cannot be read is refitted
and rewritten; a cache that cannot be written is skipped.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from cnmpc.cache_dir import cache_dir as cnmpc_cache_dir
from cnmpc.collision.parts import PartSpheres
from cnmpc.collision.sphere import CollisionSphere
from cnmpc.robot.urdf_read import UrdfChain

#: Bump when the fitting method or the file layout changes.
FIT_VERSION = 3


def cache_dir() -> Path:
    """Where fitted spheres are kept."""
    return cnmpc_cache_dir() / "collision"


def spheres_key(chain: UrdfChain, options: Sequence[object]) -> str:
    """Hex digest of everything the fitted spheres depend on (module doc)."""
    h = hashlib.sha256()
    text = chain.path.read_bytes()
    h.update(b"fit=%d\n" % FIT_VERSION)
    h.update(text)
    for mesh in mesh_files(text, chain.path, chain.dirs):
        h.update(str(mesh).encode() + b"\n")
        if mesh.is_file():
            h.update(mesh.read_bytes())
    names = [chain.model.frames[f].name for f in chain.link_frames]
    h.update(repr((names, chain.link_names, tuple(options))).encode())
    return h.hexdigest()


def mesh_files(urdf_text: bytes, urdf: Path, dirs: Sequence[str]) -> list[Path]:
    """The collision mesh files a URDF names, resolved as Pinocchio does (``package://NAME``
    under each of ``dirs``, else relative to the URDF's folder); unresolved names are kept as
    given (their absence is part of the key)."""
    try:
        root = ET.fromstring(urdf_text)
    except ET.ParseError:
        return []
    files = []
    for mesh in root.iterfind(".//collision/geometry/mesh"):
        name = mesh.get("filename", "")
        files.append(_resolve(name, urdf, dirs))
    return files


def _resolve(name: str, urdf: Path, dirs: Sequence[str]) -> Path:
    if name.startswith("package://"):
        rest = name.removeprefix("package://")
        for d in dirs:
            if (Path(d) / rest).is_file():
                return Path(d) / rest
        return Path(name)
    path = Path(re.sub(r"^file://", "", name))
    return path if path.is_absolute() else urdf.resolve().parent / path


def cached_spheres(
    label: str, key: str, fit: Callable[[], PartSpheres]
) -> tuple[PartSpheres, bool]:
    """The spheres stored under ``key``, else ``fit()`` stored there; and whether they came
    from the cache. ``label`` names the file (not part of the key)."""
    path = cache_dir() / f"{re.sub(r'[^A-Za-z0-9_.-]', '_', label)}-{key[:24]}.json"
    loaded = _load(path, key)
    if loaded is not None:
        return loaded, True
    spheres = fit()
    _store(path, key, spheres)
    return spheres, False


def _load(path: Path, key: str) -> PartSpheres | None:
    try:
        data = json.loads(path.read_text())
        if data["key"] != key:
            return None
        rows = data["spheres"]
        spheres = tuple(
            CollisionSphere(r["link"], np.array(r["centre"], dtype=float), float(r["radius"]))
            for r in rows
        )
        return PartSpheres(spheres, tuple(str(r["part"]) for r in rows))
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _store(path: Path, key: str, spheres: PartSpheres) -> None:
    rows = [
        {"link": s.link, "part": p, "centre": [float(c) for c in s.centre], "radius": s.radius}
        for s, p in zip(spheres.spheres, spheres.parts, strict=True)
    ]
    text = json.dumps({"key": key, "fit_version": FIT_VERSION, "spheres": rows}, indent=1)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)  # atomic: a parallel reader sees the old file or the new one
    except OSError:
        return
