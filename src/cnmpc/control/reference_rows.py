"""A trajectory's reference rows for the horizon's stages in one call into C
(``reference_rows.c``), the same bits as the NumPy code.

Every step the OCP needs the reference poses of stages 1..N at ``t + k·Ts``, packed as
:func:`~cnmpc.ocp.transcription.reference_rows` packs them. Through the spline's NumPy code
(:meth:`~cnmpc.tasks.spline.PoseSpline.poses`) that is a few dozen NumPy calls, so the
controller caches rows by time; a real-time loop that passes measured times misses that cache
at every stage. Here the rows cost one call whatever the times: on
mobile-trajectory-constrained 1.7 µs a step, against 16.5 µs through the cache on the
samples and 43.7 µs with ±1 ms of jitter (docs/solvers-history.md). Built on first use with the
C compiler (cached, :mod:`cnmpc.native_build`); without one the controller's cached NumPy path
runs, with the same rows.
"""

from __future__ import annotations

import ctypes
import functools
from pathlib import Path

import numpy as np

from cnmpc import c_struct, native_build
from cnmpc.native_clock import NativeClock, timed
from cnmpc.tasks.spline import PoseSpline

SOURCE = Path(__file__).with_name("reference_rows.c")
#: The rows are the NumPy code's bits.
FLAGS = native_build.SAME_BITS_FLAGS


class _RowsCall(ctypes.Structure):
    """``cnmpc_reference_rows``'s arguments (``reference_rows_call_t``, the same fields),
    passed by one pointer: fixed but for ``t``."""

    _fields_ = c_struct.struct_fields(SOURCE, "reference_rows_call_t")


_SIGNATURES: native_build.Signatures = {
    "cnmpc_reference_rows_call": (None, [ctypes.c_void_p]),
}


@functools.cache
def library(compiler: str = "gcc") -> ctypes.CDLL | None:
    """The compiled kernel, or ``None`` without a working C compiler."""
    return native_build.optional_library(
        SOURCE, "reference_rows", FLAGS, _SIGNATURES, compiler=compiler, what="the reference rows"
    )


class SplineRows:
    """``t -> (N, 12)``: the rows of ``spline``'s poses at ``t + k·Ts`` [s], k = 1..N, as
    :func:`~cnmpc.ocp.transcription.reference_rows` of
    :meth:`~cnmpc.tasks.spline.PoseSpline.poses` gives them (times clipped to the spline's
    range).

    Args:
        spline: the trajectory's interpolation.
        N: stages of the horizon.
        Ts: sample time [s].
        lib: :func:`library`'s kernel (not ``None``).
        clock: times the C calls (optional).
    """

    def __init__(
        self,
        spline: PoseSpline,
        N: int,
        Ts: float,
        lib: ctypes.CDLL,
        clock: NativeClock | None = None,
    ) -> None:
        knots, coeffs = spline.pieces
        # C-ready copies, kept alive here; their addresses taken once (~1 µs each).
        self._knots = np.ascontiguousarray(knots, dtype=float)
        self._coeffs = np.ascontiguousarray(coeffs, dtype=float)
        self._out = np.zeros((N, 12))
        self._raw = lib.cnmpc_reference_rows_call
        self._fn = timed(self._raw, clock)
        self._call = _RowsCall(int(N), 0.0, float(Ts), len(self._knots), self._knots.ctypes.data,
                               self._coeffs.ctypes.data, self._out.ctypes.data)  # fmt: skip
        self._ref = ctypes.byref(self._call)

    @property
    def entry(self) -> native_build.KernelEntry:
        """The kernel for a caller in C (output: the rows (N, 12); the time from
        :meth:`set_time`)."""
        fn = native_build.address(self._raw)
        return native_build.KernelEntry(fn, ctypes.addressof(self._call), self._out, self._out)

    def set_time(self, t: float) -> None:
        """The time [s] of the entry's next call."""
        self._call.t = t

    def __call__(self, t: float) -> np.ndarray:
        """The rows at ``t`` [s] (a new array)."""
        self._call.t = t
        self._fn(self._ref)
        return self._out.copy()
