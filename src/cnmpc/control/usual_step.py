"""The controller's usual real-time step in one C call (``usual_step.c``).

Most steps of a closed loop are alike: the last plan shifted by one sample, one linearisation,
one riccati QP that its guessed active set solves, a command the guard finds clear. In Python
that step is about thirty calls of 1–3 µs between the compiled pieces (docs/solvers.md). Here
the pieces (the linearisation's ``casadi::FunctionBuffer``, the screening, the bounds, the
QP's feedback, the clamp, the guard's first check) are chained in C on the arrays they
already read and write, with the same inputs and so the same bits, and what the step returns
(the plan, its joints, the NLP multipliers, ``q_next``) is gathered there too. Where the step
leaves the usual, the C call stops and says where (:class:`Stop`), and the controller's Python
path goes on from there.

Built on first use with the C compiler (``native_build``); the controller does without it
(its Python path) where there is no compiler, where CasADi does not export its buffer's entry
points, or where a step is more than one QP. CasADi's evaluation reports a failure by its
return code, which the call checks; it is not wrapped for C++ exceptions, which numeric
evaluation does not raise.
"""

from __future__ import annotations

import ctypes
import functools
from enum import IntEnum
from pathlib import Path
from typing import NamedTuple

import casadi as cs
import numpy as np

from cnmpc import native_build
from cnmpc.control.guard_first import GuardFirst
from cnmpc.control.kernels import Bounds, Clamp
from cnmpc.control.warm_start import Shift
from cnmpc.ocp.transcription import Transcription
from cnmpc.solvers.rti.backend import UsualParts

SOURCE = Path(__file__).with_name("usual_step.c")
FLAGS = native_build.SAME_BITS_FLAGS

_P, _I, _D = ctypes.c_void_p, ctypes.c_int, ctypes.c_double

#: ``casadi::_function_buffer_eval(void*)`` and ``casadi::FunctionBuffer::ret()`` (CasADi 3.8,
#: exported from libcasadi): what ``Function.buffer()``'s evaluator calls.
_CASADI_EVAL = "_ZN6casadi21_function_buffer_evalEPv"
_CASADI_RET = "_ZN6casadi14FunctionBuffer3retEv"


class Stop(IntEnum):
    """Where a call ended."""

    DONE = 0  #: the command is ready
    LIN_FAILED = 1  #: the linearisation failed (nothing prepared)
    QP_FAILED = 2  #: the QP ran and did not give a finite step
    PYTHON_FINISHES = 3  #: the QP's step is there; the rest (the guard's search) is Python's


class CallTimes(NamedTuple):
    """Where the last call's time went [s] (``clock_gettime`` in C)."""

    compiled_s: float  #: inside the linearisation and the QP
    kernel_s: float  #: inside the kernels (screening, bounds, clamp, guard)
    feedback_s: float  #: from the bounds (the first use of the measurement) to the end


class _Call(ctypes.Structure):  # usual_step_t: the same fields in the same order
    _fields_ = native_build.struct_fields(
        (_I, "n n_w n_g n_p N"),
        (_P, "q v_last prev_w shift_w q0_at v0_at w_lin p p_lin"),
        (_P, "lin_eval lin_ret lin_buffer screen screen_call bounds bounds_call bounds_in"),
        (_P, "qp qp_call qp_finite w_next lam_a qp_status"),
        (_P, "v_first clamp clamp_call clamp_in clamp_out guard guard_call guard_in"),
        (_I, "check_guard"),
        (_P, "guard_ok v_plan q_plan V X sign rows"),
        (_I, "n_rows"),
        (_P, "lam_g"),
        (_D, "half_Ts"),
        (_P, "q_next"),
        (_D, "compiled_s kernel_s feedback_s"),
    )


_STOPS = tuple(Stop)  # by code: indexing is a tenth of Stop(code)

_SIGNATURES: native_build.Signatures = {"cnmpc_usual_step": (_I, [ctypes.POINTER(_Call)])}


@functools.cache
def library(compiler: str = "gcc") -> ctypes.CDLL | None:
    """The compiled chain, or ``None`` without a working C compiler."""
    return native_build.optional_library(
        SOURCE, "usual_step", FLAGS, _SIGNATURES, compiler=compiler, what="the usual step"
    )


@functools.cache
def casadi_buffer_entry() -> tuple[int, int] | None:
    """The addresses of CasADi's buffer evaluation and return code, or ``None`` where this
    CasADi does not export them."""
    for so in sorted(Path(cs.__file__).parent.glob("libcasadi.so*")):
        try:
            lib = ctypes.CDLL(str(so))
            return native_build.address(lib[_CASADI_EVAL]), native_build.address(lib[_CASADI_RET])
        except (OSError, AttributeError):
            continue
    return None


def _index(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(np.ravel(a), dtype=np.int64).copy()


class UsualStep:
    """``(q, v_last, prev_w, theta) -> Stop``: one usual step of ``tr``'s controller in C,
    after the caller packed the parameters ``p`` (and armed the guard, :meth:`GuardFirst.arm`,
    when ``check_guard``); the results are the arrays below, overwritten by the next call.

    Attributes:
        v: the command clamped (n,) [rad/s or m/s].
        q_next: where its ramp ends (n,) [rad or m].
        V, X: the plan's velocities (N, n) and joints (N+1, n).
        w: the QP's step (n_w,); lam_w, lam_g: the variables' and the NLP constraints'
            multipliers (n_w,), (n_g,).
        shifted: the last plan shifted, where the QP is linearised (n_w,).
        bounds: the variable bounds it used (2, n_w).
        times: where the last call's time went (:class:`CallTimes`).
        guard_ok: the guard's first check's result (1: clear); checked: whether the last
            call checked.
    """

    def __init__(
        self,
        lib: ctypes.CDLL,
        casadi: tuple[int, int],
        parts: UsualParts,
        tr: Transcription,
        shift: Shift,
        p: np.ndarray,
        bounds: Bounds,
        clamp: Clamp,
        guard: GuardFirst | None,
    ) -> None:
        b, c = bounds.entry, clamp.entry
        if b is None or c is None:
            raise ValueError("the usual step needs the compiled bounds and clamp")
        n, N = tr.problem.robot.n_joints, tr.N
        self._in = np.zeros((2, n))  # q, v_last
        self._prev = np.zeros(tr.n_w)
        self.V, self.X = np.zeros((N, n)), np.zeros((N + 1, n))
        self.lam_g, self.q_next = np.zeros(tr.n_g), np.zeros(n)
        self.v, self.w, self.bounds = c.output, parts.qp.output, b.output
        self.lam_w, self.shifted = parts.lam_x, parts.w
        self.checked = False
        self._ok = ctypes.c_int(0)
        xi = np.stack(tr.x_idx)  # x_0..x_N in w (N+1, nx)
        v_plan = xi[1:, tr.stage.v]  # as Transcription.velocities reads them
        ints = [shift.w, shift.q0, shift.v0, v_plan[0], v_plan, xi[:, :n]]
        self._ints = [_index(a) for a in ints]
        self._rows = parts.rows
        self._sign = np.ascontiguousarray(parts.sign, dtype=float).copy()
        self._keep = (parts, p, bounds, clamp, guard)  # alive while C holds their addresses
        sw, q0, v0, vf, vp, qp_ = (a.ctypes.data for a in self._ints)
        g = guard.entry if guard is not None else None
        screen = parts.screen
        self._call = _Call(
            n, tr.n_w, tr.n_g, len(p), N,
            self._in.ctypes.data, self._in.ctypes.data + 8 * n, self._prev.ctypes.data,
            sw, q0, v0, parts.w.ctypes.data, p.ctypes.data, parts.p.ctypes.data,
            casadi[0], casadi[1], parts.lin_buffer,
            None if screen is None else screen.fn, None if screen is None else screen.call,
            b.fn, b.call, b.inputs.ctypes.data,
            parts.qp.fn, parts.qp.call, parts.qp_finite, parts.qp.output.ctypes.data,
            parts.lam_a.ctypes.data, parts.qp_status,
            vf, c.fn, c.call, c.inputs.ctypes.data, c.output.ctypes.data,
            None if g is None else g.fn, None if g is None else g.call,
            None if g is None else g.inputs.ctypes.data, 0, ctypes.addressof(self._ok),
            vp, qp_, self.V.ctypes.data, self.X.ctypes.data, self._sign.ctypes.data,
            None if self._rows is None else self._rows.ctypes.data,
            0 if self._rows is None else len(self._rows),
            self.lam_g.ctypes.data, 0.5 * tr.problem.Ts, self.q_next.ctypes.data, 0.0, 0.0, 0.0,
        )  # fmt: skip
        self._ref = ctypes.byref(self._call)
        self._fn = lib.cnmpc_usual_step
        self._bounds = bounds
        self._has_guard = g is not None

    def __call__(
        self,
        q: np.ndarray,
        v_last: np.ndarray,
        prev_w: np.ndarray,
        theta: float,
        *,
        check_guard: bool,
    ) -> Stop:
        """The step from the measured ``q`` [rad or m], the last command ``v_last``
        [rad/s or m/s], the last plan ``prev_w`` (shifted by one sample) and the path
        parameter ``theta``; the guard's check when ``check_guard`` (armed)."""
        if check_guard and not self._has_guard:
            raise ValueError("this usual step was built without the guard's first check")
        self._in[0], self._in[1] = q, v_last
        np.copyto(self._prev, prev_w)
        self._bounds.set_theta0(theta)
        self._call.check_guard = int(check_guard)
        self.checked = check_guard
        return _STOPS[self._fn(self._ref)]

    @property
    def times(self) -> CallTimes:
        call = self._call
        return CallTimes(call.compiled_s, call.kernel_s, call.feedback_s)

    @property
    def guard_ok(self) -> int:
        return self._ok.value
