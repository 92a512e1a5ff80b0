"""The clearance guard's usual step in one C call (``guard_first.c``): the unscaled command's
motion, the test points' kinematics along it and the check that every pair is clear now and
along it.

:func:`~cnmpc.control.clearance_guard.guard_velocity` makes the same decision in four steps
from Python (the motion, the configurations stacked, their kinematics, the check), each a
call of 2–7 µs: 18 µs on fixed-pose-obstacles (docs/solvers-history.md, session 18). Here the
motion's kernel (``kernels.c``), the generated kinematics and the check (``point_distances.c``)
are chained in C on buffers made once, with the same inputs and so the same bits, and so are
the extra pairs' clearances (the robot's sphere pairs, its spheres against primitives) from
their generated code. Obstacle points may move (at their velocities over the motion's
instants). When it finds a pair that is not clear, or does not apply (interpreted kinematics,
no compiler), ``guard_velocity`` decides as before.
"""

from __future__ import annotations

import ctypes
import functools
from pathlib import Path
from typing import NamedTuple

import numpy as np

from cnmpc import c_struct, native_build
from cnmpc.control.clearance_guard import TOLERANCE
from cnmpc.control.kernels import RampEntry
from cnmpc.native_clock import NativeClock, timed
from cnmpc.ocp import point_distances
from cnmpc.solvers.codegen_entry import CodegenEntry

SOURCE = Path(__file__).with_name("guard_first.c")
FLAGS = native_build.SAME_BITS_FLAGS


class _Call(ctypes.Structure):  # guard_first_call_t: its fields read from the C typedef
    _fields_ = c_struct.struct_fields(SOURCE, "guard_first_call_t")


_SIGNATURES: native_build.Signatures = {
    "cnmpc_guard_first_call": (ctypes.c_int, [ctypes.POINTER(_Call)])
}


@functools.cache
def library(compiler: str = "gcc") -> ctypes.CDLL | None:
    """The compiled chain, or ``None`` without a working C compiler."""
    return native_build.optional_library(
        SOURCE, "guard_first", FLAGS, _SIGNATURES, compiler=compiler, what="the guard's first check"
    )


class Extra(NamedTuple):
    """The extra pairs the guard checks, as generated code gives them.

    Attributes:
        entry: ``q -> (n_ex,)`` every sphere pair's and sphere's clearance [m]
            (``Bodies.clearances_fun``, compiled).
        size: n_ex, the length of its result.
        columns: the ones checked, in the guard's order
            (:func:`~cnmpc.control.collision_guard.checked_columns`).
    """

    entry: CodegenEntry
    size: int
    columns: np.ndarray


class GuardFirst:
    """``(q, v_last, v, expected, points, margin, velocities) -> margin | None``: the margin if
    every pair of test point and obstacle point, and every extra pair, is clear now and along the
    motion that ``v`` starts (the decision of ``guard_velocity``'s usual step, the same
    margin), else ``None``.

    Built by :func:`guard_first` (``None`` where it cannot be); ``clock`` (optional) times
    the C calls.
    """

    def __init__(
        self,
        ramp: RampEntry,
        fk: CodegenEntry | None,
        d_min: np.ndarray,
        extra: Extra | None,
        lib: ctypes.CDLL,
        clock: NativeClock | None = None,
    ) -> None:
        n, nr = ramp.inputs.shape[1], len(d_min) if fk is not None else 0
        first = point_distances.library()
        if first is None:
            raise ValueError("the guard's first check needs the point-distance kernels")
        self._keep = (ramp, fk, extra)  # alive while C holds their addresses
        self._ramp = ramp
        self._d_min = np.ascontiguousarray(d_min, dtype=float).copy()
        self._expected = np.zeros(n)
        c = 2 + len(ramp.Q)  # now, expected, the longest motion
        self._P = np.zeros((c, nr, 3))
        self._O = np.zeros((0, 3))
        self._V = np.zeros((0, 3))
        self._V_at = 0  # its address (taking one costs a microsecond or more)
        fk_fields = fk.addresses if fk is not None else (None,) * 5
        if extra is not None:
            self._cols = np.ascontiguousarray(extra.columns, dtype=np.int64).copy()
            self._ex_out = np.zeros(extra.size)
            ex_fields = (*extra.entry.addresses, self._ex_out.ctypes.data, self._cols.ctypes.data)
            k = len(self._cols)
        else:
            ex_fields, k = (None,) * 7, 0
        self._E = np.zeros((c, k))
        first_fn = ctypes.cast(first.cnmpc_guard_first_moving, ctypes.c_void_p).value
        self._call = _Call(
            ramp.fn, ramp.call, ramp.Q.ctypes.data, ramp.tau.ctypes.data, ramp.per_sample,
            *fk_fields, *ex_fields, k, self._E.ctypes.data, first_fn, n, nr, 0, 1,
            ramp.inputs.ctypes.data, self._expected.ctypes.data, self._d_min.ctypes.data, None,
            None, self._P.ctypes.data, TOLERANCE, 0.0, 0, 0, -1, 0,
        )  # fmt: skip
        self._ref = ctypes.byref(self._call)
        self._raw = lib.cnmpc_guard_first_call
        self._fn = timed(self._raw, clock)
        self._clear_now: float | None = None

    @property
    def entry(self) -> native_build.KernelEntry:
        """The check for a caller in C: inputs the rows q, v_last, v; the rest of the call
        from :meth:`arm`; its result is :meth:`finish`'s ``ok``."""
        call = ctypes.addressof(self._call)
        fn = native_build.address(self._raw)
        return native_build.KernelEntry(fn, call, self._ramp.inputs, self._P)

    def arm(
        self,
        expected: np.ndarray | None,
        points: np.ndarray,
        margin: float,
        velocities: np.ndarray | None = None,
        *,
        stop_early: bool = False,
    ) -> None:
        """Everything of the next call but q, v_last and v (see :meth:`__call__`)."""
        call = self._call
        if expected is None:
            call.h = 1
        else:
            self._expected[:] = expected
            call.h = 2
        m = len(points)
        if m and not self._P.shape[1]:
            raise ValueError(f"{m} obstacle points for a check built without test points")
        if m > len(self._O):  # grown once to the largest cloud seen
            self._O, self._V = np.zeros((m, 3)), np.zeros((m, 3))
            call.O, self._V_at = self._O.ctypes.data, self._V.ctypes.data
        self._O[:m] = points
        if velocities is None:
            call.V = None
        else:
            self._V[:m] = velocities
            call.V = self._V_at
        call.m, call.margin = m, margin
        call.early = int(stop_early)

    def finish(self, ok: int) -> float | None:
        """The decision of a call that returned ``ok`` (after :meth:`arm`)."""
        call = self._call
        early = bool(call.early)
        call.early = 0
        if ok == -1:
            raise MemoryError("the guard's first check: out of memory")
        if not early:
            self._clear_now = call.margin if ok == 1 or (ok == 0 and call.clear_now) else None
        return call.margin if ok == 1 else None

    def __call__(
        self,
        q: np.ndarray,
        v_last: np.ndarray,
        v: np.ndarray,
        expected: np.ndarray | None,
        points: np.ndarray,
        margin: float,
        velocities: np.ndarray | None = None,
        *,
        stop_early: bool = False,
    ) -> float | None:
        """The decision.

        Args:
            q: the measured configuration [rad or m].
            v_last: the command before [rad/s or m/s] (where the ramp starts).
            v: the command [rad/s or m/s] (where it ends).
            expected: where the last command should have taken the robot [rad or m], or
                ``None``.
            points: obstacle points now (m, 3) [m].
            margin: the room kept for the plant's tracking [m].
            velocities: theirs (m, 3) [m/s], or ``None`` for static points.
            stop_early: for a search that needs only the decision: a command whose motion
                takes an extra pair inside is refused at the first such configuration,
                tried from the one that refused the last, so a bisection's refused scales
                cost one configuration's kinematics instead of the whole motion's
                (docs/solvers-history.md, session 21). The same decision; :attr:`points` and
                :attr:`extra` then hold only the configurations evaluated, and
                :attr:`clear_now` keeps the last full call's.
        """
        inputs = self._ramp.inputs
        inputs[0], inputs[1], inputs[2] = q, v_last, v
        self.arm(expected, points, margin, velocities, stop_early=stop_early)
        return self.finish(self._fn(self._ref))

    @property
    def clear_now(self) -> float | None:
        """The margin [m] if the last full call found every pair clear now, whether or not
        along the motion, else ``None``. Then the guard's scale is the bisection by this check
        alone (:func:`~cnmpc.control.clearance_guard.scale_by_check`)."""
        return self._clear_now

    @property
    def points(self) -> np.ndarray:
        """The test points (c, nR, 3) [m] of the last call with obstacle points: now, where
        expected, then the motion's."""
        return self._P[: self._call.h + self._call.rows].copy()

    @property
    def extra(self) -> np.ndarray:
        """The extra pairs' clearances (c, k) [m] of the last call, at the same
        configurations."""
        return self._E[: self._call.h + self._call.rows].copy()


def guard_first(
    ramp: RampEntry | None,
    fk: CodegenEntry | None,
    d_min: np.ndarray,
    extra: Extra | None = None,
    clock: NativeClock | None = None,
) -> GuardFirst | None:
    """The compiled first check of obstacle points (with their kinematics ``fk``) and extra
    pairs, either or both; ``None`` without the pieces it chains (no compiler, nothing to
    check); ``clock`` (optional) times its C calls."""
    lib = library()
    if ramp is None or lib is None or point_distances.library() is None:
        return None
    if (fk is None or not len(d_min)) and extra is None:
        return None
    return GuardFirst(ramp, fk, d_min, extra, lib, clock)
