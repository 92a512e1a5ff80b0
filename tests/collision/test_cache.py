"""The sphere cache: a hit gives the same spheres; a changed tolerance or geometry misses."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from cnmpc.collision.build import urdf_spheres
from cnmpc.collision.cache import cache_dir
from cnmpc.robot.urdf_read import read_chain

URDF = """<robot name="probe">
  <link name="l0"><collision><geometry><mesh filename="{mesh}"/></geometry></collision></link>
  <link name="l1"><collision><geometry><box size="0.1 0.1 0.4"/></geometry></collision></link>
  <joint name="j1" type="revolute"><parent link="l0"/><child link="l1"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" velocity="1" effort="1"/></joint>
</robot>
"""


@pytest.fixture
def probe(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, panda_arm) -> Path:
    """A two-link URDF with a copy of the Panda's link0 mesh, the cache under tmp_path."""
    monkeypatch.setenv("CNMPC_CACHE_DIR", str(tmp_path / "cache"))
    mesh = next(o for o in Path(panda_arm.chain.path).parents[1].glob("meshes/collision/link0.stl"))
    shutil.copy(mesh, tmp_path / "part.stl")
    path = tmp_path / "probe.urdf"
    path.write_text(URDF.format(mesh="part.stl"))
    return path


def _spheres(path: Path, tolerance: float = 0.01):
    return urdf_spheres(read_chain(path, "l1"), tolerance)


def test_a_second_fit_comes_from_the_cache_with_the_same_spheres(probe: Path) -> None:
    first, second = _spheres(probe), _spheres(probe)
    assert (first.cached, second.cached) == (False, True)
    assert len(list(cache_dir().glob("probe-*.json"))) == 1
    a, b = first.spheres, second.spheres
    assert a.parts == b.parts == ("l0",) * a.parts.count("l0") + ("l1",) * a.parts.count("l1")
    for s, t in zip(a.spheres, b.spheres, strict=True):
        assert s.link == t.link and s.radius == t.radius
        np.testing.assert_array_equal(s.centre, t.centre)


def test_a_changed_tolerance_mesh_or_urdf_misses_the_cache(probe: Path) -> None:
    assert not _spheres(probe).cached
    assert not _spheres(probe, tolerance=0.02).cached
    assert _spheres(probe, tolerance=0.02).cached
    mesh = probe.parent / "part.stl"
    data = bytearray(mesh.read_bytes())
    data[-20] ^= 0xFF  # one vertex coordinate of the binary STL changes
    mesh.write_bytes(bytes(data))
    assert not _spheres(probe).cached
    probe.write_text(probe.read_text().replace("0.1 0.1 0.4", "0.1 0.1 0.5"))
    refit = _spheres(probe)
    assert not refit.cached
    assert max(s.radius for s, p in zip(*refit.spheres, strict=True) if p == "l1") > 0.05


def test_an_unreadable_cache_file_is_refitted(probe: Path) -> None:
    _spheres(probe)
    (path,) = cache_dir().glob("probe-*.json")
    path.write_text("{not json")
    assert not _spheres(probe).cached
    assert _spheres(probe).cached
