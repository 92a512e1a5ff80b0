"""The controller's compiled kernels (``kernels.c``): the clearance guard's ramp-and-brake
motion, the command clamp and the variable bounds, the same bits as their NumPy code at a
fifth to a twentieth of the cost.

In NumPy each is dozens of calls of 1–3 µs on arrays of a few dozen numbers: the motion cost
90–95 µs per evaluation, and the guard evaluates it once per step and 14 times when it
scales a command (docs/solvers-history.md). Built on first use with the C compiler (~0.3 s, cached,
:mod:`cnmpc.native_build`); without one the NumPy code runs instead, with the same results.
Each wrapper keeps its constants and buffers in C-ready arrays, made once (taking an array's
address costs ~3 µs here, more than most kernels), and their addresses in one struct passed
by pointer (ctypes converts each argument of a call: twenty cost 2.2 µs, one 0.5).
"""

from __future__ import annotations

import ctypes
import functools
from pathlib import Path
from typing import NamedTuple

import numpy as np

from cnmpc import c_struct, native_build
from cnmpc.control.clearance_guard import Motion
from cnmpc.control.guard_motion import ramp_and_brake
from cnmpc.control.safety import clamp_velocity
from cnmpc.native_clock import NativeClock, timed
from cnmpc.ocp.transcription import BRAKE_SLACK, Transcription
from cnmpc.servo.ramp import RampTimes

SOURCE = Path(__file__).with_name("kernels.c")
#: The kernels give the NumPy code's bits.
FLAGS = native_build.SAME_BITS_FLAGS

_I = ctypes.c_int


# Each kernel's arguments as one struct (kernels.c, ``*_call_t``, its fields read from the C
# typedef): a call then converts one pointer, where twenty arguments cost ctypes 2.2 µs.
class _ClampCall(ctypes.Structure):
    _fields_ = c_struct.struct_fields(SOURCE, "clamp_call_t")


class _RampBrakeCall(ctypes.Structure):
    _fields_ = c_struct.struct_fields(SOURCE, "ramp_brake_call_t")


class _BoundsCall(ctypes.Structure):
    _fields_ = c_struct.struct_fields(SOURCE, "bounds_call_t")


_SIGNATURES: native_build.Signatures = {
    "cnmpc_clamp_call": (None, [ctypes.POINTER(_ClampCall)]),
    "cnmpc_ramp_brake_call": (_I, [ctypes.POINTER(_RampBrakeCall)]),
    "cnmpc_bounds_call": (None, [ctypes.POINTER(_BoundsCall)]),
}


@functools.cache
def library(compiler: str = "gcc") -> ctypes.CDLL | None:
    """The compiled kernels, or ``None`` without a working C compiler (NumPy then)."""
    return native_build.optional_library(
        SOURCE, "kernels", FLAGS, _SIGNATURES, compiler=compiler, what="the control kernels"
    )


def _array(x: np.ndarray, dtype: type = float) -> tuple[np.ndarray, int]:
    """A C-contiguous copy of ``x`` and its address (kept alive by the caller)."""
    a = np.ascontiguousarray(x, dtype=dtype).copy()
    return a, a.ctypes.data


class Clamp:
    """``(v, q, v_last) -> v``: :func:`~cnmpc.control.safety.clamp_velocity` with the
    acceleration limits, for fixed joint limits [rad or m], velocity limits and changes per
    sample [rad/s or m/s] and sample time ``Ts`` [s]; ``clock`` (optional) times the C
    calls."""

    def __init__(
        self,
        q_min: np.ndarray,
        q_max: np.ndarray,
        v_max: np.ndarray,
        Ts: float,
        dv_max: np.ndarray,
        lib: ctypes.CDLL | None,
        clock: NativeClock | None = None,
    ) -> None:
        self._limits = (q_min, q_max, v_max, Ts, dv_max)
        self._lib = lib
        if lib is None:
            return
        n = len(q_min)
        self._keep = [_array(a) for a in (q_min, q_max, v_max, dv_max)]
        self._in = np.zeros((3, n))  # v, q, v_last
        self._out = np.zeros(n)
        (lo, hi, vm, dv), base = (p for _, p in self._keep), self._in.ctypes.data
        step = 8 * n
        self._call = _ClampCall(n, base, base + step, lo, hi, vm, float(Ts), base + 2 * step,
                                dv, self._out.ctypes.data)  # fmt: skip
        self._ref = ctypes.byref(self._call)
        self._raw = lib.cnmpc_clamp_call
        self._fn = timed(self._raw, clock)

    @property
    def entry(self) -> native_build.KernelEntry | None:
        """The compiled clamp for a caller in C (inputs: the rows v, q, v_last), or ``None``
        without a compiler."""
        if self._lib is None:
            return None
        call = ctypes.addressof(self._call)
        return native_build.KernelEntry(native_build.address(self._raw), call, self._in, self._out)

    def __call__(self, v: np.ndarray, q: np.ndarray, v_last: np.ndarray) -> np.ndarray:
        if self._lib is None:
            q_min, q_max, v_max, Ts, dv_max = self._limits
            return clamp_velocity(v, q, q_min, q_max, v_max, Ts, v_last, dv_max)
        buf = self._in
        buf[0], buf[1], buf[2] = v, q, v_last
        self._fn(self._ref)
        return self._out.copy()


class RampEntry(NamedTuple):
    """:class:`RampBrake`'s kernel as C code calls it.

    Attributes:
        fn: ``int cnmpc_ramp_brake_call(const ramp_brake_call_t *)`` [address]: the samples
            of motion used.
        call: its argument [address].
        inputs: the rows it reads, (3, n): q [rad or m], v_last and v [rad/s or m/s].
        Q: where it writes the configurations, (samples · per_sample, n) [rad or m].
        tau: their instants after now (samples · per_sample,) [s].
        per_sample: instants per sample.
    """

    fn: int
    call: int
    inputs: np.ndarray
    Q: np.ndarray
    tau: np.ndarray
    per_sample: int


class RampBrake:
    """The guard's motions (:func:`~cnmpc.control.guard_motion.ramp_and_brake`) for fixed
    ramps, changes per sample ``dv`` and limits ``v_max`` [rad/s or m/s] and instants
    ``times`` (samples + 1, instants) [s]; :meth:`motion` gives the one from a measurement.
    ``clock`` (optional) times the C calls made from Python."""

    def __init__(
        self,
        ramp: RampTimes,
        dv: np.ndarray,
        v_max: np.ndarray,
        times: np.ndarray,
        lib: ctypes.CDLL | None,
        clock: NativeClock | None = None,
    ) -> None:
        self._fixed = (ramp, dv, v_max, times)
        self._lib = lib
        if lib is None:
            return
        n, (samples, m) = len(dv), times.shape
        self._n, self._m, self._samples = n, m, samples - 1
        self._times = times
        consts = (dv, v_max, ramp.j, ramp.cap, ramp.j_Ts, ramp.j_Ts2, ramp.four_j)
        per_t = (ramp.t, ramp.t3, ramp.r, ramp.r3, ramp.after)
        self._keep = [_array(np.ravel(a)) for a in (*consts, *per_t)]
        self._keep.append(_array(np.ravel(ramp.held), np.uint8))
        self._in = np.zeros((3, n))  # q, v_last, v
        self._V = np.zeros(samples * n)
        self._Q = np.zeros((samples * m, n))
        ptr = [p for _, p in self._keep]
        base = self._in.ctypes.data
        self._call = _RampBrakeCall(
            n, samples - 1, m, base, base + 8 * n, base + 16 * n, ptr[0], ptr[1],
            float(ramp.Ts), *ptr[2:], self._V.ctypes.data, self._Q.ctypes.data,
        )  # fmt: skip
        self._ref = ctypes.byref(self._call)
        self._raw = lib.cnmpc_ramp_brake_call  # its address goes to C callers (entry)
        self._fn = timed(self._raw, clock)

    @property
    def entry(self) -> RampEntry | None:
        """The compiled kernel for a caller in C (``control/guard_first.c``), or ``None``
        without a compiler."""
        if self._lib is None:
            return None
        fn = ctypes.cast(self._raw, ctypes.c_void_p).value or 0
        tau = np.ascontiguousarray(self._times, dtype=float).reshape(-1)
        return RampEntry(fn, ctypes.addressof(self._call), self._in, self._Q, tau, self._m)

    def motion(self, q: np.ndarray, v_last: np.ndarray) -> Motion:
        """The motion from ``q`` [rad or m] after the command ``v_last`` [rad/s or m/s]."""
        if self._lib is None:
            ramp, dv, v_max, times = self._fixed
            return ramp_and_brake(q, v_last, ramp, dv, v_max, times)
        buf, fn, ref, m = self._in, self._fn, self._ref, self._m
        q, v_last = q.copy(), v_last.copy()  # the buffer is shared: each call writes its own

        def motion(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            buf[0], buf[1], buf[2] = q, v_last, v
            used = fn(ref)
            return self._times[:used].reshape(-1), self._Q[: used * m].copy()

        return motion


class Bounds:
    """``(q0, theta0, v0) -> (lbw, ubw)``: :meth:`Transcription.bounds
    <cnmpc.ocp.transcription.Transcription.bounds>` of ``tr``, with the joints' return
    trajectories, in one call; ``clock`` (optional) times the C calls."""

    def __init__(
        self, tr: Transcription, lib: ctypes.CDLL | None, clock: NativeClock | None = None
    ) -> None:
        self._tr, self._lib = tr, lib
        if lib is None:
            return
        robot, st, n = tr.problem.robot, tr.stage, tr.problem.robot.n_joints
        lb_t, ub_t, qi = tr.bounds_template
        x0 = tr.x_idx[0]
        ti = int(x0[st.theta]) if st.theta is not None else -1
        self._keep = [
            _array(lb_t),
            _array(ub_t),
            _array(np.ravel(qi), np.intc),
            _array(x0[st.v], np.intc),
            _array(np.ravel(tr.return_steps)),
            _array(0.5 * robot.v_max),
            _array(robot.q_min),
            _array(robot.q_max),
        ]
        self._in = np.zeros((2, n))  # q0, v0
        # Written in place and copied out: an array's address (``.ctypes.data``) costs 3 µs,
        # the copies 1.
        self._out = np.zeros((2, tr.n_w))
        lb, ub, qp, vp, steps, half, q_min, q_max = (p for _, p in self._keep)
        base, out = self._in.ctypes.data, self._out.ctypes.data
        self._call = _BoundsCall(
            tr.N, n, tr.n_w, lb, ub, qp, vp, ti, base, base + 8 * n, 0.0, steps, half, q_min,
            q_max, BRAKE_SLACK, float(tr.problem.Ts), out, out + 8 * tr.n_w,
        )  # fmt: skip
        self._ref = ctypes.byref(self._call)
        self._raw = lib.cnmpc_bounds_call
        self._fn = timed(self._raw, clock)

    @property
    def entry(self) -> native_build.KernelEntry | None:
        """The compiled bounds for a caller in C (inputs: the rows q0, v0; output: the rows
        lbw, ubw; θ0 from :meth:`set_theta0`), or ``None`` without a compiler."""
        if self._lib is None:
            return None
        call = ctypes.addressof(self._call)
        return native_build.KernelEntry(native_build.address(self._raw), call, self._in, self._out)

    def set_theta0(self, theta0: float) -> None:
        """The path parameter the entry's next call pins (compiled only)."""
        self._call.theta0 = theta0

    def __call__(
        self, q0: np.ndarray, theta0: float, v0: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        if self._lib is None:
            return self._tr.bounds(q0, theta0, v0)
        self._in[0], self._in[1] = q0, v0
        self._call.theta0 = theta0
        self._fn(self._ref)
        return self._out[0].copy(), self._out[1].copy()
