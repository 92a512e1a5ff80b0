"""The linearisation cut into one Function per stage, so that generated C compiles in seconds.

gcc's time on CasADi's straight-line C grows much faster than its length: the whole
``rti_gn_qp`` of mobile-trajectory-constrained (188 k operations, one C function) took
130–230 s at ``-O1``, each of its eleven stages (19–25 k operations) 2–4 s. Every nonzero of
the QP data belongs to one stage: ``H`` is block diagonal, each variable belongs to one stage,
and each constraint row to the stage whose dynamics or path constraints it is
(``Transcription.dyn_rows``, ``path_rows``). So stage ``k``'s Function computes exactly the
nonzeros of stage ``k`` (nothing twice), each stage goes into its own C file (compiled in
parallel by :func:`cnmpc.solvers.codegen.compile_library`), and :func:`assemble` puts the
stages' outputs back in the original order with one MX Function that calls them. Its work
arrays are a stage's, which stay in the cache: 0.26 ms a call against 0.41 ms for the same
code in one function (mobile-trajectory-constrained, one core).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import casadi as cs
import numpy as np

from cnmpc.errors import CnmpcError
from cnmpc.ocp.transcription import Transcription

#: What decides the stage of each output's nonzeros: its column's variable (``h``), its
#: variable (``g``), or its row (``a``, ``lba``, ``uba``).
STAGE_OF = {"h": "column", "g": "variable", "a": "row", "lba": "row", "uba": "row"}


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

    def assemble(self, stages: Mapping[str, cs.Function] | None = None) -> cs.Function:
        """``whole``'s signature and sparsities, computed by calling the stage Functions (or
        their compiled versions, by name, as :func:`~cnmpc.solvers.codegen.compile_library`
        loads them)."""
        whole = self.whole
        funcs = [f if stages is None else stages[f.name()] for f in self.stages]
        w = cs.MX.sym(whole.name_in(0), whole.sparsity_in(0))
        p = cs.MX.sym(whole.name_in(1), whole.sparsity_in(1))
        parts = [f(w, p) for f in funcs]
        outs = []
        for o in range(whole.n_out()):
            order = np.concatenate(self.nonzeros[o])
            stacked = cs.vertcat(*[part[o] for part in parts])
            values = stacked[np.argsort(order).tolist()] if len(order) else cs.MX(0, 1)
            outs.append(cs.MX(whole.sparsity_out(o), values))
        return cs.Function(whole.name(), [w, p], outs, whole.name_in(), whole.name_out())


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
