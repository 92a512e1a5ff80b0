"""The SQP iterations after a step's first QP in one C call (``sqp_loop.c``).

At long horizons rti iterates (:mod:`.sqp`: 2–3 QPs a step at Np = 40 and 80 by default).
In Python each further iteration is some twenty calls between the compiled pieces, the
linearisation, the QP and the merit function, 60–100 µs a QP. Here the loop of
:func:`.sqp.iterate` runs in C on the same arrays, with the same steps and the same damping:
the controller's usual step chains it after its first QP (``control/usual_step.c``). Its sums
(the merit, its weighted violations, the slope) are in index order, NumPy's BLAS in another,
so the merit's last bits can differ from the Python path's; everything else is the same
arithmetic in the same order.
"""

from __future__ import annotations

import ctypes
import functools
from pathlib import Path
from typing import NamedTuple

import numpy as np

from cnmpc import c_struct, native_build
from cnmpc.native_build import KernelEntry
from cnmpc.solvers.rti.sqp import SqpReport

SOURCE = Path(__file__).with_name("sqp_loop.c")

#: SqpReport.reason by the C loop's code.
REASONS = ("converged", "max_iterations", "time_budget", "line_search", "far")

_P, _I = ctypes.c_void_p, ctypes.c_int


class SqpParts(NamedTuple):
    """What the C loop needs of an iterating ``rti`` backend (:meth:`RtiBackend.usual_parts`).

    Attributes:
        max_iterations, tol, max_first_step, time_budget_ms: the budget (:class:`.sqp.Budget`;
            ``time_budget_ms`` [ms] or ``None``).
        lin_buffer: the linearisation's ``casadi::FunctionBuffer`` [address]; w_lin its input
            w, h its Hessian's nonzeros (the QP reads them), diag the diagonal's indices in h,
            grad the cost's gradient.
        screen, qp: the screening (or ``None``) and the riccati feedback (the bounds in place).
        qp_finite, qp_status: where the feedback writes "solved with a finite step" and
            where its status goes (int) [addresses].
        w_next, lam_a, lam_x: the feedback's step and its rows' and variables' multipliers.
        sign, rows: the QP rows' signs against the NLP's; each screened row's NLP row (or
            ``None``).
        merit_buffer: the merit function's buffer [address]; merit_w, merit_p its inputs,
            merit_r, merit_v its outputs (:func:`.sqp.merit_function`); linear the cost's
            linear term; p the step's parameters.
    """

    max_iterations: int
    tol: float
    max_first_step: float
    time_budget_ms: float | None
    lin_buffer: int
    w_lin: np.ndarray
    h: np.ndarray
    diag: np.ndarray
    grad: np.ndarray
    screen: KernelEntry | None
    qp: KernelEntry
    qp_finite: int
    qp_status: int
    w_next: np.ndarray
    lam_a: np.ndarray
    lam_x: np.ndarray
    sign: np.ndarray
    rows: np.ndarray | None
    merit_buffer: int
    merit_w: np.ndarray
    merit_p: np.ndarray
    merit_r: np.ndarray
    merit_v: np.ndarray
    linear: np.ndarray
    p: np.ndarray


class _Call(ctypes.Structure):  # sqp_t: its fields read from the C typedef
    _fields_ = c_struct.struct_fields(SOURCE, "sqp_t")


_SIGNATURES: native_build.Signatures = {
    "cnmpc_sqp_iterate": (_I, [_P]),
    "cnmpc_sqp_damp": (_I, [_P]),
}


@functools.cache
def library(compiler: str = "gcc") -> ctypes.CDLL | None:
    """The compiled loop, or ``None`` without a working C compiler."""
    return native_build.optional_library(
        SOURCE, "sqp_loop", native_build.SAME_BITS_FLAGS, _SIGNATURES, compiler=compiler,
        what="the SQP iterations",
    )  # fmt: skip


def _index(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(np.ravel(a), dtype=np.int64).copy()


class SqpLoop:
    """The loop's entries (:attr:`iterate`, :attr:`damp`: a C caller's function pointers and
    their call) on ``parts``, writing the NLP multipliers into ``lam_g``; the caller's
    ``started`` (a double it writes when the step's linearisation begins,
    ``CLOCK_MONOTONIC`` [s]) and ``compiled_s`` (a double its time inside the evaluations and
    the QPs is added to) [addresses].

    Attributes:
        w: the step's result (n_w,); lam_w: its QP's variables' multipliers (n_w,).
        mu: the damping the next call starts from [cost units per (unit of w)²].
    """

    def __init__(
        self,
        lib: ctypes.CDLL,
        casadi: tuple[int, int],
        parts: SqpParts,
        lam_g: np.ndarray,
        started: int,
        compiled_s: int,
    ) -> None:
        n_w, n_g = parts.w_lin.size, lam_g.size
        self.w, self.lam_w = np.zeros(n_w), np.zeros(n_w)
        self._scratch = [np.zeros(n) for n in (n_g, n_g, n_w, n_w, n_g)]
        self._diag = _index(parts.diag)
        self._sign, self._linear = (np.ascontiguousarray(a, dtype=float).copy()
                                    for a in (parts.sign, parts.linear))  # fmt: skip
        self._keep = (parts, lam_g)  # alive while C holds their addresses
        budget = parts.time_budget_ms
        s, rows = parts.screen, parts.rows
        ptr = _ptr
        self._call = _Call(
            n_w, n_g, parts.p.size, parts.merit_r.size, parts.max_iterations,
            parts.tol, parts.max_first_step, -1.0 if budget is None else budget / 1e3,
            casadi[0], casadi[1], parts.lin_buffer, ptr(parts.w_lin), ptr(parts.h),
            ptr(self._diag), self._diag.size,
            ptr(parts.grad), None if s is None else s.fn, None if s is None else s.call,
            parts.qp.fn, parts.qp.call, parts.qp_finite, parts.qp_status, ptr(parts.w_next),
            ptr(parts.lam_a), ptr(parts.lam_x), ptr(self._sign),
            None if rows is None else ptr(rows), 0 if rows is None else rows.size,
            casadi[0], casadi[1], parts.merit_buffer, ptr(parts.merit_w), ptr(parts.merit_p),
            ptr(parts.merit_r), ptr(parts.merit_v), ptr(self._linear), ptr(parts.p),
            *(ptr(a) for a in self._scratch),
            0.0, started, ptr(self.w), ptr(lam_g), ptr(self.lam_w), 0, 0, 0.0, 0.0, compiled_s,
        )  # fmt: skip
        self.call = ctypes.addressof(self._call)
        self.iterate = native_build.address(lib.cnmpc_sqp_iterate)
        self.damp = native_build.address(lib.cnmpc_sqp_damp)

    @property
    def mu(self) -> float:
        return self._call.mu

    @mu.setter
    def mu(self, value: float) -> None:
        self._call.mu = value

    @property
    def report(self) -> SqpReport:
        """How the last call's iterations went, as :func:`.sqp.iterate` reports them."""
        c = self._call
        reason = REASONS[c.reason]
        return SqpReport(c.iterations, reason == "converged", c.step_norm, reason, c.mu_out)


def _ptr(a: np.ndarray) -> int:
    return a.ctypes.data
