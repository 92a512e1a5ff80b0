"""Shifting the previous solution one stage forward, for the next warm start."""

from __future__ import annotations

import numpy as np

from cnmpc.ocp.transcription import Transcription
from cnmpc.solvers.base import Guess


def shift_array(blocks: np.ndarray) -> np.ndarray:
    """Drop the first row of a (stages, size) array and repeat the last."""
    return np.concatenate([blocks[1:], blocks[-1:]], axis=0)


def shift_guess(
    tr: Transcription,
    prev: Guess,
    q: np.ndarray,
    v_last: np.ndarray | None = None,
    stages: int = 1,
) -> Guess:
    """``x_k ← x_{k+s}``, ``u_k ← u_{k+s}`` for ``s = stages`` (the last ones repeated),
    ``x_0 ← (measurement q, last command v_last)``; multipliers shifted the same way: those of
    the dynamics of stage k ← stage k+s, those of the path constraints on x_j ← x_{j+s}
    (j ≥ 1; the last ones repeated). ``stages = 0`` only pins x_0 (the guess is for now)."""
    xi, ui = np.stack(tr.x_idx), np.stack(tr.u_idx)
    dyn = np.stack(tr.dyn_rows)
    path = np.stack(tr.path_rows[1:])  # x_0 has none; the others have the same count
    w = prev.w.copy()
    lam_w = None if prev.lam_w is None else prev.lam_w.copy()
    lam_g = None if prev.lam_g is None else prev.lam_g.copy()
    for _ in range(stages):
        w[xi] = shift_array(w[xi])
        w[ui] = shift_array(w[ui])
        if lam_w is not None:
            lam_w[xi] = shift_array(lam_w[xi])
            lam_w[ui] = shift_array(lam_w[ui])
        if lam_g is not None:
            lam_g[dyn] = shift_array(lam_g[dyn])
            lam_g[path] = shift_array(lam_g[path])
    w[xi[0][tr.stage.q]] = q
    if v_last is not None:
        w[xi[0][tr.stage.v]] = v_last
    return Guess(w, lam_w, lam_g)
