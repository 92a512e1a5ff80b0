"""Identical stages computed by one Function: the stage split grouped by what each stage does.

Every inner stage of the transcription is the same computation on its own entries of ``w``
and ``p`` (the stages' times are parameters for this, ``ParamLayout.times``). Written as a
Function of those entries only, each stage of a :class:`~.stage_split.StageSplit` becomes
exactly the same Function; stages whose Functions serialize the same form one group, which is
evaluated by ``Function.map`` over the group's stages. Three groups remain on every built-in
scenario whatever the horizon: stage 0, the inner stages and the terminal stage.

What that buys, on the generated C of mobile-trajectory-constrained (Np = 10, one core): its
code shrinks from 188 k to 44 k operations, so the build is the same few seconds at any
horizon, and one stage's code, called for every stage, stays in the instruction cache: the
split's eleven distinct stage Functions took 0.22 ms a call in a tight loop and 0.66 ms in
closed loop (evicted between steps), where one stage's code called eleven times took 0.10 ms.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import casadi as cs
import numpy as np

from cnmpc.solvers.rti.stage_split import StageSplit


@dataclass(frozen=True, eq=False)
class StageGroup:
    """Stages that compute the same Function of their own entries of ``w`` and ``p``.

    Attributes:
        function: ``(w_local, p_local) ->`` a stage's outputs (as the split's stage
            Functions), SX.
        stages: the stages of the group, ascending.
        w_index: ``w_index[i]`` are the entries of ``w`` that ``w_local`` holds for
            ``stages[i]`` (len(stages), n_w_local).
        p_index: the same for ``p`` (len(stages), n_p_local).
    """

    function: cs.Function
    stages: tuple[int, ...]
    w_index: np.ndarray
    p_index: np.ndarray


@dataclass(frozen=True, eq=False)
class StageMap:
    """A :class:`~.stage_split.StageSplit` with its identical stages grouped.

    Attributes:
        split: the split whose stages are grouped.
        groups: the groups, by first stage.
    """

    split: StageSplit
    groups: tuple[StageGroup, ...]

    @property
    def functions(self) -> tuple[cs.Function, ...]:
        """One Function per group (what code generation compiles)."""
        return tuple(g.function for g in self.groups)

    @property
    def operations(self) -> tuple[int, ...]:
        """Operations of each group's Function (what gcc's time grows with)."""
        return tuple(g.function.n_instructions() for g in self.groups)

    def assemble(self, functions: Mapping[str, cs.Function] | None = None) -> cs.Function:
        """The split's whole Function, computed by mapping each group's Function (or its
        compiled version, by name, as :func:`~cnmpc.solvers.codegen.compile_library` loads
        them) over its stages."""
        whole = self.split.whole
        w = cs.MX.sym(whole.name_in(0), whole.sparsity_in(0))
        p = cs.MX.sym(whole.name_in(1), whole.sparsity_in(1))
        results = []
        for g in self.groups:
            fn = g.function if functions is None else functions[g.function.name()]
            m = len(g.stages)
            args = [
                cs.reshape(v[idx.ravel().tolist()], idx.shape[1], m)
                for v, idx in ((w, g.w_index), (p, g.p_index))
            ]
            results.append((fn.map(m) if m > 1 else fn).call(args))
        outs = []
        for o in range(whole.n_out()):
            # Each group's outputs are stage after stage (columns): their nonzeros' places.
            order = np.concatenate(
                [self.split.nonzeros[o][k] for g in self.groups for k in g.stages]
            )
            stacked = cs.vertcat(*[cs.vec(r[o]) for r in results])
            values = stacked[np.argsort(order).tolist()] if len(order) else cs.MX(0, 1)
            outs.append(cs.MX(whole.sparsity_out(o), values))
        return cs.Function(whole.name(), [w, p], outs, whole.name_in(), whole.name_out())


def map_stages(split: StageSplit) -> StageMap:
    """Group the split's stages by the Function of their own entries that each computes."""
    whole = split.whole
    w, p = whole.sx_in(0), whole.sx_in(1)
    hashes = [[v[i].element_hash() for i in range(v.numel())] for v in (w, p)]
    found: dict[str, tuple[_Local, list[int], list[np.ndarray], list[np.ndarray]]] = {}
    for k, f in enumerate(split.stages):
        local = _localise(f, w, p, hashes)
        # The same name for every stage, so that equal computations serialize the same.
        key = cs.Function("stage", local.args, local.outs).serialize()
        _, stages, iw, ip = found.setdefault(key, (local, [], [], []))
        stages.append(k)
        iw.append(local.w_index)
        ip.append(local.p_index)
    groups = tuple(
        StageGroup(
            cs.Function(
                f"{whole.name()}_g{i}", local.args, local.outs, ["w", "p"], whole.name_out()
            ),
            tuple(stages),
            np.stack(iw),
            np.stack(ip),
        )
        for i, (local, stages, iw, ip) in enumerate(found.values())
    )
    return StageMap(split, groups)


@dataclass(frozen=True, eq=False)
class _Local:
    """A stage's outputs as expressions of its own entries ``args = [w_local, p_local]``, and
    those entries' positions in ``w`` and ``p`` (ascending)."""

    args: list[cs.SX]
    outs: list[cs.SX]
    w_index: np.ndarray
    p_index: np.ndarray


def _localise(f: cs.Function, w: cs.SX, p: cs.SX, hashes: list[list[int]]) -> _Local:
    """``f(w, p)`` on the entries of ``w`` and ``p`` its outputs contain (``hashes``: each
    entry's ``element_hash``).

    The entries are found in the expression graph (``symvar``), not by derivatives, so an
    entry that only a comparison reads is one too.
    """
    outs = f.call([w, p])
    used = {s.element_hash() for s in cs.symvar(cs.vertcat(*[cs.vec(o) for o in outs]))}
    index = [np.array([i for i, h in enumerate(hs) if h in used], dtype=int) for hs in hashes]
    args, subs = [], []
    for v, idx, name in zip((w, p), index, ("w", "p"), strict=True):
        local, sub = cs.SX.sym(name, len(idx)), cs.SX.zeros(v.numel())
        if len(idx):
            sub[idx.tolist()] = local
        args.append(local)
        subs.append(sub)
    return _Local(args, f.call(subs), index[0], index[1])
