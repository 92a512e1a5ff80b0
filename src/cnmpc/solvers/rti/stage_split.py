"""The linearisation (or the merit function) cut into one Function per stage.

gcc's time on CasADi's straight-line C grows much faster than its length: the whole
``rti_gn_qp`` of mobile-trajectory-constrained (188 k operations, one C function) took
130–230 s at ``-O1``, each of its eleven stages (19–25 k operations) 2–4 s. Every nonzero of
the QP data belongs to one stage: ``H`` is block diagonal, each variable belongs to one stage,
and each constraint row to the stage whose dynamics or path constraints it is
(``Transcription.dyn_rows``, ``path_rows``). So stage ``k``'s Function computes exactly the
nonzeros of stage ``k`` (nothing twice). :mod:`.stage_map` then finds the stages that compute
the same thing, so that each distinct one is compiled once, and puts the outputs back in the
original order.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as cs
import numpy as np

from cnmpc.errors import CnmpcError
from cnmpc.ocp.transcription import Transcription

#: What decides the stage of each output's nonzeros: its column's variable (``h``), its
#: variable (``g``), its constraint row (``a``, ``lba``, ``uba``, ``v``: the merit's
#: violations), or its residual row (``r``: ``Transcription.residual_stages``).
STAGE_OF = {
    "h": "column",
    "g": "variable",
    "a": "row",
    "lba": "row",
    "uba": "row",
    "v": "row",
    "r": "residual",
}


@dataclass(frozen=True, eq=False)
class StageSplit:
    """A Function ``(w, p) -> outputs`` cut by stage.

    Attributes:
        whole: the Function that was cut.
        stages: one Function per stage ``k = 0..N``, ``(w, p) ->`` stage k's nonzeros of each
            output of ``whole`` (dense column vectors, in ``whole``'s order of nonzeros).
        nonzeros: per output, the positions in ``whole``'s nonzeros of each stage's part.
    """

    whole: cs.Function
    stages: tuple[cs.Function, ...]
    nonzeros: tuple[tuple[np.ndarray, ...], ...]

    @property
    def operations(self) -> tuple[int, ...]:
        """Operations of each stage's Function (what gcc's time grows with)."""
        return tuple(f.n_instructions() for f in self.stages)


def stage_of_variables(tr: Transcription) -> np.ndarray:
    """The stage of each variable of ``w`` (n_w,)."""
    return _label(tr.n_w, tr.x_idx, tr.u_idx)


def stage_of_rows(tr: Transcription) -> np.ndarray:
    """The stage of each constraint row (n_g,): k for the dynamics of stage k and for the path
    constraints on x_k."""
    return _label(tr.n_g, tr.dyn_rows, tr.path_rows)


def _label(n: int, *groups: tuple[np.ndarray, ...]) -> np.ndarray:
    """``out[i] = k`` for every index i in ``group[k]`` of each group."""
    out = np.empty(n, dtype=int)
    for group in groups:
        for k, idx in enumerate(group):
            out[idx] = k
    return out


def split_by_stage(fn: cs.Function, tr: Transcription) -> StageSplit:
    """Cut an SX Function ``(w, p) -> outputs named as in`` :data:`STAGE_OF` by stage.

    Raises:
        CnmpcError: ``fn`` is not an SX Function of ``(w, p)``, names an output
            :data:`STAGE_OF` does not know, or its Hessian couples two stages.
    """
    if not fn.is_a("SXFunction") or fn.n_in() != 2:
        raise CnmpcError(f"split_by_stage needs an SX Function of (w, p), got {fn}")
    var_stage, row_stage = stage_of_variables(tr), stage_of_rows(tr)
    w, p = fn.sx_in(0), fn.sx_in(1)
    outs = fn.call([w, p])
    per_stage: list[list[cs.SX]] = [[] for _ in range(tr.N + 1)]
    positions = []
    for o, out in enumerate(outs):
        name = fn.name_out(o)
        if name not in STAGE_OF:
            raise CnmpcError(f"split_by_stage: no stage rule for output {name!r}")
        if STAGE_OF[name] == "residual":
            stage = _residual_stages(out, w, tr.residual_stages, var_stage, name)
        else:
            stage = _nonzero_stages(out.sparsity(), STAGE_OF[name], var_stage, row_stage)
        if name == "h":
            rows, _ = out.sparsity().get_triplet()
            if np.any(var_stage[np.asarray(rows, dtype=int)] != stage):
                raise CnmpcError("split_by_stage: the Hessian couples two stages")
        nz = out.nonzeros()
        idx = tuple(np.flatnonzero(stage == k) for k in range(tr.N + 1))
        positions.append(idx)
        for k, at in enumerate(idx):
            per_stage[k].append(cs.vertcat(*[nz[i] for i in at]) if len(at) else cs.SX(0, 1))
    stages = tuple(
        cs.Function(f"{fn.name()}_s{k}", [w, p], parts, fn.name_in(), fn.name_out())
        for k, parts in enumerate(per_stage)
    )
    return StageSplit(fn, stages, tuple(positions))


def _nonzero_stages(
    sp: cs.Sparsity, rule: str, var_stage: np.ndarray, row_stage: np.ndarray
) -> np.ndarray:
    """The stage of each nonzero of an output of sparsity ``sp`` under ``rule``."""
    rows, cols = (np.asarray(v, dtype=int) for v in sp.get_triplet())
    if rule == "column":
        return var_stage[cols]
    if rule == "variable":
        return var_stage[rows]
    return row_stage[rows]


def _residual_stages(
    out: cs.SX, w: cs.SX, residual_stages: np.ndarray, var_stage: np.ndarray, name: str
) -> np.ndarray:
    """The stage of each nonzero of a residual column ``out``: its row's, which must be that
    of every variable it reads. (A row that reads none, a test point fixed to the base, goes
    by its row too, so that every inner stage keeps the same rows.)"""
    rows = np.asarray(out.sparsity().row(), dtype=int)
    if out.size2() != 1 or len(residual_stages) != out.size1():
        raise CnmpcError(f"split_by_stage: {name!r} is not the transcription's residual")
    stage = residual_stages[rows]
    nz = cs.vertcat(*out.nonzeros()) if out.nnz() else cs.SX(0, 1)
    at, cols = (np.asarray(v, dtype=int) for v in cs.jacobian(nz, w).sparsity().get_triplet())
    if np.any(var_stage[cols] != stage[at]):
        raise CnmpcError(f"split_by_stage: an entry of {name!r} reads another stage")
    return stage
