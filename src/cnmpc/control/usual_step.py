"""The controller's usual real-time step in one C call (``usual_step.c``).

Most steps of a closed loop are alike: the last plan shifted by one sample, one linearisation,
one riccati QP that its guessed active set solves, a command the guard finds clear. In Python
that step is about thirty calls of 1–3 µs between the compiled pieces
(docs/solvers-history.md). Here the pieces are chained in C on the arrays they already read and
write, with the same inputs and so the same bits:
- the parameters that change: a trajectory's reference rows, the obstacle slots (a cloud's
  chosen along the plan), the collision slots chosen along the plan;
- the linearisation's ``casadi::FunctionBuffer``, the screening, the bounds, the QP's feedback;
- where a step iterates (rti's default beyond Np = 20), the SQP iterations after that first QP
  (``solvers/rti/sqp_loop.c``);
- the clamp and the guard's first check;
- what the step returns: the plan, its joints, the NLP multipliers, ``q_next``, the platform
  velocity.

Where the step leaves the usual, the C call stops and says where (:class:`Stop`), and the
controller's Python path goes on from there.

Built on first use with the C compiler (``native_build``); the controller does without it
(its Python path) where there is no compiler, where CasADi does not export its buffer's entry
points, or where a step's QPs are not riccati's on the Gauss–Newton Hessian. CasADi's
evaluation reports a failure by its return code, which the call checks; it is not wrapped for
C++ exceptions, which numeric evaluation does not raise.
"""

from __future__ import annotations

import ctypes
import functools
import math
from enum import IntEnum
from pathlib import Path
from typing import NamedTuple

import casadi as cs
import numpy as np

from cnmpc import c_struct, native_build
from cnmpc.control.guard_first import GuardFirst
from cnmpc.control.kernels import Bounds, Clamp
from cnmpc.control.reference_rows import SplineRows
from cnmpc.control.warm_start import Shift
from cnmpc.ocp.obstacles import Obstacles
from cnmpc.ocp.point_choice import PointChoice
from cnmpc.ocp.slot_choice import SlotChoice
from cnmpc.ocp.transcription import FAR_AWAY, Transcription
from cnmpc.solvers.rti.backend import UsualParts
from cnmpc.solvers.rti.sqp import SqpReport
from cnmpc.solvers.rti.sqp_loop import SqpLoop
from cnmpc.tasks.pose_target import PoseTarget

SOURCE = Path(__file__).with_name("usual_step.c")
FLAGS = native_build.SAME_BITS_FLAGS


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
    #: the QP's step is there, but the slots chosen along its plan missed (a pair left out
    #: comes too near, a cloud's new points are in its way) and the call did not solve again
    #: (where a step iterates, or past its deadline): the Python path does
    SLOTS_MISSED = 4
    CLEARANCES_FAILED = 5  #: evaluating the sphere clearances to choose the slots failed
    #: choosing a cloud's points along the plan failed (the test points' kinematics, or memory)
    POINTS_FAILED = 6
    #: an iterating step left the loop where only the Python path goes on (riccati's QP
    #: failed, which HPIPM rescues there; an evaluation failed): it solves the step again
    SQP_REDO = 7
    #: the second solve, after the slots missed, failed (its linearisation, or the QP: its
    #: data in place for HPIPM's rescue); the first QP's result is :meth:`UsualStep.first`
    RESOLVE_FAILED = 8


class CallTimes(NamedTuple):
    """Where the last call's time went [s] (``clock_gettime`` in C)."""

    compiled_s: float  #: inside the linearisation and the QP
    #: the rest of the call: its kernels (the packing, the slot choice, the screening, the
    #: bounds, the clamp, the guard) and the C between them (the shift, the gathers)
    kernel_s: float
    feedback_s: float  #: from the bounds (the first use of the measurement) to the end


class _Call(ctypes.Structure):  # usual_step_t: its fields read from the C typedef
    _fields_ = c_struct.struct_fields(SOURCE, "usual_step_t")


_STOPS = tuple(Stop)  # by code: indexing is a tenth of Stop(code)

_SIGNATURES: native_build.Signatures = {"cnmpc_usual_step": (ctypes.c_int, [ctypes.POINTER(_Call)])}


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
    when ``check_guard``); the results are the arrays below, overwritten by the next call. A
    finished call's ``(w, lam_w, lam_g)`` also goes into one of two sets, which
    :meth:`take_guess` gives out for the next warm start and the next call leaves alone.
    The call can pack the parameters that change itself (:attr:`packs`, ``t`` and
    ``obstacles`` of :meth:`__call__`): a trajectory's reference rows from ``ref_rows``, the
    obstacle slots when each point has one, and the collision slots chosen along the plan
    (``choice``), which it checks along the QP's plan after: where they missed, it solves the
    step again with the slots chosen along that plan, as the controller's Python path does
    (:attr:`resolved`; :attr:`Stop.SLOTS_MISSED` where it leaves that to Python).

    Attributes:
        v: the command clamped (n,) [rad/s or m/s].
        platform_v: a mobile robot's platform velocity for it, (v_x, v_y, v_yaw) in the
            platform frame [m/s, rad/s] (``RobotModel.platform_command``), or ``None``.
        q_next: where its ramp ends (n,) [rad or m].
        V, X: the plan's velocities (N, n) and joints (N+1, n).
        w: the QP's step, or the SQP iterations' result (n_w,); lam_w, lam_g: its QP's
            variables' and NLP constraints' multipliers (n_w,), (n_g,).
        shifted: the last plan shifted, where the first QP is linearised (n_w,); the
            iterations after it overwrite it.
        sqp: the SQP iterations after the first QP in the same call
            (:mod:`~cnmpc.solvers.rti.sqp_loop`), or ``None`` (one QP a step).
        bounds: the variable bounds it used (2, n_w).
        times: where the last call's time went (:class:`CallTimes`).
        guard_ok: the guard's first check's result (1: clear); checked: whether the last
            call checked.
        packs: whether the call can pack the parameters that change (else the caller packs
            them all).
        chooses_points: whether it can also choose the slots of more obstacle points than
            slots (``points``), along the plan shifted and again along the QP's plan, which it
            checks and solves again with as the collision slots.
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
        ref_rows: SplineRows | None = None,
        choice: SlotChoice | None = None,
        points: PointChoice | None = None,
        sqp_lib: ctypes.CDLL | None = None,
    ) -> None:
        b, c = bounds.entry, clamp.entry
        if b is None or c is None:
            raise ValueError("the usual step needs the compiled bounds and clamp")
        if parts.sqp is not None and sqp_lib is None:
            raise ValueError("an iterating usual step needs the compiled SQP loop (sqp_lib)")
        n, N = tr.problem.robot.n_joints, tr.N
        self._in = np.zeros((2, n))  # q, v_last
        self._prev = np.zeros(tr.n_w)
        self.V, self.X = np.zeros((N, n)), np.zeros((N + 1, n))
        self.lam_g, self.q_next = np.zeros(tr.n_g), np.zeros(n)
        self.platform_v = np.zeros(3) if tr.problem.robot.n_platform else None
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
        if self.platform_v is not None:
            self._call.platform_v = self.platform_v.ctypes.data
        self._ref = ctypes.byref(self._call)
        self._fn = lib.cnmpc_usual_step
        self._bounds = bounds
        self._has_guard = g is not None
        self._pack_layout(tr, ref_rows, choice, points)
        self.sqp: SqpLoop | None = None
        self._report: SqpReport | None = None
        if parts.sqp is not None:  # the iterations after the first QP, in the same call
            at = ctypes.addressof(self._call)
            self.sqp = sqp = SqpLoop(
                sqp_lib,
                casadi,
                parts.sqp,
                self.lam_g,
                at + _Call.lin_started.offset,
                at + _Call.compiled_s.offset,
            )
            call = self._call
            call.damp, call.iterate, call.iterate_call = sqp.damp, sqp.iterate, sqp.call
            call.sqp_w = sqp.w.ctypes.data
            self.w, self.lam_w = sqp.w, sqp.lam_w
        self._call.resolve = int(self.sqp is None)  # an iterating step's slots: in Python
        self._qp_finite = ctypes.c_int.from_address(parts.qp_finite)
        self._guess_sets(tr)

    def _guess_sets(self, tr: Transcription) -> None:
        """The two sets a finished call copies its result into (``guess_set`` in C): the one
        :meth:`take_guess` last gave out stays as it is until the next one is taken."""
        w, lam_w, lam_g = np.zeros((2, tr.n_w)), np.zeros((2, tr.n_w)), np.zeros((2, tr.n_g))
        self._sets = [(w[k], lam_w[k], lam_g[k]) for k in (0, 1)]
        # A warm start from a set is read where it is; any other plan is copied into _prev.
        self._prev_at = self._call.prev_w
        self._set_at = [w.ctypes.data + 8 * tr.n_w * k for k in (0, 1)]
        self._taken = 1  # the first call writes set 0
        self._done = False
        call = self._call
        call.lam_w = self.lam_w.ctypes.data
        call.guess_w, call.guess_lam_w, call.guess_lam_g = (
            a.ctypes.data for a in (w, lam_w, lam_g)
        )

    def take_guess(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The last call's ``(w, lam_w, lam_g)``, where it returned :attr:`Stop.DONE`: arrays
        that no call overwrites before another is taken (the next call writes the other set),
        for the controller's warm start to keep without a copy."""
        if not self._done:
            raise RuntimeError("the last usual step did not finish: its guess set is not written")
        k = self._call.guess_set
        self._taken = k
        return self._sets[k]

    def first(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Where the last call stopped at :attr:`Stop.RESOLVE_FAILED`: the first QP's
        ``(w, lam_w, lam_g)`` (copies), the step's result where the second solve's rescue
        does not succeed either."""
        w, lam_w, lam_g = self._sets[self._call.guess_set]
        return w.copy(), lam_w.copy(), lam_g.copy()

    @property
    def resolved(self) -> bool:
        """Whether the last call solved the step a second time, with the slots chosen along
        its first QP's plan."""
        return bool(self._call.resolved)

    @property
    def second_qp(self) -> tuple[bool, bool]:
        """Whether the last call's second QP ran (else its linearisation failed), and whether
        it gave a finite step."""
        return bool(self._call.resolve_qp_ran), bool(self._qp_finite.value)

    def _pack_layout(
        self,
        tr: Transcription,
        ref_rows: SplineRows | None,
        choice: SlotChoice | None,
        points: PointChoice | None,
    ) -> None:
        """The blocks of ``p`` the call packs itself, and their inputs' buffers."""
        lay, call = tr.params, self._call
        # A pose target's rows never change and a path has none; a trajectory's need its kernel.
        needs_rows = lay.refs.stop > lay.refs.start and not isinstance(tr.problem.task, PoseTarget)
        # Collision slots chosen along the plan need the choice in C; fixed ones never change.
        col = tr.collision
        needs_choice = col is not None and col.needs_prediction
        self.packs = (ref_rows is not None or not needs_rows) and (
            choice is not None or not needs_choice
        )
        self._ref_rows = ref_rows if needs_rows else None
        if choice is not None and needs_choice:
            pack, missed = choice.pack_entry, choice.missed_entry
            call.choose, call.choose_call, call.missed = pack.fn, pack.call, missed.fn
            call.choice_Q = pack.inputs.ctypes.data
            self._keep = (*self._keep, choice)
        if self._ref_rows is not None:
            e = ref_rows.entry
            call.ref_rows, call.ref_rows_call = e.fn, e.call
            call.ref_rows_out = e.output.ctypes.data
            call.refs_at, call.n_refs = lay.refs.start, e.output.size
        # More points than slots: chosen in C where the test points' kinematics are compiled.
        self._points = points if lay.n_points else None
        self.chooses_points = self._points is not None
        if self._points is not None:
            pack, missed = points.pack_entry, points.missed_entry
            call.point_pack, call.point_call, call.point_missed = pack.fn, pack.call, missed.fn
            call.point_Q = pack.inputs.ctypes.data
            call.point_keep = points.keep_entry.fn
            self._keep = (*self._keep, points)
        # The obstacle points (each in a slot) are copied here, then into every test point's.
        self._O, self._O_vel = np.zeros((lay.slots, 3)), np.zeros((lay.slots, 3))
        call.O, call.O_vel = self._O.ctypes.data, self._O_vel.ctypes.data
        call.obs_at, call.n_points, call.slots = lay.obstacles.start, lay.n_points, lay.slots
        call.far = FAR_AWAY

    def __call__(
        self,
        q: np.ndarray,
        v_last: np.ndarray,
        prev_w: np.ndarray,
        theta: float,
        *,
        check_guard: bool,
        t: float | None = None,
        obstacles: Obstacles | None = None,
        damping: float = 0.0,
        resolve_until: float = math.inf,
    ) -> Stop:
        """The step from the measured ``q`` [rad or m], the last command ``v_last``
        [rad/s or m/s], the last plan ``prev_w`` (shifted by one sample) and the path
        parameter ``theta``; the guard's check when ``check_guard`` (armed). With ``t`` [s]
        (where :attr:`packs`) the call packs the parameters that change into ``p`` itself, as
        ``Transcription.pack_params`` would: the references at ``t`` and ``obstacles`` (more
        points than slots where :attr:`chooses_points`); the caller packed the rest before.
        Where it iterates (:attr:`sqp`), its first QP's damping is ``damping`` [cost units per
        (unit of w)²]; else a step whose slots missed along the QP's plan is solved again
        with the slots chosen along it, where that starts before ``resolve_until`` (a
        ``perf_counter`` time [s])."""
        if check_guard and not self._has_guard:
            raise ValueError("this usual step was built without the guard's first check")
        call = self._call
        if t is None:
            call.pack_here = 0
        else:
            self._pack(t, obstacles)
        self._in[0], self._in[1] = q, v_last
        if prev_w is self._sets[self._taken][0]:  # the last set taken, which this call keeps
            call.prev_w = self._set_at[self._taken]
        else:
            np.copyto(self._prev, prev_w)
            call.prev_w = self._prev_at
        self._bounds.set_theta0(theta)
        call.check_guard = int(check_guard)
        call.guess_set = 1 - self._taken
        call.resolve_until = resolve_until
        self.checked = check_guard
        if self.sqp is None:
            stop = _STOPS[self._fn(self._ref)]
        else:
            self.sqp.mu = damping
            stop = _STOPS[self._fn(self._ref)]
            self._report = self.sqp.report  # read once: three properties below use it
        self._done = stop is Stop.DONE
        return stop

    def _pack(self, t: float, obstacles: Obstacles | None) -> None:
        """The inputs of the call's packing: the time [s] and the obstacle points."""
        if not self.packs:
            raise ValueError(
                "this usual step cannot pack its parameters (a callable trajectory's references, "
                "or collision slots without their compiled choice): the caller packs them"
            )
        call = self._call
        if self._ref_rows is not None:
            self._ref_rows.set_time(t)
        m = 0 if obstacles is None or not call.n_points else len(obstacles)
        choose = m > call.slots
        if choose and self._points is None:
            raise ValueError(
                f"{m} obstacle points for {call.slots} slots and no compiled choice: "
                "the caller chooses them"
            )
        call.choose_points = choose
        if choose:
            self._points.set_points(obstacles)
        elif m:
            self._O[:m] = obstacles.points
            vel = obstacles.velocities
            if vel is not None:
                self._O_vel[:m] = vel
            call.has_vel = vel is not None
        call.m, call.pack_here = m, 1

    @property
    def times(self) -> CallTimes:
        call = self._call
        return CallTimes(call.compiled_s, call.kernel_s, call.feedback_s)

    @property
    def guard_ok(self) -> int:
        return self._ok.value

    @property
    def report(self) -> SqpReport | None:
        """How the last call's SQP iterations went (``None`` where a step is one QP)."""
        return self._report

    @property
    def solver_status(self) -> str:
        """The last call's result's status, as the backend's ``feedback`` names it."""
        return "qp_solved" if self._report is None else f"sqp_{self._report.reason}"

    @property
    def iterations(self) -> int:
        """QPs the last call solved."""
        return 1 if self._report is None else self._report.iterations
