"""The compiled feedback: QP, step and multipliers in one call into generated C.

The preparation is the linearisation Function (``linearise.gauss_newton_qp``, SX, compiled);
the feedback is one MX Function around the same HPIPM ``conic`` the interpreted path calls::

    (h, g, a, lba, uba, w, lbw, ubw) -> (w_next = w + Δw, lam_x, lam_a)

with ``lbw − w ≤ Δw ≤ ubw − w``. Both go into one library through :mod:`cnmpc.solvers.codegen`
(its key hashes the serialized Functions, so a changed problem gets a new library). The
feedback reads the QP's data from the arrays the interpreted QP reads (shared, no copies), so
screening (:mod:`.screening`, in NumPy during the preparation) feeds both paths alike. HPIPM's
failure (any status but 0) is the call's nonzero return code.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import NamedTuple

import casadi as cs
import numpy as np

from cnmpc._validate import all_finite
from cnmpc.solvers.codegen import CodegenOptions, compile_library
from cnmpc.solvers.rti.buffers import Evaluator
from cnmpc.solvers.rti.hpipm_c import hpipm_deps
from cnmpc.solvers.rti.stage_map import StageMap

#: The QP data the feedback reads (names as ``conic`` takes them).
QP_DATA = ("h", "g", "a", "lba", "uba")
#: Operations of the linearisation up to which ``codegen=None`` compiles it (fixed-pose 25 k,
#: fixed-pose-obstacles 106 k, panda-self-collision 133 k; mobile-lwr4-platform 149 k, the
#: mobile constrained cases and the other Panda scenes 188–207 k).
AUTO_CODEGEN_LIMIT = 140_000
#: Operations of the distinct stage Functions (:mod:`.stage_map`) up to which ``codegen=None``
#: compiles them: mobile-trajectory-constrained's three (297, 18.7 k and 24.7 k, at any
#: horizon) build in about 3 s.
AUTO_CODEGEN_STAGED_LIMIT = 150_000
_log = logging.getLogger("cnmpc")


class Feedback(NamedTuple):
    """One compiled feedback's result (views of the evaluator's outputs: copy to keep).

    Attributes:
        ok: HPIPM converged (status 0) and the step is finite.
        w: the new iterate ``w + Δw``.
        lam_x, lam_a: the QP's multipliers of the variable bounds and of its rows.
    """

    ok: bool
    w: np.ndarray
    lam_x: np.ndarray
    lam_a: np.ndarray


class CompiledLibrary(NamedTuple):
    """The compiled preparation and feedback, their library, and the times of getting them
    [s]."""

    prepare: cs.Function
    feedback: cs.Function
    path: Path
    build_time_s: float
    load_time_s: float


def small_enough_to_compile(lin: cs.Function, staged: StageMap | None = None) -> bool:
    """Whether the default (``codegen=None``) compiles this linearisation.

    In one C function (HPIPM's compiled feedback) the first build takes up to about a minute
    at :data:`AUTO_CODEGEN_LIMIT` operations and grows faster than linearly (measured at
    ``-O1`` on 2 loaded cores: 25 k operations 6.5 s, 106 k 65 s, 188 k 226 s; on one quieter
    core 133 k took about 38 s). Cut by stage with the identical stages as one Function
    (``staged``, :mod:`.stage_map`), it is three Functions of up to 25 k operations, compiled in
    parallel in a few seconds whatever the horizon, up to :data:`AUTO_CODEGEN_STAGED_LIMIT`
    in all. A larger one stays interpreted, with one log line saying how to compile it
    anyway."""
    if staged is None:
        n, fits = lin.n_instructions(), lin.n_instructions() <= AUTO_CODEGEN_LIMIT
    else:
        n = sum(staged.operations)
        fits = n <= AUTO_CODEGEN_STAGED_LIMIT and max(staged.operations) <= AUTO_CODEGEN_LIMIT
    if fits:
        return True
    _log.warning(
        "cnmpc: rti step of %d operations not compiled by default (a first build takes minutes); "
        "solver_options={'codegen': True} compiles it once",
        n,
    )
    return False


def feedback_function(qp: cs.Function, n_w: int) -> cs.Function:
    """``(h, g, a, lba, uba, w, lbw, ubw) -> (w_next, lam_x, lam_a)`` around ``qp``.

    Args:
        qp: a ``casadi.conic`` (HPIPM, for code generation).
        n_w: number of NLP variables.
    """
    data = [cs.MX.sym(name, qp.sparsity_in(name)) for name in QP_DATA]
    w, lbw, ubw = (cs.MX.sym(name, n_w) for name in ("w", "lbw", "ubw"))
    sol = qp(**dict(zip(QP_DATA, data, strict=True)), lbx=lbw - w, ubx=ubw - w)
    return cs.Function(
        "rti_feedback",
        [*data, w, lbw, ubw],
        [w + sol["x"], sol["lam_x"], sol["lam_a"]],
        [*QP_DATA, "w", "lbw", "ubw"],
        ["w_next", "lam_x", "lam_a"],
    )


def compile_step(
    tag: str, lin: cs.Function, qp: cs.Function, n_w: int, opts: CodegenOptions
) -> CompiledLibrary:
    """The linearisation and the feedback around ``qp``, compiled into one cached library."""
    fb = feedback_function(qp, n_w)
    lib = compile_library(tag, [lin, fb], opts, hpipm_deps())
    fns = lib.functions
    return CompiledLibrary(
        fns[lin.name()], fns[fb.name()], lib.path, lib.build_time_s, lib.load_time_s
    )


class CompiledFeedback:
    """The compiled feedback bound to the arrays it reads.

    Args:
        fn: the loaded feedback (:func:`feedback_function`'s signature).
        qp_ins: the interpreted QP's input arrays (``h, g, a, lba, uba``), read in place.
        w: the linearisation point, read in place.
    """

    def __init__(self, fn: cs.Function, qp_ins: dict[str, np.ndarray], w: np.ndarray) -> None:
        # HPIPM's generated code, like the plugin, uses the array of output pointers as
        # scratch (see buffers.Evaluator): re-point it before every call.
        self._ev = ev = Evaluator(fn, rebind=True)
        for name in QP_DATA:
            ev.share(name, qp_ins[name])
        ev.share("w", w)
        self._lbw, self._ubw = ev.ins["lbw"], ev.ins["ubw"]
        self._out = ev.outs

    def __call__(self, lbw: np.ndarray, ubw: np.ndarray) -> Feedback:
        """The QP for these variable bounds [NLP units], solved, and the full step taken."""
        np.copyto(self._lbw, lbw)
        np.copyto(self._ubw, ubw)
        ok = self._ev() == 0
        out = self._out
        w = out["w_next"]
        return Feedback(ok and all_finite(w), w, out["lam_x"], out["lam_a"])
