"""Compile ``ipm.c`` once per machine and stage shape, and load it with ctypes.

The library is kept under the cache directory (``$CNMPC_CACHE_DIR`` or ``~/.cache/cnmpc``),
keyed by the source, the compiler's version, the flags, the host CPU (``-march=native``) and
the stage shape (``nx``, ``nu``, compile-time constants of the build), so a changed source,
another machine or another robot gets its own build (~1 s with gcc).
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import logging
import os
import subprocess
import tempfile
from pathlib import Path

from cnmpc.errors import BackendUnavailableError, CnmpcError
from cnmpc.solvers.codegen import cache_root, compiler_version, compiler_works, host_cpu

SOURCE = Path(__file__).with_name("ipm.c")
#: -O3 lets gcc vectorise the dense stage loops for this CPU (AVX2/FMA here);
#: -fopenmp-simd lets it reorder the sums marked ``omp simd reduction`` (and nothing else,
#: no OpenMP runtime): with the row-wise loops, 20 % less time per QP on
#: mobile-trajectory-constrained, 0–15 % on the smaller shapes.
FLAGS: tuple[str, ...] = ("-O3", "-march=native", "-fopenmp-simd", "-fPIC", "-shared")
_log = logging.getLogger("cnmpc")

_P = ctypes.c_void_p
_I = ctypes.c_int
_D = ctypes.c_double
_SIGNATURES: dict[str, tuple[object, list[object]]] = {
    "cnmpc_ocpqp_new": (_P, [_I, _I, _I, _P, _I, _I, _P, _P, _P, _P, _P, _P]),
    "cnmpc_ocpqp_free": (None, [_P]),
    "cnmpc_ocpqp_set": (None, [_P, _I, _D, _D, _D, _D, _D, _D, _D, _D]),
    "cnmpc_ocpqp_solve": (_I, [_P] * 11),
    "cnmpc_ocpqp_iterations": (_I, [_P]),
    "cnmpc_ocpqp_residuals": (None, [_P, _P]),
}


def library_path(compiler: str = "gcc", shape: tuple[int, int] | None = None) -> Path:
    """Where the build for this source, compiler, CPU and stage shape lives."""
    flags = _flags(shape)
    h = hashlib.sha256()
    for part in (SOURCE.read_bytes(), compiler_version(compiler).encode(), " ".join(flags).encode(),
                 host_cpu().encode()):  # fmt: skip
        h.update(part)
        h.update(b"\0")
    tag = "any" if shape is None else f"nx{shape[0]}_nu{shape[1]}"
    return cache_root() / f"ocpqp-{tag}-{h.hexdigest()[:20]}" / "libocpqp.so"


def _flags(shape: tuple[int, int] | None) -> list[str]:
    dims = [] if shape is None else [f"-DCNMPC_NX={shape[0]}", f"-DCNMPC_NU={shape[1]}"]
    return [*FLAGS, *dims]


@functools.cache
def load(compiler: str = "gcc", shape: tuple[int, int] | None = None) -> ctypes.CDLL:
    """The compiled solver (built on first use), for stage shape ``(nx, nu)`` or, with
    ``None``, for any (sizes read at run time); raises :class:`BackendUnavailableError`
    without a working C compiler."""
    if not compiler_works(compiler):
        raise BackendUnavailableError(
            f"the riccati QP solver is compiled C and needs a working {compiler!r} "
            "(install gcc, or use qp_solver='hpipm')"
        )
    so = library_path(compiler, shape)
    if not so.exists():
        _build(compiler, so, _flags(shape))
    lib = ctypes.CDLL(str(so))
    for name, (res, args) in _SIGNATURES.items():
        fn = getattr(lib, name)
        fn.restype, fn.argtypes = res, args
    return lib


def _build(compiler: str, so: Path, flags: list[str]) -> None:
    so.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=so.parent, prefix=".build-") as tmp:
        out = Path(tmp) / so.name
        cmd = [compiler, *flags, str(SOURCE), "-o", str(out), "-lm"]
        res = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if res.returncode != 0:
            raise CnmpcError(f"compiling the riccati QP solver failed: {res.stderr.strip()}")
        os.replace(out, so)  # atomic: a concurrent reader sees no half-written library
    _log.info("cnmpc: compiled the riccati QP solver into %s", so)
