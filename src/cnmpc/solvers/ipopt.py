"""IPOPT through CasADi with exact Hessians: the paper's solver and our reference."""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import casadi as cs
import numpy as np

from cnmpc.ocp.transcription import Transcription
from cnmpc.solvers.base import Guess, SolveResult
from cnmpc.solvers.deadline import IterationDeadline, primal_feasible, slack_indices
from cnmpc.solvers.nlp_pair import cold_and_warm

#: IPOPT settings measured to matter on these problems (docs/solvers.md): a warm start from
#: the shifted primal-dual solution with small bound pushes and a small initial barrier.
DEFAULT_OPTIONS: dict[str, Any] = {
    "tol": 1e-8,
    "acceptable_tol": 1e-6,
    "max_iter": 200,
    "print_level": 0,
    "linear_solver": "mumps",
    "mu_strategy": "adaptive",
}
WARM_OPTIONS: dict[str, Any] = {
    "warm_start_init_point": "yes",
    "mu_init": 1e-4,
    "warm_start_bound_push": 1e-6,
    "warm_start_slack_bound_push": 1e-6,
    "warm_start_mult_bound_push": 1e-6,
}
_OK = {"Solve_Succeeded", "Solved_To_Acceptable_Level"}
#: IPOPT stopped at ``max_wall_time`` (the controller's budget): its iterate is used when it is
#: primal feasible (:data:`cnmpc.solvers.deadline.TIMED_OUT_PRIMAL`).
TIMED_OUT = "Maximum_WallTime_Exceeded"


class IpoptBackend:
    """IPOPT with exact Hessians. The first solve starts cold; later ones warm.

    Options: IPOPT's own plus ``codegen``: ``True`` or a
    :class:`~cnmpc.solvers.codegen.CodegenOptions` to evaluate the NLP's functions as compiled
    C (cached on disk, see ``docs/solvers.md``). ``max_wall_time`` [s] limits the warm solves
    only: the cold one is the controller's warm-up (:meth:`Controller.warm_up`), before the loop.
    Before the limit, an iteration that would overrun it is not started
    (:mod:`cnmpc.solvers.deadline`). A solve stopped there returns its iterate as a success when it is primal feasible
    (``deadline.TIMED_OUT_PRIMAL``), else as a failure (the controller then falls back on its plan).

    Attributes:
        build_time_s: generating and compiling C [s]; 0.0 on a cache hit or without codegen.
        load_time_s: loading the compiled library into the solvers [s]; 0.0 without codegen.
    """

    name = "ipopt"

    def __init__(
        self, transcription: Transcription, options: Mapping[str, Any] | None = None
    ) -> None:
        self.transcription = transcription
        casadi_options = {"print_time": False, "error_on_fail": False, "calc_lam_p": False}
        tr = transcription
        limit = (options or {}).get("max_wall_time")
        self._deadline: IterationDeadline | None = None
        warm_casadi: dict[str, Any] = {}
        if isinstance(limit, int | float) and not isinstance(limit, bool) and limit > 0:
            self._deadline = IterationDeadline(tr.n_w, tr.n_g, tr.p.numel(), float(limit))
            warm_casadi["iteration_callback"] = self._deadline
        pair = cold_and_warm(
            "ipopt",
            transcription.nlp(),
            casadi_options,
            options,
            DEFAULT_OPTIONS,
            WARM_OPTIONS,
            warm_only=("max_wall_time",),
            warm_casadi_options=warm_casadi,
        )
        self._cold, self._warm = pair.cold, pair.warm
        self.build_time_s, self.load_time_s = pair.build_time_s, pair.load_time_s
        self._lbg, self._ubg = transcription.lbg, transcription.ubg
        self._slacks = slack_indices(transcription)
        self._g = cs.Function("g", [tr.w, tr.p], [tr.g])

    def solve(self, p: np.ndarray, lbw: np.ndarray, ubw: np.ndarray, guess: Guess) -> SolveResult:
        warm = guess.lam_g is not None
        solver = self._warm if warm else self._cold
        args = {"x0": guess.w, "p": p, "lbx": lbw, "ubx": ubw, "lbg": self._lbg, "ubg": self._ubg}
        if warm:
            args["lam_x0"], args["lam_g0"] = guess.lam_w, guess.lam_g
        if warm and self._deadline is not None:
            self._deadline.start()
        t0 = time.perf_counter()
        sol = solver(**args)
        dt = (time.perf_counter() - t0) * 1e3
        stats = solver.stats()
        status = str(stats.get("return_status", "unknown"))
        w = np.asarray(sol["x"]).ravel()
        timed_out = status == TIMED_OUT or (
            warm and self._deadline is not None and self._deadline.stopped
        )
        success = status in _OK or (timed_out and self._feasible(w, p, lbw, ubw))
        return SolveResult(
            w=w,
            lam_w=np.asarray(sol["lam_x"]).ravel(),
            lam_g=np.asarray(sol["lam_g"]).ravel(),
            success=success,
            status=status,
            iterations=int(stats.get("iter_count", 0)),
            solve_time_ms=dt,
        )

    def _feasible(self, w: np.ndarray, p: np.ndarray, lbw: np.ndarray, ubw: np.ndarray) -> bool:
        """Whether ``w`` satisfies every constraint and bound to ``TIMED_OUT_PRIMAL``, with the
        obstacle slacks at zero."""
        if not np.all(np.isfinite(w)):
            return False
        g = np.asarray(self._g(w, p)).ravel()
        return primal_feasible(w, g, (lbw, ubw), (self._lbg, self._ubg), slacks=self._slacks)
