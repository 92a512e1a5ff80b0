"""Compile the riccati QP solver once per machine and stage shape, and load it with ctypes.

Its C is four files and their header ``ocpqp.h`` (which says what each holds), built into one
library; ``ipm.c`` has the exported solve.

The library is kept under the cache directory (:mod:`cnmpc.native_build`), keyed also by the
stage shape (``nx``, ``nu``, compile-time constants of the build), so another robot gets its
own build (~1 s with gcc).
"""

from __future__ import annotations

import ctypes
import functools
from pathlib import Path

from cnmpc import c_struct, native_build
from cnmpc.errors import BackendUnavailableError
from cnmpc.toolchain import compiler_works

_HERE = Path(__file__).parent
#: The file with the exported solve and its argument struct (``feedback_call_t``).
SOURCE = _HERE / "ipm.c"
#: Everything compiled into the library.
SOURCES: tuple[Path, ...] = tuple(
    _HERE / name for name in ("workspace.c", "kkt.c", "active_set.c", "ipm.c")
)
#: -O3 lets gcc vectorise the dense stage loops for this CPU (AVX2/FMA here);
#: -fopenmp-simd lets it reorder the sums marked ``omp simd reduction`` (and nothing else,
#: no OpenMP runtime): with the row-wise loops, 20 % less time per QP on
#: mobile-trajectory-constrained, 0–15 % on the smaller shapes.
FLAGS: tuple[str, ...] = ("-O3", "-march=native", "-fopenmp-simd", "-fPIC", "-shared")

_P = ctypes.c_void_p
_I = ctypes.c_int
_D = ctypes.c_double
_SIGNATURES: dict[str, tuple[object, list[object]]] = {
    "cnmpc_ocpqp_new": (_P, [_I, _I, _I, _P, _I, _I, _P, _P, _P, _P, _P, _P]),
    "cnmpc_ocpqp_free": (None, [_P]),
    "cnmpc_ocpqp_set": (None, [_P, _I, _D, _D, _D, _D, _D, _D, _D, _D, _I]),
    "cnmpc_ocpqp_solve": (_I, [_P] * 11),
    "cnmpc_ocpqp_iterations": (_I, [_P]),
    "cnmpc_ocpqp_residuals": (None, [_P, _P]),
    "cnmpc_ocpqp_feedback_call": (_I, [_P]),
}


class FeedbackCall(ctypes.Structure):
    """``cnmpc_ocpqp_feedback``'s arguments, passed by one pointer (``feedback_call_t`` in
    ``ipm.c``, the same fields): ctypes converts each argument of a call (twenty cost
    2.2 µs), one pointer 0.5 µs."""

    _fields_ = c_struct.struct_fields(SOURCE, "feedback_call_t")


def library_path(compiler: str = "gcc", shape: tuple[int, int] | None = None) -> Path:
    """Where the build for these sources, compiler, CPU and stage shape lives."""
    return native_build.library_path(SOURCES, "ocpqp", _flags(shape), compiler, _tag(shape))


def _tag(shape: tuple[int, int] | None) -> str:
    return "any" if shape is None else f"nx{shape[0]}_nu{shape[1]}"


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
    return native_build.load_library(
        SOURCES,
        "ocpqp",
        _flags(shape),
        _SIGNATURES,
        compiler=compiler,
        tag=_tag(shape),
        what="the riccati QP solver",
    )
