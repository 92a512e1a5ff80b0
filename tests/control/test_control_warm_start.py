"""Warm start: a shifted solution puts every variable and multiplier one stage earlier.

The reference for which stage a constraint row belongs to is the constraint Jacobian's sparsity
(a dynamics row of stage k is the only kind touching u_k; an obstacle row on x_j touches x_j
only), not the transcription's row indices that ``shift_guess`` uses.
"""

from __future__ import annotations

import itertools

import casadi as cs
import numpy as np
import pytest

from cnmpc.control.warm_start import shift_array, shift_guess
from cnmpc.ocp.transcription import Transcription
from cnmpc.solvers import Guess, make_backend

HORIZON = 4  # short, to keep the IPOPT solves quick


def _solved(first_step, name: str) -> tuple[Transcription, Guess]:
    """IPOPT's solution (with multipliers) of the scenario's first step, horizon 4."""
    tr, p, lbw, ubw, w0 = first_step(name, HORIZON)
    sol = make_backend("ipopt", tr, {"sb": "yes", "print_level": 0}).solve(p, lbw, ubw, Guess(w0))
    assert sol.success, sol.status
    return tr, Guess(sol.w, sol.lam_w, sol.lam_g)


def _row_labels(tr: Transcription) -> list[tuple[str, int, int]]:
    """(kind, stage, index in its block) of each constraint row, from the Jacobian's sparsity:
    ("dyn", k, i) for ``x_{k+1}[i] − f(x_k, u_k)[i]``, ("path", j, i) for the i-th constraint
    on x_j."""
    stage_of = np.empty(tr.n_w, dtype=int)
    is_u = np.zeros(tr.n_w, dtype=bool)
    for k, idx in enumerate(tr.x_idx):
        stage_of[idx] = k
    for k, idx in enumerate(tr.u_idx):
        stage_of[idx], is_u[idx] = k, True
    rows, cols = cs.jacobian(tr.g, tr.w).sparsity().get_triplet()
    touched: list[list[int]] = [[] for _ in range(tr.n_g)]
    for r, c in zip(rows, cols, strict=True):
        touched[r].append(c)
    labels, count = [], {}
    for cs_r in touched:
        us = [c for c in cs_r if is_u[c]]
        if us:
            k = stage_of[us[0]]
            nxt = [c for c in cs_r if not is_u[c] and stage_of[c] == k + 1]
            assert len(nxt) == 1  # x_{k+1}[i] appears in row i of its dynamics only
            labels.append(("dyn", k, int(nxt[0] - tr.x_idx[k + 1][0])))
        else:
            (j,) = {int(stage_of[c]) for c in cs_r}
            labels.append(("path", j, count.get(j, 0)))
            count[j] = count.get(j, 0) + 1
    return labels


@pytest.mark.parametrize(
    "name", ["fixed-pose", "fixed-pose-obstacles", "mobile-path", "mobile-path-constrained"]
)
def test_shifted_guess_moves_every_multiplier_one_stage(name: str, first_step) -> None:
    tr, prev = _solved(first_step, name)
    labels = _row_labels(tr)
    row_of = {lab: r for r, lab in enumerate(labels)}
    last = {"dyn": tr.N - 1, "path": tr.N}
    kinds = {kind for kind, _, _ in labels}
    assert kinds == ({"dyn", "path"} if tr.has_slack else {"dyn"})
    assert sum(lab[0] == "dyn" for lab in labels) == tr.N * tr.nx
    q = prev.w[tr.x_idx[1][: tr.problem.robot.n_joints]] + 0.01
    new = shift_guess(tr, prev, q)
    expected = np.empty(tr.n_g)
    for r, (kind, s, i) in enumerate(labels):
        src = r if s == last[kind] else row_of[(kind, s + 1, i)]
        expected[r] = prev.lam_g[src]
    np.testing.assert_array_equal(new.lam_g, expected)
    # The check can fail: the multipliers differ from stage to stage.
    for kind in kinds:
        blocks = [
            [prev.lam_g[r] for r, lab in enumerate(labels) if lab[:2] == (kind, s)]
            for s in sorted({lab[1] for lab in labels if lab[0] == kind})
        ]
        assert all(a != b for a, b in itertools.pairwise(blocks)), kind
    # Variables and bound multipliers: x_k ← x_{k+1}, u_k ← u_{k+1}, x_0's joints ← q.
    for k in range(tr.N + 1):
        src = tr.x_idx[min(k + 1, tr.N)]
        np.testing.assert_array_equal(new.lam_w[tr.x_idx[k]], prev.lam_w[src])
        want = prev.w[src].copy()
        if k == 0:
            want[: len(q)] = q
        np.testing.assert_array_equal(new.w[tr.x_idx[k]], want)
    for k in range(tr.N):
        src = tr.u_idx[min(k + 1, tr.N - 1)]
        np.testing.assert_array_equal(new.w[tr.u_idx[k]], prev.w[src])
        np.testing.assert_array_equal(new.lam_w[tr.u_idx[k]], prev.lam_w[src])


def _shift_loop(tr: Transcription, prev: Guess, q: np.ndarray, v: np.ndarray, stages: int) -> Guess:
    """The shift as it was computed before the gather: one block shift per stage."""
    xi, ui = np.stack(tr.x_idx), np.stack(tr.u_idx)
    dyn, path = np.stack(tr.dyn_rows), np.stack(tr.path_rows[1:])
    w, lam_w, lam_g = prev.w.copy(), prev.lam_w.copy(), prev.lam_g.copy()
    for _ in range(stages):
        w[xi], w[ui] = shift_array(w[xi]), shift_array(w[ui])
        lam_w[xi], lam_w[ui] = shift_array(lam_w[xi]), shift_array(lam_w[ui])
        lam_g[dyn], lam_g[path] = shift_array(lam_g[dyn]), shift_array(lam_g[path])
    w[xi[0][tr.stage.q]] = q
    w[xi[0][tr.stage.v]] = v
    return Guess(w, lam_w, lam_g)


@pytest.mark.parametrize("name", ["fixed-pose", "mobile-path-constrained"])
@pytest.mark.parametrize("stages", [0, 1, 2, 3, 5])
def test_shift_gather_matches_the_stage_loop(name: str, stages: int, first_step) -> None:
    tr = first_step(name, HORIZON)[0]
    rng = np.random.default_rng(stages)
    prev = Guess(rng.normal(size=tr.n_w), rng.normal(size=tr.n_w), rng.normal(size=tr.n_g))
    n = tr.problem.robot.n_joints
    q, v = rng.normal(size=n), rng.normal(size=n)
    new = shift_guess(tr, prev, q, v, stages)
    ref = _shift_loop(tr, prev, q, v, stages)
    for a, b in ((new.w, ref.w), (new.lam_w, ref.lam_w), (new.lam_g, ref.lam_g)):
        np.testing.assert_array_equal(a, b)
    assert not np.shares_memory(new.w, prev.w)  # the previous guess is left as it was
