"""The C libraries' builds: which files key a build, and a library of several files."""

from __future__ import annotations

import ctypes
import shutil
from pathlib import Path

import pytest

from cnmpc import native_build
from cnmpc.solvers.ocpqp import native as ocpqp_native


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def _two_files(tmp_path: Path) -> tuple[Path, Path, Path]:
    """``twice.c`` calls ``add_one`` of ``one.c``; both include ``shared.h``."""
    header = _write(tmp_path / "shared.h", '#include "inner.h"\nint add_one(int x);\n')
    _write(tmp_path / "inner.h", "#define STEP 1\n")
    one = _write(
        tmp_path / "one.c", '#include "shared.h"\nint add_one(int x) { return x + STEP; }\n'
    )
    twice = _write(
        tmp_path / "twice.c",
        '#include <math.h>\n#include "shared.h"\n#include "shared.h"\n'
        "int add_two(int x) { return add_one(add_one(x)); }\n",
    )
    return one, twice, header


def test_the_files_of_a_build_are_its_sources_and_their_local_headers_once(tmp_path: Path):
    one, twice, header = _two_files(tmp_path)
    _write(tmp_path / "gone.c", '#include "missing.h"\n')
    files = native_build.source_files([one, twice, tmp_path / "gone.c"])
    assert files == (one, twice, tmp_path / "gone.c", header, tmp_path / "inner.h")
    assert native_build.source_files(one) == (one, header, tmp_path / "inner.h")


def test_a_changed_header_moves_the_build(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setenv("CNMPC_CACHE_DIR", str(tmp_path / "cache"))
    one, twice, _ = _two_files(tmp_path)
    flags = ["-O2"]
    path = native_build.library_path([one, twice], "two", flags)
    assert native_build.library_path([one, twice], "two", flags) == path
    _write(tmp_path / "inner.h", "#define STEP 2\n")  # two headers down
    moved = native_build.library_path([one, twice], "two", flags)
    assert moved != path
    assert native_build.library_path([one], "two", flags) != moved  # the other file's gone


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_a_library_of_two_files_is_built_and_loaded(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
):
    monkeypatch.setenv("CNMPC_CACHE_DIR", str(tmp_path / "cache"))
    one, twice, _ = _two_files(tmp_path)
    sig = {"add_two": (ctypes.c_int, [ctypes.c_int])}
    flags = [*native_build.SAME_BITS_FLAGS]
    lib = native_build.load_library([one, twice], "two", flags, sig, what="a test library")
    assert lib.add_two(40) == 42
    _write(tmp_path / "inner.h", "#define STEP 5\n")
    lib = native_build.load_library([one, twice], "two", flags, sig, what="a test library")
    assert lib.add_two(40) == 50  # rebuilt from the changed header, not the cached build


def test_the_riccati_solvers_build_is_keyed_by_its_header_too():
    files = native_build.source_files(ocpqp_native.SOURCES)
    assert ocpqp_native.SOURCE in files
    assert ocpqp_native.SOURCE.with_name("ocpqp.h") in files


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_the_riccati_solver_exports_its_api_and_hides_what_its_files_share():
    lib = ocpqp_native.load()
    assert all(hasattr(lib, name) for name in ocpqp_native._SIGNATURES)
    for shared in ("factorise", "riccati_solve", "residuals", "guessed_solution", "gather"):
        assert not hasattr(lib, shared), shared
