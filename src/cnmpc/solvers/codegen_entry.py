"""A generated CasADi function's C entry point, for C code of the package that calls it
directly (the guard's kinematics, ``control/guard_first.c``): its address and work arrays.

Generated code exports ``int name(const casadi_real **arg, casadi_real **res, casadi_int *iw,
casadi_real *w, int mem)`` and ``name_work`` (the sizes of the four arrays). Called from C,
one evaluation costs its arithmetic only; through :class:`casadi.Function` (even on its own
buffers) each call adds about a microsecond of Python and CasADi.
"""

from __future__ import annotations

import ctypes
from pathlib import Path
from typing import NamedTuple

import numpy as np

from cnmpc.errors import CnmpcError

_LL = ctypes.c_longlong


class CodegenEntry(NamedTuple):
    """One generated function's entry point and the arrays it evaluates with (kept alive
    here: C holds their addresses).

    Attributes:
        fn: the address of ``name`` [a C function pointer].
        arg, res: its argument and result pointer arrays (``sz_arg``, ``sz_res`` long); a
            caller sets ``arg[0]``/``res[0]`` and up, the rest is the function's scratch.
        iw, w: its integer and real work arrays.
        library: the loaded library (kept loaded while the entry lives).
    """

    fn: int
    arg: ctypes.Array
    res: ctypes.Array
    iw: np.ndarray
    w: np.ndarray
    library: ctypes.CDLL

    @property
    def addresses(self) -> tuple[int, int, int, int, int]:
        """``(fn, arg, res, iw, w)`` as addresses, for a ctypes struct's fields."""
        return (
            self.fn,
            ctypes.addressof(self.arg),
            ctypes.addressof(self.res),
            self.iw.ctypes.data,
            self.w.ctypes.data,
        )


def codegen_entry(path: Path, name: str) -> CodegenEntry:
    """The entry point of generated function ``name`` in the shared library ``path``.

    Raises:
        CnmpcError: the library does not export ``name`` and ``name_work``, or was
            generated with an integer type other than ``long long`` (CasADi's default).
    """
    lib = ctypes.CDLL(str(path))
    try:
        fn, work, int_size = lib[name], lib[f"{name}_work"], lib[f"{name}_casadi_int_size"]
    except AttributeError as exc:
        raise CnmpcError(f"{path}: no generated function {name!r} ({exc})") from exc
    int_size.restype = ctypes.c_int
    if int_size() != ctypes.sizeof(_LL):
        raise CnmpcError(f"{path}: {name} uses a {int_size()}-byte casadi_int, not long long")
    sizes = [_LL() for _ in range(4)]
    work.restype = ctypes.c_int
    if work(*(ctypes.byref(s) for s in sizes)):
        raise CnmpcError(f"{path}: {name}_work failed")
    sz_arg, sz_res, sz_iw, sz_w = (max(int(s.value), 1) for s in sizes)
    return CodegenEntry(
        ctypes.cast(fn, ctypes.c_void_p).value or 0,
        (ctypes.c_void_p * sz_arg)(),
        (ctypes.c_void_p * sz_res)(),
        np.zeros(sz_iw, dtype=np.int64),
        np.zeros(sz_w),
        lib,
    )
