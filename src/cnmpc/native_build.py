"""Build one of the package's C sources once per machine and load it with ctypes.

Each library is kept under the cache directory (``$CNMPC_CACHE_DIR`` or ``~/.cache/cnmpc``),
keyed by the source, the compiler's version, the flags and the host CPU (``-march=native``),
so that a changed source, another machine or other flags get their own build (~1 s with gcc).
Used by the riccati QP solver (``solvers/ocpqp``), the controller's kernels
(``control/kernels.c``, ``control/guard_first.c``) and the point distances
(``ocp/point_distances.c``).
"""

from __future__ import annotations

import ctypes
import hashlib
import logging
import os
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


def library_path(
    source: Path, stem: str, flags: Sequence[str], compiler: str = "gcc", tag: str = "any"
) -> Path:
    """Where the build of ``source`` with these flags, compiler and CPU lives."""
    h = hashlib.sha256()
    for part in (source.read_bytes(), compiler_version(compiler).encode(), " ".join(flags).encode(),
                 host_cpu().encode()):  # fmt: skip
        h.update(part)
        h.update(b"\0")
    return cache_dir() / f"{stem}-{tag}-{h.hexdigest()[:20]}" / f"lib{stem}.so"


def build(source: Path, so: Path, flags: Sequence[str], compiler: str, what: str) -> None:
    """Compile ``source`` into the shared library ``so`` (``what`` names it in messages)."""
    so.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=so.parent, prefix=".build-") as tmp:
        out = Path(tmp) / so.name
        cmd = [compiler, *flags, str(source), "-o", str(out), "-lm"]
        res = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if res.returncode != 0:
            raise CnmpcError(f"compiling {what} failed: {res.stderr.strip()}")
        os.replace(out, so)  # atomic: a concurrent reader sees no half-written library
    _log.info("cnmpc: compiled %s into %s", what, so)


def load_library(
    source: Path,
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
    source: Path,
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
