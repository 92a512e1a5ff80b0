"""The ``rti`` backend: SQP real-time iteration, split into preparation and feedback.

``prepare(p, guess)`` linearises at the (shifted) guess: residual and constraint Jacobians, the
Gauss–Newton Hessian, the QP gradient and constraint bounds. None of it needs the measured
state, so a real-time loop runs it before the measurement arrives. ``feedback(lbw, ubw)`` then
solves the QP for the bounds that pin ``x_0`` to the measurement, takes the full step and,
with ``max_iterations > 1``, iterates SQP with a line search while the budget allows
(:mod:`.sqp`); it returns the last QP's multipliers. ``solve`` is both, for the :class:`~cnmpc.solvers.base.Backend`
protocol. Every evaluation, the QP's included, works in place on preallocated NumPy arrays
(:mod:`.buffers`); the QP reads the linearisation's outputs without a copy. With generated code
(``codegen``, on by default where a C compiler works) the preparation and the feedback are one
call into compiled C each (:mod:`.compiled`); the interpreted path is the fallback.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any, NamedTuple

import casadi as cs
import numpy as np

from cnmpc._validate import all_finite
from cnmpc.errors import InputError
from cnmpc.native_build import KernelEntry
from cnmpc.native_clock import NativeClock
from cnmpc.ocp.transcription import Transcription
from cnmpc.solvers.base import Guess, SolveResult
from cnmpc.solvers.codegen import CodegenOptions, codegen_choice, compile_library
from cnmpc.solvers.ocpqp import OcpQp
from cnmpc.solvers.rti.buffers import Evaluator
from cnmpc.solvers.rti.compiled import (
    CompiledFeedback,
    compile_step,
    small_enough_to_compile,
)
from cnmpc.solvers.rti.layout import qp_layout
from cnmpc.solvers.rti.linearise import (
    clip_eigenvalues,
    exact_hessian,
    gauss_newton_qp,
    stage_blocks,
)
from cnmpc.solvers.rti.options import RtiOptions
from cnmpc.solvers.rti.qp import choose_qp_solver, make_qp, qp_evaluator
from cnmpc.solvers.rti.screen_kernel import ScreenKernel
from cnmpc.solvers.rti.screen_kernel import library as screen_library
from cnmpc.solvers.rti.screening import screen
from cnmpc.solvers.rti.sqp import Budget, Damping, Merit, SqpReport, iterate, merit_function
from cnmpc.solvers.rti.sqp_loop import SqpParts
from cnmpc.solvers.rti.stage_map import map_stages
from cnmpc.solvers.rti.stage_split import split_by_stage

EXACT_FLOOR = 1e-6  # eigenvalue floor of the convexified exact Hessian (demonstration only)
#: Compiler flags for the stage Functions (up to 25 k operations each) unless the caller gives
#: a ``CodegenOptions``: at -O2 the linearisation takes 0.092 ms on
#: mobile-trajectory-constrained against 0.126 ms at the library's default -O1, for a first
#: build of 7.6 s against 3.0 s (-O3: 0.092 ms, 9.1 s; 2026-12-18, docs/solvers-history.md).
STAGE_FLAGS: tuple[str, ...] = ("-O2", "-march=native")


class UsualParts(NamedTuple):
    """What a caller in C needs to run a one-QP step's preparation and feedback
    (:meth:`RtiBackend.usual_parts`, the controller's ``control/usual_step.py``).

    Attributes:
        w, p: the linearisation's inputs (n_w,), (n_p,); ``w`` is the QP's linearisation
            point.
        lin_buffer: the linearisation's ``casadi::FunctionBuffer`` [address].
        screen: the obstacle-row screening, or ``None`` (no screening).
        qp: the riccati feedback, reading the variable bounds from the array given.
        qp_finite, qp_status: where it writes "solved with a finite step" and its status
            (int) [addresses].
        lam_a, lam_x: the QP rows' and variables' multipliers it writes.
        sign: the QP rows' signs against the NLP's (:class:`~.layout.QpLayout`).
        rows: each QP row's NLP row (the screening's, overwritten by each call), or ``None``
            without screening.
        sqp: what the C loop of the SQP iterations after the first QP needs, where a step
            iterates (:mod:`.sqp_loop`), else ``None``.
    """

    w: np.ndarray
    p: np.ndarray
    lin_buffer: int
    screen: KernelEntry | None
    qp: KernelEntry
    qp_finite: int
    qp_status: int
    lam_a: np.ndarray
    lam_x: np.ndarray
    sign: np.ndarray
    rows: np.ndarray | None
    sqp: SqpParts | None = None


class RtiBackend:
    """Gauss–Newton SQP real-time iteration with a structured QP (riccati or HPIPM).

    Attributes:
        build_time_s: generating and compiling C (codegen on, cache miss), else 0.0 [s].
        load_time_s: loading the compiled library (codegen on), else 0.0 [s].
        compiled: the step runs as C: the linearisation generated (codegen on) and the QP
            the riccati solver or HPIPM's generated feedback.
        qp_solver: the QP solver in use (``"riccati"``, ``"hpipm"``, …).
        rescued: QPs that riccati failed and HPIPM then solved (riccati only).
        library_path: the compiled library (codegen on), else ``None``.
        setup_time_s: the whole constructor: CasADi Functions, QP solver, any compiling [s].
        compiled_time_s: a running total of the time inside the linearisation's and the QPs'
            calls [s]; a caller takes differences (``Command.compiled_time_ms``).
        kernel_time_s: the same for the backend's other compiled kernels (the obstacle-row
            screening) [s] (``Command.kernel_time_ms``).
    """

    name = "rti"

    def __init__(
        self, transcription: Transcription, options: Mapping[str, Any] | None = None
    ) -> None:
        t0 = time.perf_counter()
        self.transcription = tr = transcription
        self.options = opts = RtiOptions.from_mapping(options)
        self.layout = lay = qp_layout(tr)
        self.qp_solver = qp_name = choose_qp_solver(opts.qp_solver)
        cg = codegen_choice(opts.codegen)
        lin, sp_a = gauss_newton_qp(tr, lay, opts.regularization, compiled=cg is not None)
        # Cut by stage, identical stages compiled once, unless HPIPM's generated feedback goes
        # into the same library.
        staged = None
        if cg is not None and qp_name != "hpipm":
            staged = map_stages(split_by_stage(lin, tr))
        if cg is not None and opts.codegen is None and not small_enough_to_compile(lin, staged):
            cg, staged = None, None
            lin, sp_a = gauss_newton_qp(tr, lay, opts.regularization, compiled=False)
        m = opts.max_constraints_per_stage
        self._screen = screen(tr, lay, sp_a, m) if m is not None else None
        self._blocks = stage_blocks(tr)
        self._exact = exact_hessian(tr, lay) if opts.hessian == "exact" else None
        self.load_time_s = compile_s = 0.0
        self.library_path: Path | None = None
        sp_h = lin.sparsity_out(0) if self._exact is None else _block_sparsity(self._blocks, tr)
        self._sp_h = sp_h
        qp_sp_a, qp_lay = sp_a, lay
        if self._screen is not None:
            qp_sp_a, qp_lay = self._screen.sparsity, self._screen.layout
        try:
            qp_eval, qp = qp_evaluator(qp_name, sp_h, qp_sp_a, qp_lay, opts)
        except RuntimeError as exc:
            detail = str(exc).strip().splitlines()[-1][:300]
            raise InputError(f"rti: QP solver {qp_name!r} rejected: {detail}") from None
        self.max_iterations = opts.iterations_for(tr.N)  # QPs per step
        merit_fn = merit_function(tr) if self.max_iterations > 1 else None
        merit_staged = None
        fb = None
        if cg is not None and qp is not None and qp_name == "hpipm":
            lin, fb, self.library_path, compile_s, self.load_time_s = compile_step(
                _tag(tr), lin, qp, tr.n_w, cg
            )
        elif cg is not None:  # only the linearisation: the QP is riccati's C or interpreted
            if staged is not None and not isinstance(opts.codegen, CodegenOptions):
                cg = replace(cg, flags=STAGE_FLAGS)
            functions = staged.functions if staged is not None else (lin,)
            if staged is not None and merit_fn is not None:  # the same cut, the same library
                merit_staged = map_stages(split_by_stage(merit_fn, tr))
                functions += merit_staged.functions
            lib = compile_library(_tag(tr, staged=staged is not None), functions, cg)
            lin = (
                staged.assemble(lib.functions) if staged is not None else lib.functions[lin.name()]
            )
            if merit_staged is not None:
                merit_fn = merit_staged.assemble(lib.functions)
            self.library_path = lib.path
            compile_s, self.load_time_s = lib.build_time_s, lib.load_time_s
        self._lin, self._qp = Evaluator(lin), qp_eval
        # riccati's feedback reads the linearisation point in place (OcpQp.feedback).
        self._riccati = isinstance(qp_eval, OcpQp)
        if self._riccati:
            qp_eval.bind_point(self._lin.ins["w"])
        # The QP reads the linearisation's outputs in place (no copies, no DM).
        shared = ["g"] + (["h"] if self._exact is None else [])
        if self._screen is None:
            shared += ["a", "lba", "uba"]
        for name in shared:
            self._qp.share(name, self._lin.outs[name])
        # riccati's rare failure (its classical Riccati recursion loses positive definiteness
        # on some degenerate, nearly solved QPs: once in the ~2800 QPs of the twelve built-in
        # scenarios' closed loops) is solved again by HPIPM, on the same arrays.
        self._rescue: Evaluator | None = None
        self.rescued = 0  # QPs HPIPM solved after riccati failed
        if qp_name == "riccati":
            hpipm = make_qp("rti_qp_rescue", sp_h, qp_sp_a, qp_lay, replace(opts, qp_options={}))
            self._rescue = Evaluator(hpipm, rebind=True)
            for name, array in self._qp.ins.items():
                self._rescue.share(name, array)
        self._kernel_clock = NativeClock()
        self._fill = (
            None
            if self._screen is None
            else ScreenKernel(
                self._screen, self._lin.outs, self._qp.ins, screen_library(), self._kernel_clock
            )
        )
        self._fast = None if fb is None else CompiledFeedback(fb, self._qp.ins, self._lin.ins["w"])
        # The whole step in C: the generated linearisation, then HPIPM's generated feedback
        # or the riccati solver (compiled C in every case).
        self.compiled = self._fast is not None or (cg is not None and qp_name == "riccati")
        self._rows: np.ndarray | None = None  # full QP row of each screened row
        self._ready = False
        self._prepare_ms = 0.0
        self._prepare_t0 = 0.0  # perf_counter() when the last prepare() began [s]
        self._merit = Merit(tr, merit_fn) if merit_fn is not None else None
        # Levenberg–Marquardt damping of every QP of an iterating step (:mod:`.sqp`), on the
        # Hessian's diagonal nonzeros (the regularisation's εI keeps all of them).
        self._damping = Damping(opts.damping if self.max_iterations > 1 else 0.0)
        rows, cols = sp_h.get_triplet()
        self._diag = np.flatnonzero(np.asarray(rows) == np.asarray(cols))
        self.last_sqp: SqpReport | None = None  # how the last feedback's iterations went
        self.build_time_s = compile_s  # the Backend protocol's meaning: C generation + gcc
        self.compiled_time_s = 0.0
        self.setup_time_s = time.perf_counter() - t0

    def usual_parts(self, bounds: np.ndarray) -> UsualParts | None:
        """The pieces of :meth:`prepare` and :meth:`feedback` for a caller that chains them in
        C with the variable bounds in ``bounds`` (2, n_w), where every QP of a step is a
        riccati QP (the Gauss–Newton Hessian, the riccati solver compiled, the screening
        compiled if any), with the SQP iterations after the first where a step iterates
        (:attr:`UsualParts.sqp`); else ``None``. After such a call, :meth:`took_usual` does
        the bookkeeping."""
        qp = self._qp
        if not (self._riccati and self._fast is None and self._exact is None):
            return None
        screen = None if self._fill is None else self._fill.entry
        if self._fill is not None and screen is None:
            return None
        entry, finite, status = qp.feedback_entry(bounds)
        lin = self._lin
        rows = None if self._fill is None else self._fill.rows
        sqp = None
        if self._merit is not None:
            opts, merit = self.options, self._merit.evaluator
            sqp = SqpParts(
                self.max_iterations, opts.tol, opts.max_first_step, opts.time_budget_ms,
                lin.buffer_address, lin.ins["w"], lin.outs["h"], self._diag, lin.outs["g"],
                screen, entry, finite, status, entry.output, qp.outs["lam_a"], qp.outs["lam_x"],
                self.layout.sign, rows, merit.buffer_address, merit.ins["w"], merit.ins["p"],
                merit.outs["r"], merit.outs["v"], self.transcription.linear_cost, lin.ins["p"],
            )  # fmt: skip
        return UsualParts(lin.ins["w"], lin.ins["p"], lin.buffer_address, screen, entry,
                          finite, status, qp.outs["lam_a"], qp.outs["lam_x"], self.layout.sign,
                          rows, sqp)  # fmt: skip

    def start_damping(self, cold: bool) -> float:
        """The Levenberg–Marquardt ``μ`` the next iterating step starts from, as
        :meth:`prepare` sets it: the initial one from a guess without multipliers (``cold``)
        [cost units per (unit of w)²; 0: none]."""
        return self._damping.initial if cold else self._damping.value

    def took_usual(self, compiled_s: float, qp_ran: bool, sqp: SqpReport | None = None) -> None:
        """After a C call through :meth:`usual_parts`: its time inside the linearisation and
        the QP [s] (its caller counts the kernels'), whether the QP ran, and how its SQP
        iterations went where they ran to the end (their damping kept for the next step)."""
        self.compiled_time_s += compiled_s
        self._ready = False
        if self._fill is not None:  # the call screened: its rows, as _screened keeps them
            self._rows = self._fill.rows
        if qp_ran:
            self._qp.took()
        if sqp is not None:
            self._damping.value = sqp.damping
            self.last_sqp = sqp

    def usual_result(
        self, solved: bool, lbw: np.ndarray, ubw: np.ndarray, t0: float
    ) -> SolveResult:
        """The result of the QP a C call through :meth:`usual_parts` ran, as :meth:`feedback`
        gives it: its step if ``solved`` (with a finite step), else a failure rescued by HPIPM
        as there, for the bounds it used."""
        if solved:
            return self._solved(self._qp.step.copy(), self._qp.outs, t0)
        return self._after_qp(lbw, ubw, t0)

    @property
    def kernel_time_s(self) -> float:
        """A running total of the time inside the screening's C calls [s]."""
        return self._kernel_clock.total_s

    # -- the split ----------------------------------------------------------------------------
    def prepare(self, p: np.ndarray, guess: Guess) -> None:
        """Linearise at ``guess.w`` for parameters ``p`` (everything but the measurement)."""
        self._prepare_t0 = t0 = time.perf_counter()
        lin = self._lin
        np.copyto(lin.ins["w"], guess.w)
        np.copyto(lin.ins["p"], p)
        self._ready = False
        t1 = time.perf_counter()
        status = lin()
        self.compiled_time_s += time.perf_counter() - t1
        if status != 0:
            raise RuntimeError("rti: evaluating the linearisation failed")
        if self._exact is not None:
            self._qp.ins["h"][:] = self._convexified(guess.w, p, guess.lam_g)
        if guess.lam_g is None:  # a cold start: the damping starts again too
            self._damping.reset()
        if self._damping.value > 0.0:
            self._qp.ins["h"][self._diag] += self._damping.value
        if self._fill is not None:
            self._screened()
        self._ready = True
        self._prepare_ms = (time.perf_counter() - t0) * 1e3

    def feedback(self, lbw: np.ndarray, ubw: np.ndarray) -> SolveResult:
        """Solve the prepared QP for this step's variable bounds (``x_0`` = measurement), then
        iterate while ``max_iterations``, ``tol`` and ``time_budget_ms`` allow (:mod:`.sqp`)."""
        first = self._qp_step(lbw, ubw)
        if self._merit is None:
            return first
        started, p = self._prepare_t0, self._lin.ins["p"].copy()

        def qp_step(guess: Guess) -> SolveResult:
            self.prepare(p, guess)
            return self._qp_step(lbw, ubw)

        opts = self.options
        budget = Budget(self.max_iterations, opts.tol, opts.time_budget_ms, opts.max_first_step)
        first_step = float(np.abs(first.w - self._lin.ins["w"]).max())
        res, self.last_sqp = iterate(
            first,
            first_step,
            p,
            budget,
            self._merit,
            qp_step,
            lambda: self._lin.outs["g"],
            started,
            self._damping,
        )
        return replace(res, solve_time_ms=(time.perf_counter() - started) * 1e3)

    def _qp_step(self, lbw: np.ndarray, ubw: np.ndarray) -> SolveResult:
        """One QP at the prepared linearisation and its full step."""
        if not self._ready:
            raise RuntimeError("rti: feedback() needs a prepare() first")
        t0 = time.perf_counter()
        self._ready = False  # one feedback per linearisation
        if self._fast is not None:
            return self._compiled_feedback(lbw, ubw, t0)
        qp, w = self._qp, self._lin.ins["w"]
        if self._riccati:  # bounds, QP, step and clip in one call into C
            t1 = time.perf_counter()
            w_next = qp.feedback(lbw, ubw)
            self.compiled_time_s += time.perf_counter() - t1
            if w_next is not None:
                return self._solved(w_next.copy(), qp.outs, t0)
        else:
            np.subtract(lbw, w, out=qp.ins["lbx"])
            np.subtract(ubw, w, out=qp.ins["ubx"])
            t1 = time.perf_counter()
            qp()  # in place, no DM (see buffers.Evaluator's ``rebind``)
            self.compiled_time_s += time.perf_counter() - t1
        return self._after_qp(lbw, ubw, t0)

    def _after_qp(self, lbw: np.ndarray, ubw: np.ndarray, t0: float) -> SolveResult:
        """The result of a QP that ran on the prepared data: riccati's failure rescued by
        HPIPM, or another solver's step clipped to the bounds."""
        qp, w = self._qp, self._lin.ins["w"]
        stats = qp.stats()
        if not stats.get("success", False) and stats.get("retryable") and self._rescue is not None:
            qp = self._rescue  # reads the same arrays
            t1 = time.perf_counter()
            qp()
            self.compiled_time_s += time.perf_counter() - t1
            stats = qp.stats()
            self.rescued += bool(stats.get("success", False))
        dw = qp.outs["x"]
        if not stats.get("success", False) or not all_finite(dw):
            return self._failed(w, str(stats.get("return_status", "unknown")), t0)
        # On the bounds exactly: w + (lbw − w) can miss x_0's by 1e-12, which times its
        # multipliers (~1e4) is 1e-8 of cost, above what the line search compares near the
        # optimum.
        return self._solved(_clip(w + dw, lbw, ubw), qp.outs, t0)

    def _solved(self, w: np.ndarray, outs: dict[str, np.ndarray], t0: float) -> SolveResult:
        """The result of a solved QP: its step ``w`` (owned) and its multipliers (copied)."""
        return SolveResult(
            w=w,
            lam_w=outs["lam_x"].copy(),
            lam_g=self._nlp_multipliers(outs["lam_a"]),
            success=True,
            status="qp_solved",
            iterations=1,
            solve_time_ms=self._prepare_ms + (time.perf_counter() - t0) * 1e3,
        )

    def solve(self, p: np.ndarray, lbw: np.ndarray, ubw: np.ndarray, guess: Guess) -> SolveResult:
        self.prepare(p, guess)
        return self.feedback(lbw, ubw)

    # -- helpers ------------------------------------------------------------------------------
    def _compiled_feedback(self, lbw: np.ndarray, ubw: np.ndarray, t0: float) -> SolveResult:
        t1 = time.perf_counter()
        fb = self._fast(lbw, ubw)
        self.compiled_time_s += time.perf_counter() - t1
        if not fb.ok:
            return self._failed(self._lin.ins["w"], "hpipm status ≠ 0 (compiled)", t0)
        # On the bounds exactly, as in _qp_step.
        outs = {"lam_x": fb.lam_x, "lam_a": fb.lam_a}
        return self._solved(_clip(fb.w.copy(), lbw, ubw), outs, t0)

    def _screened(self) -> None:
        """Write the QP's constraint data with only the kept rows (see :mod:`.screening`)."""
        self._rows = self._fill()

    def _nlp_multipliers(self, lam: np.ndarray) -> np.ndarray:
        """The multipliers of the QP's rows as the NLP constraints' (0 on rows left out by
        screening), a new array."""
        if self._screen is None:
            return self.layout.to_nlp(lam)
        full = np.zeros(self.transcription.n_g)
        full[self._rows] = lam
        full *= self.layout.sign  # to_nlp, in place
        return full

    def _failed(self, w: np.ndarray, why: str, t0: float) -> SolveResult:
        tr = self.transcription
        return SolveResult(
            w=w.copy(),
            lam_w=np.zeros(tr.n_w),
            lam_g=np.zeros(tr.n_g),
            success=False,
            status=f"qp_failed: {why}",
            iterations=1,
            solve_time_ms=self._prepare_ms + (time.perf_counter() - t0) * 1e3,
        )

    def _convexified(self, w: np.ndarray, p: np.ndarray, lam_g: np.ndarray | None) -> np.ndarray:
        """Nonzeros of the exact Lagrangian Hessian with each stage block's eigenvalues
        clipped (demonstration of the hazard, not for use)."""
        tr = self.transcription
        lam = np.zeros(tr.n_g) if lam_g is None else lam_g
        H = self._exact.call([w, p, lam])[0].full()
        H = clip_eigenvalues(H, self._blocks, max(EXACT_FLOOR, self.options.regularization))
        rows, cols = self._sp_h.get_triplet()
        return H[rows, cols]


def _clip(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``np.clip(x, lo, hi)`` in place, the same bits, at a quarter of its cost."""
    np.maximum(x, lo, out=x)
    return np.minimum(x, hi, out=x)


def _block_sparsity(blocks: list[np.ndarray], tr: Transcription) -> cs.Sparsity:
    """Dense diagonal blocks on the stage blocks."""
    pattern = cs.DM(tr.n_w, tr.n_w)
    for idx in blocks:
        pattern[idx.tolist(), idx.tolist()] = 1
    return pattern.sparsity()


def _tag(tr: Transcription, *, staged: bool = False) -> str:
    """The cache directory's label (the key is the hash). The stage Functions are the same at
    every horizon (:mod:`.stage_map`): their label leaves the sizes out, so that every horizon
    finds the same library."""
    sizes = "_stages" if staged else f"_N{tr.N}_w{tr.n_w}_g{tr.n_g}"
    return f"rti_{tr.problem.robot.name}{sizes}".replace("-", "_")
