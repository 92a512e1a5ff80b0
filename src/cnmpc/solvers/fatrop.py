"""fatrop through CasADi: a structure-exploiting interior-point method on the same NLP.

fatrop factorises the KKT system stage by stage (a Riccati recursion), so each iteration
costs O(N) instead of a sparse factorisation of the whole system. It needs the NLP in its
stage form: per stage k the dynamics ``x_{k+1} = f(x_k, u_k)`` and then the path constraints
on ``(x_k, u_k)``, the terminal ones last. The transcription emits exactly that order (rows
``x_{k+1} − f(x_k, u_k)``; negated, CasADi 3.8's fatrop raises in the solve), so the NLP goes
in as is and ``structure_detection="auto"`` finds ``nx``, ``nu`` and ``ng`` itself.

CasADi 3.8's fatrop takes no dual warm start (no ``warm_start_*`` options): only the primal
guess is used.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from cnmpc.errors import InputError
from cnmpc.ocp.transcription import Transcription
from cnmpc.solvers.base import Guess, SolveResult
from cnmpc.solvers.nlp_pair import cold_and_warm

#: fatrop's own options (``fatrop`` dict), overridable by the caller. fatrop's tolerance is
#: unscaled: with costs of order 1e4 (pose weights 1e3–1e4) 1e-8 stalls at a dual infeasibility
#: of ~1e-6 and ends in a failed restoration, so 1e-6 (IPOPT's scaled 1e-8 is about as tight).
DEFAULT_OPTIONS: dict[str, Any] = {"tol": 1e-6, "max_iter": 200, "print_level": 0}
#: For a guess shifted from the last solution: a small initial barrier (measured on
#: fixed-pose-obstacles: 25 → ~10 iterations per step). A cold start needs fatrop's default.
WARM_OPTIONS: dict[str, Any] = {"mu_init": 1e-4, "bound_push": 1e-6}
_OK = {"SOLVER_RET_SUCCESS"}


class FatropBackend:
    """fatrop with exact Hessians and a primal warm start.

    Options: fatrop's own (``tol``, ``max_iter``, ``mu_init``, ``print_level``, …) plus
    ``codegen``: ``True`` or a :class:`~cnmpc.solvers.codegen.CodegenOptions` to evaluate the
    NLP's functions as compiled C (cached on disk, see ``docs/solvers.md``).

    Attributes:
        build_time_s: generating and compiling C [s]; 0.0 on a cache hit or without codegen.
        load_time_s: loading the compiled library into the solver [s]; 0.0 without codegen.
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
        # The NLP in fatrop's stage order as is.
        pair = cold_and_warm(
            "fatrop", tr.nlp(), casadi_options, options, DEFAULT_OPTIONS, WARM_OPTIONS
        )
        self._cold, self._warm = pair.cold, pair.warm
        self.build_time_s, self.load_time_s = pair.build_time_s, pair.load_time_s

    def solve(self, p: np.ndarray, lbw: np.ndarray, ubw: np.ndarray, guess: Guess) -> SolveResult:
        tr = self.transcription
        args = {"x0": guess.w, "p": p, "lbx": lbw, "ubx": ubw, "lbg": tr.lbg, "ubg": tr.ubg}
        # A guess with multipliers was shifted from a solution (fatrop itself ignores them).
        solver = self._warm if guess.lam_g is not None else self._cold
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
        return SolveResult(
            w=np.asarray(sol["x"]).ravel(),
            lam_w=np.asarray(sol["lam_x"]).ravel(),
            lam_g=np.asarray(sol["lam_g"]).ravel(),
            success=bool(stats.get("success", False)) and status in _OK,
            status=status,
            iterations=int(stats.get("iter_count", 0)),
            solve_time_ms=dt,
        )
