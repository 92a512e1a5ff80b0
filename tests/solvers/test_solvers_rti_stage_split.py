"""The linearisation cut by stage (:mod:`cnmpc.solvers.rti.stage_split`): put back together it
is the whole Function, each stage reads only its own variables, and every nonzero is computed
by exactly one stage. (Compiled, it is checked in test_solvers_rti_compiled.py.)"""

from __future__ import annotations

import dataclasses

import casadi as cs
import numpy as np
import pytest

from cnmpc.errors import CnmpcError
from cnmpc.ocp.transcription import Transcription, transcribe
from cnmpc.scenarios import get_scenario
from cnmpc.solvers.rti.buffers import Evaluator
from cnmpc.solvers.rti.layout import qp_layout
from cnmpc.solvers.rti.linearise import gauss_newton_qp
from cnmpc.solvers.rti.stage_split import split_by_stage, stage_of_variables

SCENARIOS = ["fixed-pose", "fixed-pose-obstacles", "panda-self-collision", "mobile-path"]


def _linearisation(name: str, horizon: int = 3) -> tuple[Transcription, cs.Function]:
    pb = dataclasses.replace(get_scenario(name).problem, horizon=horizon)
    tr = transcribe(pb)
    lin, _ = gauss_newton_qp(tr, qp_layout(tr), 1e-6, compiled=True)
    return tr, lin


@pytest.mark.parametrize("name", SCENARIOS)
def test_the_stages_put_together_are_the_whole_function(name: str) -> None:
    """Each stage's outputs, put at their nonzeros' places, are the whole's bit for bit."""
    tr, lin = _linearisation(name)
    split = split_by_stage(lin, tr)
    whole = Evaluator(lin)
    parts = [Evaluator(f) for f in split.stages]
    rng = np.random.default_rng(3)
    for _ in range(3):
        w = tr.hold(get_scenario(name).q0) + 0.05 * rng.normal(size=tr.n_w)
        p = rng.normal(size=tr.p.numel())
        for ev in (whole, *parts):
            ev.ins["w"][:], ev.ins["p"][:] = w, p
            assert ev() == 0
        for o, out in enumerate(lin.name_out()):
            put = np.full(lin.sparsity_out(o).nnz(), np.nan)
            for part, at in zip(parts, split.nonzeros[o], strict=True):
                put[at] = part.outs[out]
            np.testing.assert_array_equal(put, whole.outs[out])
    assert np.abs(whole.outs["h"]).max() > 0 and np.abs(whole.outs["a"]).max() > 0


@pytest.mark.parametrize("name", SCENARIOS)
def test_each_stage_reads_only_its_own_variables(name: str) -> None:
    """Stage k's outputs depend on x_k and u_k, and on x_{k+1} only through its dynamics."""
    tr, lin = _linearisation(name)
    split = split_by_stage(lin, tr)
    stage = stage_of_variables(tr)
    assert len(split.stages) == tr.N + 1
    for k, fn in enumerate(split.stages):
        read = set()
        for o in range(fn.n_out()):
            _, cols = fn.jac_sparsity(o, 0).get_triplet()
            read |= set(stage[np.asarray(cols, dtype=int)].tolist())
        assert k in read and read <= {k, k + 1}, f"stage {k} reads stages {sorted(read)}"


def test_every_nonzero_is_computed_by_one_stage() -> None:
    tr, lin = _linearisation("fixed-pose-obstacles")
    split = split_by_stage(lin, tr)
    for o in range(lin.n_out()):
        taken = np.concatenate(split.nonzeros[o])
        np.testing.assert_array_equal(np.sort(taken), np.arange(lin.sparsity_out(o).nnz()))
        sizes = [fn.sparsity_out(o).nnz() for fn in split.stages]
        assert sizes == [len(at) for at in split.nonzeros[o]]
    # Nothing is computed twice: the stages' operations add up to about the whole's.
    assert sum(split.operations) <= 1.1 * lin.n_instructions()


def test_what_cannot_be_cut_by_stage_is_an_error() -> None:
    tr, lin = _linearisation("fixed-pose")
    w, p = lin.sx_in(0), lin.sx_in(1)
    h, g, a, lba, uba = lin.call([w, p])
    coupled = h + cs.sumsqr(w) * cs.SX.ones(h.sparsity())  # the same sparsity, still
    dense = cs.densify(coupled)  # now every stage with every other
    bad = cs.Function("bad", [w, p], [dense, g, a, lba, uba], lin.name_in(), lin.name_out())
    with pytest.raises(CnmpcError, match="couples two stages"):
        split_by_stage(bad, tr)
    unknown = cs.Function("odd", [w, p], [g], lin.name_in(), ["gradient"])
    with pytest.raises(CnmpcError, match="no stage rule for output 'gradient'"):
        split_by_stage(unknown, tr)
    mx = cs.Function("mx", [cs.MX.sym("w", tr.n_w), cs.MX.sym("p", tr.p.numel())], [0])
    with pytest.raises(CnmpcError, match="SX Function"):
        split_by_stage(mx, tr)
