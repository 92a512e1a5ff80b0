"""Build one of the package's C libraries once per machine and load it with ctypes.

A library is built from one C source, or from several (the riccati QP solver's files).
Each is kept under the cache directory (``$CNMPC_CACHE_DIR`` or ``~/.cache/cnmpc``), keyed
by its sources and the local headers they include (``#include "…"``), the compiler's
version, the flags and the host CPU (``-march=native``), so that a changed source or header,
another machine or other flags get their own build (~1 s with gcc).
Used by the riccati QP solver (``solvers/ocpqp``), the controller's kernels
(``control/kernels.c``, ``control/guard_first.c``) and the point distances
(``ocp/point_distances.c``).
"""

from __future__ import annotations

import ctypes
import hashlib
import logging
import os
import re
import subprocess
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np

from cnmpc.cache_dir import cache_dir
from cnmpc.errors import CnmpcError
from cnmpc.toolchain import compiler_version, compiler_works, host_cpu

_log = logging.getLogger("cnmpc")

#: ``name -> (restype, argtypes)`` of the functions a library exports.
Signatures = Mapping[str, tuple[object, list[object]]]
#: A library's C source, or its sources, compiled together into one library.
Sources = Path | Sequence[Path]
_LOCAL_INCLUDE = re.compile(r'^\s*#\s*include\s*"([^"]+)"', re.MULTILINE)
#: Flags for C that must give the bits of the NumPy code it replaces: no fused multiply-adds
#: (``-ffp-contract=off``) and no fast math, so that each operation rounds as NumPy's does
#: (the controller's kernels, the reference rows).
SAME_BITS_FLAGS: tuple[str, ...] = ("-O2", "-ffp-contract=off", "-fPIC", "-shared")


class KernelEntry(NamedTuple):
    """A compiled kernel as other C code calls it: ``int fn(const void *call)`` on its
    argument struct, and the arrays that struct points at (the wrapper keeps them alive).

    Attributes:
        fn: the function [address].
        call: its argument [address].
        inputs: what the caller writes before a call.
        output: what the call writes.
    """

    fn: int
    call: int
    inputs: np.ndarray
    output: np.ndarray


def address(fn: object) -> int:
    """A ctypes function's address."""
    return ctypes.cast(fn, ctypes.c_void_p).value or 0


def source_files(source: Sources) -> tuple[Path, ...]:
    """The files a library's build reads: its sources, then the local headers they include
    (``#include "…"``, found beside the file that includes them, and theirs in turn), each
    once. A header named but missing is left to the compiler to report."""
    sources = (source,) if isinstance(source, Path) else tuple(source)
    files: list[Path] = []
    todo = list(sources)
    while todo:
        path = todo.pop(0)
        if path in files or not path.exists():
            continue
        files.append(path)
        todo += [path.parent / name for name in _LOCAL_INCLUDE.findall(path.read_text())]
    return tuple(files)


def library_path(
    source: Sources, stem: str, flags: Sequence[str], compiler: str = "gcc", tag: str = "any"
) -> Path:
    """Where the build of ``source`` (one file or several) with these flags, compiler and CPU
    lives; a change to any of its files or local headers moves it."""
    h = hashlib.sha256()
    files = [f.read_bytes() for f in source_files(source)]
    for part in (*files, compiler_version(compiler).encode(), " ".join(flags).encode(),
                 host_cpu().encode()):  # fmt: skip
        h.update(part)
        h.update(b"\0")
    return cache_dir() / f"{stem}-{tag}-{h.hexdigest()[:20]}" / f"lib{stem}.so"


def build(source: Sources, so: Path, flags: Sequence[str], compiler: str, what: str) -> None:
    """Compile ``source`` (one file or several) into the shared library ``so`` (``what``
    names it in messages)."""
    sources = (source,) if isinstance(source, Path) else tuple(source)
    so.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=so.parent, prefix=".build-") as tmp:
        out = Path(tmp) / so.name
        cmd = [compiler, *flags, *map(str, sources), "-o", str(out), "-lm"]
        res = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if res.returncode != 0:
            raise CnmpcError(f"compiling {what} failed: {res.stderr.strip()}")
        os.replace(out, so)  # atomic: a concurrent reader sees no half-written library
    _log.info("cnmpc: compiled %s into %s", what, so)


def load_library(
    source: Sources,
    stem: str,
    flags: Sequence[str],
    signatures: Signatures,
    *,
    compiler: str = "gcc",
    tag: str = "any",
    what: str,
) -> ctypes.CDLL:
    """The library built from ``source`` (compiled on first use), its functions typed."""
    so = library_path(source, stem, flags, compiler, tag)
    if not so.exists():
        build(source, so, flags, compiler, what)
    lib = ctypes.CDLL(str(so))
    for name, (res, args) in signatures.items():
        fn = getattr(lib, name)
        fn.restype, fn.argtypes = res, args
    return lib


def optional_library(
    source: Sources,
    stem: str,
    flags: Sequence[str],
    signatures: Signatures,
    *,
    compiler: str = "gcc",
    what: str,
) -> ctypes.CDLL | None:
    """:func:`load_library`, or ``None`` without a working C compiler or when the build fails
    (one debug line): for compiled code whose NumPy version runs instead."""
    if not compiler_works(compiler):
        return None
    try:
        return load_library(source, stem, flags, signatures, compiler=compiler, what=what)
    except CnmpcError as exc:  # a broken toolchain: the NumPy code still runs
        _log.debug("cnmpc: %s; %s run in NumPy", exc, what)
        return None
