"""fatrop through CasADi: a structure-exploiting interior-point method on the same NLP.

fatrop factorises the KKT system stage by stage (a Riccati recursion), so each iteration
costs O(N) instead of a sparse factorisation of the whole system. It needs the NLP in its
stage form: per stage k the dynamics ``x_{k+1} = f(x_k, u_k)`` and then the path constraints
on ``(x_k, u_k)``. Our transcription puts the constraints on ``x_{k+1}`` right after the
dynamics of stage k, so :func:`stage_order` moves them behind the dynamics of stage k+1 (the
last ones to the end); multipliers are mapped back. With that order ``structure_detection=
"auto"`` finds ``nx``, ``nu`` and ``ng`` itself.

CasADi 3.8's fatrop takes no dual warm start (no ``warm_start_*`` options): only the primal
guess is used.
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
from cnmpc.solvers.codegen import CodegenOptions, as_codegen_options, compiled_nlpsol

#: fatrop's own options (``fatrop`` dict), overridable by the caller. fatrop's tolerance is
#: unscaled: with costs of order 1e4 (pose weights 1e3–1e4) 1e-8 stalls at a dual infeasibility
#: of ~1e-6 and ends in a failed restoration, so 1e-6 (IPOPT's scaled 1e-8 is about as tight).
DEFAULT_OPTIONS: dict[str, Any] = {"tol": 1e-6, "max_iter": 200, "print_level": 0}
#: For a guess shifted from the last solution: a small initial barrier (measured on
#: fixed-pose-obstacles: 25 → ~10 iterations per step). A cold start needs fatrop's default.
WARM_OPTIONS: dict[str, Any] = {"mu_init": 1e-4, "bound_push": 1e-6}
_OK = {"SOLVER_RET_SUCCESS"}


def stage_order(tr: Transcription) -> np.ndarray:
    """Row permutation of ``tr.g`` into fatrop's stage order: ``g_fatrop = g[perm]``.

    ``tr.g`` is ``[dyn_0, P_1, dyn_1, P_2, …, dyn_{N−1}, P_N]`` with ``P_j`` on ``x_j``
    (``tr.ng[j]`` rows); fatrop wants ``[dyn_0, dyn_1, P_1, dyn_2, P_2, …, P_{N−1}, P_N]``.
    """
    dyn, path, offset = [], [], 0
    for k in range(tr.N):
        dyn.append(np.arange(offset, offset + tr.nx))
        offset += tr.nx
        path.append(np.arange(offset, offset + tr.ng[k + 1]))  # rows on x_{k+1}
        offset += tr.ng[k + 1]
    parts = [dyn[0]]
    for k in range(1, tr.N):
        parts += [dyn[k], path[k - 1]]
    parts.append(path[-1])
    return np.concatenate(parts).astype(int)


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
        user = dict(options or {})
        codegen = as_codegen_options(user.pop("codegen", False))
        self._perm = stage_order(tr)
        self._lbg, self._ubg = tr.lbg[self._perm], tr.ubg[self._perm]
        nlp = {"x": tr.w, "p": tr.p, "f": tr.cost(), "g": tr.g[self._perm.tolist()]}
        opts = {
            "structure_detection": "auto",
            "equality": [bool(e) for e in self._lbg == self._ubg],
            "expand": True,
            "print_time": False,
            "error_on_fail": False,
            "calc_lam_p": False,
        }
        cold = {**DEFAULT_OPTIONS, **user}
        warm = {**cold, **{k: v for k, v in WARM_OPTIONS.items() if k not in user}}
        self.build_time_s = self.load_time_s = 0.0
        self._cold, self._warm = (
            self._build(f"fatrop_{kind}", nlp, {**opts, "fatrop": fopts}, codegen)
            for kind, fopts in (("cold", cold), ("warm", warm))
        )

    def _build(
        self, name: str, nlp: dict[str, cs.SX], opts: dict[str, Any], codegen: CodegenOptions | None
    ) -> cs.Function:
        if codegen is None:
            return cs.nlpsol(name, "fatrop", nlp, opts)
        # Both solvers share one library: fatrop's own options are not part of its key.
        built = compiled_nlpsol(name, "fatrop", nlp, opts, codegen)
        self.build_time_s += built.build_time_s
        self.load_time_s += built.load_time_s
        return built.solver

    def solve(self, p: np.ndarray, lbw: np.ndarray, ubw: np.ndarray, guess: Guess) -> SolveResult:
        args = {"x0": guess.w, "p": p, "lbx": lbw, "ubx": ubw, "lbg": self._lbg, "ubg": self._ubg}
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
        lam_g = np.empty(len(self._perm))
        lam_g[self._perm] = np.asarray(sol["lam_g"]).ravel()
        return SolveResult(
            w=np.asarray(sol["x"]).ravel(),
            lam_w=np.asarray(sol["lam_x"]).ravel(),
            lam_g=lam_g,
            success=bool(stats.get("success", False)) and status in _OK,
            status=status,
            iterations=int(stats.get("iter_count", 0)),
            solve_time_ms=dt,
        )
