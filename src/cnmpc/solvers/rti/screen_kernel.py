"""The obstacle-row screening of each preparation in one call into C (``screen_kernel.c``).

:class:`~cnmpc.solvers.rti.screening.Screen` says which rows each stage may keep; every
preparation then chooses them and writes the screened QP's constraint nonzeros and bounds from
the linearisation's outputs. In NumPy those are a sort, a dozen gathers and an array's
allocation, ~0.1 ms a step on fixed-pose-obstacles and mobile-trajectory-constrained; in C they
are copies and comparisons, the same bits. Built on first use with the C compiler (cached,
:mod:`cnmpc.native_build`); without one the NumPy code runs.
"""

from __future__ import annotations

import ctypes
import functools
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from cnmpc import c_struct, native_build
from cnmpc.native_clock import NativeClock, timed
from cnmpc.solvers.rti.screening import Screen

SOURCE = Path(__file__).with_name("screen_kernel.c")
FLAGS: tuple[str, ...] = ("-O2", "-fPIC", "-shared")


class _ScreenCall(ctypes.Structure):
    """``cnmpc_screen``'s arguments (``screen_call_t``, the same fields), fixed for the
    kernel's life and passed by one pointer: sizes N, m, M, nx; the screen's maps; the full
    QP's nonzeros and bounds; the outputs."""

    _fields_ = c_struct.struct_fields(SOURCE, "screen_call_t")


_SIGNATURES: native_build.Signatures = {"cnmpc_screen_call": (None, [ctypes.c_void_p])}


@functools.cache
def library(compiler: str = "gcc") -> ctypes.CDLL | None:
    """The compiled kernel, or ``None`` without a working C compiler (NumPy then)."""
    return native_build.optional_library(
        SOURCE, "screen_kernel", FLAGS, _SIGNATURES, compiler=compiler, what="the screening"
    )


class ScreenKernel:
    """``() -> rows``: this preparation's screened QP, from the linearisation's outputs
    ``lin_outs`` (``a``, ``lba``, ``uba`` of the full QP) into the QP's inputs ``qp_ins``
    (those of the screened one), both arrays fixed for the kernel's life. Returns each
    screened row's full row (an array overwritten by the next call). ``clock`` (optional)
    times the C calls."""

    def __init__(
        self,
        screen: Screen,
        lin_outs: Mapping[str, np.ndarray],
        qp_ins: Mapping[str, np.ndarray],
        lib: ctypes.CDLL | None,
        clock: NativeClock | None = None,
    ) -> None:
        self._screen, self._lin, self._qp, self._lib = screen, lin_outs, qp_ins, lib
        # int64 (the C kernel's long long): NumPy indexes by it without a conversion
        self._rows = np.zeros(len(screen.rows), dtype=np.int64)
        if lib is None:
            return
        N, m = screen.con_rows.shape
        M, nx = screen.slots.shape[1], screen.c_src.shape[2]
        ints = (screen.con_rows, screen.rows, screen.slots, screen.gap_src, screen.gap_dst,
                screen.c_src, screen.c_dst)  # fmt: skip
        self._keep = [np.ascontiguousarray(a, dtype=np.intc).ravel() for a in ints]
        con, rows0, slots, gsrc, gdst, csrc, cdst = (a.ctypes.data for a in self._keep)
        self._kept = np.zeros((N, M), dtype=np.intc)
        a = lin_outs["a"]
        self._call = _ScreenCall(N, m, M, nx, con, rows0, len(screen.rows), slots, gsrc, gdst,
                                 len(screen.gap_src), csrc, cdst, a.ctypes.data, a.size,
                                 lin_outs["lba"].ctypes.data, lin_outs["uba"].ctypes.data,
                                 self._kept.ctypes.data, self._rows.ctypes.data,
                                 qp_ins["a"].ctypes.data, qp_ins["lba"].ctypes.data,
                                 qp_ins["uba"].ctypes.data)  # fmt: skip
        self._ref = ctypes.byref(self._call)
        self._raw = lib.cnmpc_screen_call
        self._fn = timed(self._raw, clock)

    @property
    def entry(self) -> native_build.KernelEntry | None:
        """The kernel for a caller in C (it writes the QP's inputs and :attr:`rows`), or
        ``None`` without a compiler."""
        if self._lib is None:
            return None
        fn, call = native_build.address(self._raw), ctypes.addressof(self._call)
        return native_build.KernelEntry(fn, call, self._rows, self._rows)

    @property
    def rows(self) -> np.ndarray:
        """Each screened row's full row, as the last call chose them (overwritten by the
        next)."""
        return self._rows

    def __call__(self) -> np.ndarray:
        if self._lib is not None:
            self._fn(self._ref)
            return self._rows
        sc, out, qp_in = self._screen, self._lin, self._qp
        rows, keep = sc.select(out["lba"])
        self._rows[:] = rows
        qp_in["a"][:] = sc.a_nonzeros(out["a"], keep)
        np.take(out["lba"], rows, out=qp_in["lba"])
        np.take(out["uba"], rows, out=qp_in["uba"])
        return self._rows
