"""The clearance guard's usual step in one C call (``guard_first.c``): the unscaled command's
motion, the test points' kinematics along it and the check that every pair is clear now and
along it.

:func:`~cnmpc.control.clearance_guard.guard_velocity` makes the same decision in four steps
from Python (the motion, the configurations stacked, their kinematics, the check), each a
call of 1–7 µs: on fixed-pose-obstacles 13 µs of its 18 (docs/solvers.md). Here the motion's
kernel (``kernels.c``), the generated kinematics and the check (``point_distances.c``) are
chained in C on buffers made once, with the same inputs and so the same bits. It applies to
static obstacle points without extra pairs (sphere pairs, primitives); when it finds a pair
that is not clear, or does not apply, ``guard_velocity`` decides as before.
"""

from __future__ import annotations

import ctypes
import functools
from pathlib import Path

import numpy as np

from cnmpc import native_build
from cnmpc.control.clearance_guard import TOLERANCE
from cnmpc.control.kernels import RampEntry
from cnmpc.ocp import point_distances
from cnmpc.solvers.codegen_entry import CodegenEntry

SOURCE = Path(__file__).with_name("guard_first.c")
FLAGS = native_build.SAME_BITS_FLAGS

_P, _I, _D = ctypes.c_void_p, ctypes.c_int, ctypes.c_double


class _Call(ctypes.Structure):  # guard_first_call_t: the same fields in the same order
    _fields_ = native_build.struct_fields(
        (_P, "ramp ramp_call Q1"),
        (_I, "per_sample"),
        (_P, "fk arg res iw w first"),
        (_I, "n nr m h"),
        (_P, "q expected d_min O P"),
        (_D, "tol margin"),
        (_I, "rows"),
    )


_SIGNATURES: native_build.Signatures = {"cnmpc_guard_first_call": (_I, [ctypes.POINTER(_Call)])}


@functools.cache
def library(compiler: str = "gcc") -> ctypes.CDLL | None:
    """The compiled chain, or ``None`` without a working C compiler."""
    return native_build.optional_library(
        SOURCE, "guard_first", FLAGS, _SIGNATURES, compiler=compiler, what="the guard's first check"
    )


class GuardFirst:
    """``(q, v_last, v, expected, points, margin) -> margin | None``: the margin if every pair
    of test point and static obstacle point is clear now and along the motion that ``v``
    starts (the decision of ``guard_velocity``'s usual step, the same margin), else ``None``.

    Built by :func:`guard_first` (``None`` where it cannot be).
    """

    def __init__(
        self, ramp: RampEntry, fk: CodegenEntry, d_min: np.ndarray, lib: ctypes.CDLL
    ) -> None:
        n, nr = ramp.inputs.shape[1], len(d_min)
        first = point_distances.library()
        if first is None:
            raise ValueError("the guard's first check needs the point-distance kernels")
        self._ramp, self._fk = ramp, fk  # kept alive: C holds their addresses
        self._d_min = np.ascontiguousarray(d_min, dtype=float).copy()
        self._expected = np.zeros(n)
        self._P = np.zeros((2 + len(ramp.Q), nr, 3))
        self._O = np.zeros((0, 3))
        fk_fn, arg, res, iw, w = fk.addresses
        first_fn = ctypes.cast(first.cnmpc_guard_first, ctypes.c_void_p).value
        self._call = _Call(
            ramp.fn, ramp.call, ramp.Q.ctypes.data, ramp.per_sample, fk_fn, arg, res, iw, w,
            first_fn, n, nr, 0, 1, ramp.inputs.ctypes.data, self._expected.ctypes.data,
            self._d_min.ctypes.data, None, self._P.ctypes.data, TOLERANCE, 0.0, 0,
        )  # fmt: skip
        self._ref = ctypes.byref(self._call)
        self._fn = lib.cnmpc_guard_first_call

    def __call__(
        self,
        q: np.ndarray,
        v_last: np.ndarray,
        v: np.ndarray,
        expected: np.ndarray | None,
        points: np.ndarray,
        margin: float,
    ) -> float | None:
        """The decision.

        Args:
            q: the measured configuration [rad or m].
            v_last: the command before [rad/s or m/s] (where the ramp starts).
            v: the command [rad/s or m/s] (where it ends).
            expected: where the last command should have taken the robot [rad or m], or
                ``None``.
            points: static obstacle points (m, 3) [m].
            margin: the room kept for the plant's tracking [m].
        """
        inputs, call = self._ramp.inputs, self._call
        inputs[0], inputs[1], inputs[2] = q, v_last, v
        if expected is None:
            call.h = 1
        else:
            self._expected[:] = expected
            call.h = 2
        m = len(points)
        if m > len(self._O):  # grown once to the largest cloud seen
            self._O = np.zeros((m, 3))
            call.O = self._O.ctypes.data
        self._O[:m] = points
        call.m, call.margin = m, margin
        ok = self._fn(self._ref)
        if ok == -1:
            raise MemoryError("the guard's first check: out of memory")
        return call.margin if ok == 1 else None

    @property
    def points(self) -> np.ndarray:
        """The test points (c, nR, 3) [m] of the last call: now, where expected, then the
        motion's."""
        return self._P[: self._call.h + self._call.rows].copy()


def guard_first(
    ramp: RampEntry | None, fk: CodegenEntry | None, d_min: np.ndarray
) -> GuardFirst | None:
    """The compiled first check, or ``None`` without the pieces it chains (no compiler, the
    kinematics interpreted, no test points)."""
    lib = library()
    if ramp is None or fk is None or not len(d_min) or lib is None:
        return None
    if point_distances.library() is None:
        return None
    return GuardFirst(ramp, fk, d_min, lib)
