"""Identical stages grouped (:mod:`cnmpc.solvers.rti.stage_map`): three groups at any horizon,
the mapped Function equal to the whole bit for bit, a group's Function the same at every
horizon, and stages that differ kept apart. (Compiled, it is checked in
test_solvers_rti_compiled.py.)"""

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
from cnmpc.solvers.rti.sqp import merit_function
from cnmpc.solvers.rti.stage_map import map_stages
from cnmpc.solvers.rti.stage_split import StageSplit, split_by_stage

SCENARIOS = [
    "fixed-pose",
    "fixed-pose-obstacles",
    "panda-self-collision",
    "mobile-path-constrained",
    "mobile-trajectory-cost",
]


def _transcription(name: str, horizon: int) -> Transcription:
    return transcribe(dataclasses.replace(get_scenario(name).problem, horizon=horizon))


def _linearisation(tr: Transcription) -> cs.Function:
    return gauss_newton_qp(tr, qp_layout(tr), 1e-6, compiled=True)[0]


def _assert_same_values(a: cs.Function, b: cs.Function, w: np.ndarray, p: np.ndarray) -> None:
    ea, eb = Evaluator(a), Evaluator(b)
    for ev in (ea, eb):
        ev.ins["w"][:], ev.ins["p"][:] = w, p
        assert ev() == 0
    for out in a.name_out():
        np.testing.assert_array_equal(ea.outs[out], eb.outs[out])


@pytest.mark.parametrize("name", SCENARIOS)
def test_three_groups_and_the_same_bits_as_the_whole(name: str) -> None:
    """Stage 0, the inner stages, the terminal stage; mapped, the whole Function's values."""
    tr = _transcription(name, 5)
    lin = _linearisation(tr)
    staged = map_stages(split_by_stage(lin, tr))
    assert [g.stages for g in staged.groups] == [(0,), (1, 2, 3, 4), (5,)]
    inner = staged.groups[1]
    assert inner.w_index.shape[0] == 4 and inner.p_index.shape[0] == 4
    # Each inner stage reads x_k, u_k and x_{k+1} (its dynamics), nothing else of w.
    for k, iw in zip(inner.stages, inner.w_index, strict=True):
        own = np.concatenate([tr.x_idx[k], tr.u_idx[k], tr.x_idx[k + 1]])
        assert set(iw.tolist()) <= set(own.tolist()) and set(tr.u_idx[k]) <= set(iw.tolist())
    rng = np.random.default_rng(7)
    sc = get_scenario(name)
    for _ in range(2):
        w = tr.hold(sc.q0) + 0.05 * rng.normal(size=tr.n_w)
        p = rng.normal(size=tr.params.size)
        _assert_same_values(staged.assemble(), lin, w, p)
    # The code to compile: the distinct stages only.
    assert sum(staged.operations) < 0.6 * lin.n_instructions()


def test_a_groups_function_is_the_same_at_every_horizon() -> None:
    """So one compiled library serves every horizon of a problem."""
    short, long = (_transcription("mobile-trajectory-constrained", n) for n in (3, 7))
    a, b = (map_stages(split_by_stage(_linearisation(tr), tr)) for tr in (short, long))
    assert [f.serialize() for f in a.functions] == [f.serialize() for f in b.functions]


def test_the_merit_function_is_grouped_the_same_way() -> None:
    """The residuals go with their stage, the violations with their rows. (The base's test
    point reads no variable: by the variables read its residuals would all be stage 0's.)"""
    tr = _transcription("fixed-pose-obstacles", 4)
    merit = merit_function(tr)
    staged = map_stages(split_by_stage(merit, tr))
    assert [g.stages for g in staged.groups] == [(0,), (1, 2, 3), (4,)]
    rng = np.random.default_rng(3)
    w = tr.hold(get_scenario("fixed-pose-obstacles").q0) + 0.1 * rng.normal(size=tr.n_w)
    _assert_same_values(staged.assemble(), merit, w, rng.normal(size=tr.params.size))


def test_a_residual_that_reads_another_stage_is_an_error() -> None:
    tr = _transcription("fixed-pose", 2)
    merit = merit_function(tr)
    w, p = merit.sx_in(0), merit.sx_in(1)
    r, v = merit.call([w, p])
    across = r + w[tr.x_idx[2][0]]  # every residual now reads x_2 too
    bad = cs.Function("bad", [w, p], [across, v], ["w", "p"], ["r", "v"])
    with pytest.raises(CnmpcError, match="an entry of 'r' reads another stage"):
        split_by_stage(bad, tr)


def _toy_split(stage_exprs: list[cs.SX], w: cs.SX, p: cs.SX) -> StageSplit:
    """A split of ``g = vertcat(stage_exprs)`` with one entry per stage."""
    whole = cs.Function("toy", [w, p], [cs.vertcat(*stage_exprs)], ["w", "p"], ["g"])
    stages = tuple(
        cs.Function(f"toy_s{k}", [w, p], [e], ["w", "p"], ["g"]) for k, e in enumerate(stage_exprs)
    )
    return StageSplit(whole, stages, (tuple(np.array([k]) for k in range(len(stage_exprs))),))


def test_stages_that_differ_stay_apart_and_a_comparison_is_a_read() -> None:
    """Stages 1 and 2 compute the same on their own entries and share a group; stage 3 has
    another constant. ``p[k]`` is read only by a comparison: it is still one of the stage's
    entries (a derivative would not see it, and the group would read 0 in its place)."""
    w, p = cs.SX.sym("w", 4), cs.SX.sym("p", 4)
    exprs = [w[0]] + [cs.if_else(p[k] > 0, w[k], 2.0 * w[k]) for k in (1, 2)]
    exprs.append(cs.if_else(p[3] > 0, w[3], 3.0 * w[3]))
    split = _toy_split(exprs, w, p)
    staged = map_stages(split)
    assert [g.stages for g in staged.groups] == [(0,), (1, 2), (3,)]
    assert staged.groups[1].p_index.tolist() == [[1], [2]]
    mapped = staged.assemble()
    for p_val in ([1.0, 1.0, -1.0, 1.0], [0.0, -1.0, 1.0, -1.0]):
        got = np.asarray(mapped(np.arange(1.0, 5.0), p_val)).ravel()
        ref = np.asarray(split.whole(np.arange(1.0, 5.0), p_val)).ravel()
        np.testing.assert_array_equal(got, ref)
