"""fatrop through CasADi: a structure-exploiting interior-point method on the same NLP.

fatrop factorises the KKT system stage by stage (a Riccati recursion), so each iteration
costs O(N) instead of a sparse factorisation of the whole system. It needs the NLP in its
stage form: per stage k the dynamics ``x_{k+1} = f(x_k, u_k)`` and then the path constraints
on ``(x_k, u_k)``, the terminal ones last. The transcription emits exactly that order (rows
``x_{k+1} − f(x_k, u_k)``; negated, CasADi 3.8's fatrop raises in the solve), so the NLP goes
in as is and ``structure_detection="auto"`` finds ``nx``, ``nu`` and ``ng`` itself.

Two things IPOPT does that fatrop does not, done here (docs/solvers.md, measurements):

* **Objective scaling.** fatrop solves the problem as given; IPOPT scales the cost so that
  its largest gradient entry is at most 100. The exact slack penalties (1e5–1e6 per metre²)
  and pose weights make gradients of 1e4–1e6, against which fatrop's barrier (``mu_init``)
  and regularisation are negligible: fixed-pose-obstacles failed 98 of 100 steps. The cost
  goes in times a scale, a parameter set per solve like IPOPT's; multipliers come back
  unscaled.
* **A consistent guess.** CasADi's fatrop takes no dual warm start (no ``warm_start_*``
  options), and the shifted guess breaks the dynamics where ``x_0`` is replaced by the
  measurement and the last command (after a guarded or fallback step by up to the whole
  velocity range) and at the repeated last stage. From there fatrop's filter falls into its
  restoration phase, which often fails. The guess is rolled out from ``x_0`` through the
  (linear) dynamics within the input and velocity bounds, and each stage's obstacle slack set
  to what its constraints need, so that the start is feasible up to the joint bounds.

And one for the controller's budget:

* **A time limit as iteration caps.** fatrop has no wall-time option; ``max_wall_time``
  caps the warm solver's iterations at what fits at the measured time per iteration, with a
  few caps built so that a busier machine gets a smaller one (:mod:`.fatrop_budget`).

A point where fatrop stops at its own acceptable level (CasADi reports a failure) is checked
here against the KKT conditions and returned as solved (``SOLVER_RET_ACCEPTABLE``).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import casadi as cs
import numpy as np

from cnmpc.errors import InputError
from cnmpc.ocp.transcription import Transcription
from cnmpc.solvers.base import Guess, SolveResult
from cnmpc.solvers.deadline import primal_feasible, slack_indices
from cnmpc.solvers.fatrop_budget import (
    REAL_TIME_TOL,
    bank_caps,
    capped_max_iter,
    choose_cap,
    iteration_cap,
    updated_iteration_time,
    wall_time_option,
)
from cnmpc.solvers.nlp_pair import build_solver, cold_and_warm, plugin_options

#: fatrop's own options (``fatrop`` dict), overridable by the caller. ``tol`` is on the scaled
#: problem (:data:`MAX_GRADIENT`). Measured against IPOPT at 1e-10 (largest primal difference):
#: 1e-6 left 4e-3 (panda-pose-obstacles, scale 1e-4), 1e-8 2e-4 and 1e-9 1e-5
#: (mobile-path-constrained, scale 1e-2), for one or two more iterations each.
DEFAULT_OPTIONS: dict[str, Any] = {"tol": 1e-9, "max_iter": 200, "print_level": 0}
#: The cost is scaled so that its largest gradient entry at the guess is at most this, as
#: IPOPT's default ``nlp_scaling_method="gradient-based"`` (``nlp_scaling_max_gradient``).
MAX_GRADIENT = 100.0
#: For a guess shifted from the last solution: a small initial barrier. A cold start needs
#: fatrop's default.
WARM_OPTIONS: dict[str, Any] = {"mu_init": 1e-4, "bound_push": 1e-6}
#: Obstacle slack of the rolled-out guess above what its constraints need [m²]: keeps the
#: tightest constraint off zero, where the barrier's first step would be cut short.
SLACK_MARGIN = 1e-4
#: A solve fatrop did not call a success is still used when its point is this close to a KKT
#: point of the scaled problem (dual) and feasible to this (primal) [m², rad]: fatrop's own
#: acceptable point (``tol_acceptable`` 1e-6 for ``acceptable_iter`` 15 iterations), which
#: CasADi reports as a failure. It stops there when regularisation stalls its dual
#: convergence along the redundant arm's null space (cost flat to ~1e-8 relative).
ACCEPTABLE_DUAL = 1e-6
ACCEPTABLE_PRIMAL = 1e-6
ACCEPTABLE = "SOLVER_RET_ACCEPTABLE"
_OK = {"SOLVER_RET_SUCCESS", ACCEPTABLE}
#: fatrop's status at its ``max_iter`` (here: the time budget's iteration cap).
CAPPED = "SOLVER_RET_UNKNOWN"


class FatropBackend:
    """fatrop with exact Hessians, a scaled cost and a rolled-out primal warm start.

    Options: fatrop's own (``tol``, ``max_iter``, ``mu_init``, ``print_level``, …) plus
    ``codegen``: ``True`` or a :class:`~cnmpc.solvers.codegen.CodegenOptions` to evaluate the
    NLP's functions as compiled C (cached on disk, see ``docs/solvers.md``), and
    ``max_wall_time`` [s], a time limit on the warm solves as IPOPT's. fatrop has no time
    limit of its own, so the limit becomes iteration caps on the warm solvers
    (:mod:`.fatrop_budget`): the iterations that fit in ``max_wall_time`` at the time per
    iteration of the first cold solve (the controller's warm-up), and fractions of that. The
    warm solvers are built after that solve; each warm solve runs the one with the largest
    cap that fits at the running estimate of the time per iteration, which every warm solve
    updates. Under a limit the warm solves stop at ``tol`` :data:`REAL_TIME_TOL` unless the
    caller set ``tol``.

    Attributes:
        build_time_s: generating and compiling C [s]; 0.0 on a cache hit or without codegen.
        load_time_s: loading the compiled library into the solver [s]; 0.0 without codegen.
        max_wall_time: the time limit on warm solves [s], or ``None``.
        iteration_cap: the most iterations a warm solve takes under ``max_wall_time`` (the
            largest cap); ``None`` before the first cold solve or without a limit.
        caps: the warm solvers' caps, largest first; ``()`` until then.
        iteration_time: the running estimate of the time per iteration [s]; 0.0 until then.
    """

    name = "fatrop"

    def __init__(
        self, transcription: Transcription, options: Mapping[str, Any] | None = None
    ) -> None:
        self.transcription = tr = transcription
        casadi_options = {
            "structure_detection": "auto",
            "equality": [bool(e) for e in tr.lbg == tr.ubg],
            "expand": True,
            "print_time": False,
            "error_on_fail": False,
            "calc_lam_p": False,
        }
        # The NLP in fatrop's stage order as is; its cost times a scale, the last parameter.
        scale = cs.SX.sym("objective_scale")
        cost = tr.cost()
        nlp = {"x": tr.w, "p": cs.vertcat(tr.p, scale), "f": scale * cost, "g": tr.g}
        self._gradient = cs.Function("grad_f", [tr.w, tr.p], [cs.gradient(cost, tr.w)])
        self._g = cs.Function("g", [tr.w, tr.p], [tr.g])
        # The scaled problem's Lagrangian gradient (CasADi's signs: ∇f + Jᵀλ_g + λ_w) and g,
        # to check a point fatrop stopped at without calling it a success.
        lam_w, lam_g = cs.SX.sym("lam_w", tr.n_w), cs.SX.sym("lam_g", tr.n_g)
        lagrangian = nlp["f"] + cs.dot(lam_g, tr.g) + cs.dot(lam_w, tr.w)
        self._kkt = cs.Function(
            "kkt", [tr.w, nlp["p"], lam_w, lam_g], [cs.gradient(lagrangian, tr.w), tr.g]
        )
        user = dict(options or {})
        self.max_wall_time = wall_time_option(user.pop("max_wall_time", None))
        self.iteration_cap: int | None = None
        self.caps: tuple[int, ...] = ()
        self.iteration_time = 0.0
        self._nlp, self._casadi_options = nlp, casadi_options
        warm_defaults = dict(WARM_OPTIONS)
        if self.max_wall_time is not None:
            warm_defaults["tol"] = REAL_TIME_TOL
        self._options = plugin_options(user, DEFAULT_OPTIONS, warm_defaults)
        self._warm: cs.Function | None = None
        self._bank: tuple[cs.Function, ...] = ()  # one warm solver per cap in ``caps``
        if self.max_wall_time is None:
            pair = cold_and_warm("fatrop", nlp, casadi_options, user, DEFAULT_OPTIONS, WARM_OPTIONS)
            self._cold, self._warm = pair.cold, pair.warm
            self.build_time_s, self.load_time_s = pair.build_time_s, pair.load_time_s
        else:  # the warm solver waits for the first cold solve's time per iteration
            self.build_time_s = self.load_time_s = 0.0
            self._cold = self._build("fatrop_cold", self._options.cold)

    def solve(self, p: np.ndarray, lbw: np.ndarray, ubw: np.ndarray, guess: Guess) -> SolveResult:
        tr = self.transcription
        w0 = rolled_out(tr, guess.w, lbw, ubw)
        if tr.has_slack:
            w0 = with_needed_slack(tr, w0, np.asarray(self._g(w0, p)).ravel(), SLACK_MARGIN)
        scale = objective_scale(np.asarray(self._gradient(w0, p)).ravel())
        args = {
            "x0": w0,
            "p": np.append(p, scale),
            "lbx": lbw,
            "ubx": ubw,
            "lbg": tr.lbg,
            "ubg": tr.ubg,
        }
        # A guess with multipliers was shifted from a solution (fatrop itself ignores them).
        warm = guess.lam_g is not None
        solver = self._warm_solver() if warm else self._cold
        bank = warm and bool(self._bank)
        t0 = time.perf_counter()
        try:
            sol = solver(**args)
        except RuntimeError as exc:
            if "option not supported" not in str(exc):
                raise
            detail = str(exc).strip().splitlines()[-1]
            raise InputError(f"fatrop rejected an option: {detail.split(': ')[-1]}") from None
        dt = (time.perf_counter() - t0) * 1e3
        stats = solver.stats()
        status = str(stats.get("unified_return_status", stats.get("return_status", "unknown")))
        w, lam_w, lam_g = (np.asarray(sol[k]).ravel() for k in ("x", "lam_x", "lam_g"))
        success = bool(stats.get("success", False)) and status in _OK
        if not success and self._acceptable(w, args["p"], lam_w, lam_g, lbw, ubw):
            status, success = ACCEPTABLE, True
        iterations = int(stats.get("iter_count", 0))
        capped = bank and iterations > 0
        if capped:
            self.iteration_time = updated_iteration_time(self.iteration_time, dt / 1e3 / iterations)
        if not success and capped and status == CAPPED:
            # Stopped by the time budget's iteration cap: its iterate, if feasible, as IPOPT's.
            g = np.asarray(self._g(w, p)).ravel()
            slacks = slack_indices(tr)
            success = primal_feasible(w, g, (lbw, ubw), (tr.lbg, tr.ubg), slacks=slacks)
        if not warm and self.max_wall_time is not None and self.iteration_cap is None:
            # The warm solvers with max_iter from the budget and this solve's time per iteration.
            self._build_bank(dt / 1e3 / max(iterations, 1))
        return SolveResult(
            w=w,
            lam_w=lam_w / scale,
            lam_g=lam_g / scale,
            success=success,
            status=status,
            iterations=iterations,
            solve_time_ms=dt,
        )

    def _warm_solver(self) -> cs.Function:
        if self._bank:
            return self._bank[choose_cap(self.caps, self.max_wall_time, self.iteration_time)]
        if self._warm is None:  # no budget, or no cold solve timed yet: uncapped
            self._warm = self._build("fatrop_warm", self._options.warm)
        return self._warm

    def _build_bank(self, per_iteration: float) -> None:
        """The warm solvers for the budget, at ``per_iteration`` [s] (the cold solve's)."""
        opts = self._options.warm
        cap = iteration_cap(self.max_wall_time, per_iteration, int(opts["max_iter"]))
        self.caps = bank_caps(cap)
        self._bank = tuple(
            self._build(f"fatrop_warm_{c}", {**opts, "max_iter": capped_max_iter(c)})
            for c in self.caps
        )
        self.iteration_cap, self.iteration_time = self.caps[0], per_iteration

    def _build(self, name: str, opts: Mapping[str, Any]) -> cs.Function:
        """One solver of the NLP with these fatrop options; its code times are added up."""
        built = build_solver(
            name, "fatrop", self._nlp, self._casadi_options, opts, self._options.codegen
        )
        self.build_time_s += built.build_time_s
        self.load_time_s += built.load_time_s
        return built.solver

    def _acceptable(
        self,
        w: np.ndarray,
        p: np.ndarray,
        lam_w: np.ndarray,
        lam_g: np.ndarray,
        lbw: np.ndarray,
        ubw: np.ndarray,
    ) -> bool:
        """Whether ``w`` with these (scaled) multipliers is an acceptable KKT point: the
        Lagrangian's gradient within :data:`ACCEPTABLE_DUAL`, constraints and bounds within
        :data:`ACCEPTABLE_PRIMAL`."""
        if not (
            np.all(np.isfinite(w)) and np.all(np.isfinite(lam_w)) and np.all(np.isfinite(lam_g))
        ):
            return False
        tr = self.transcription
        grad, g = (np.asarray(a).ravel() for a in self._kkt(w, p, lam_w, lam_g))
        primal = max(
            float(np.max(np.maximum(tr.lbg - g, g - tr.ubg), initial=0.0)),
            float(np.max(np.maximum(lbw - w, w - ubw), initial=0.0)),
        )
        return float(np.max(np.abs(grad))) <= ACCEPTABLE_DUAL and primal <= ACCEPTABLE_PRIMAL


def objective_scale(gradient: np.ndarray) -> float:
    """The factor on the cost that brings its largest gradient entry down to
    :data:`MAX_GRADIENT` (1.0 if it is not above)."""
    largest = float(np.max(np.abs(gradient), initial=0.0))
    return MAX_GRADIENT / largest if largest > MAX_GRADIENT else 1.0


def rolled_out(tr: Transcription, w: np.ndarray, lbw: np.ndarray, ubw: np.ndarray) -> np.ndarray:
    """``w`` within its bounds and through the dynamics from its ``x_0``: each stage's
    velocity change clipped so that it stays within its own bounds and the next velocity
    within the velocity limits, then ``x_{k+1} = f(x_k, u_k)``. Joints may end up outside
    their bounds (fatrop pushes them in); everything else is feasible."""
    w = np.clip(w, lbw, ubw)
    st, Ts = tr.stage, tr.problem.Ts
    for k in range(tr.N):
        x, u, nxt = tr.x_idx[k], tr.u_idx[k], tr.x_idx[k + 1]
        v_prev = w[x[st.v]]
        v = np.clip(v_prev + w[u[st.dv]], lbw[nxt[st.v]], ubw[nxt[st.v]])
        dv = np.clip(v - v_prev, lbw[u[st.dv]], ubw[u[st.dv]])
        w[u[st.dv]] = dv
        w[nxt[st.q]] = w[x[st.q]] + 0.5 * Ts * (2.0 * v_prev + dv)
        w[nxt[st.v]] = v_prev + dv
        if st.theta is not None:
            w[nxt[st.theta]] = w[x[st.theta]] + Ts * w[u[st.v_theta]]
        if st.slack is not None:
            w[nxt[st.slack]] = w[u[st.slack_input]]
    return w


def with_needed_slack(tr: Transcription, w: np.ndarray, g: np.ndarray, margin: float) -> np.ndarray:
    """``w`` with each stage's obstacle slack σ_j (and the input s_{j−1} that sets it) at what
    the stage's constraints ``d² − d_min² + σ_j ≥ 0`` need plus ``margin`` [m²]; ``g`` is the
    constraint vector at ``w``."""
    w = w.copy()
    st = tr.stage
    for j in range(1, tr.N + 1):
        rows = tr.path_rows[j]
        if not len(rows):
            continue
        sigma = w[tr.x_idx[j][st.slack]]
        need = max(0.0, -float(np.min(g[rows] - sigma))) + margin
        w[tr.x_idx[j][st.slack]] = w[tr.u_idx[j - 1][st.slack_input]] = need
    return w
