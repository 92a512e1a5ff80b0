"""Shifting the previous solution one stage forward, for the next warm start."""

from __future__ import annotations

import numpy as np

from cnmpc.ocp.transcription import Transcription
from cnmpc.solvers.base import Guess


def shift_array(blocks: np.ndarray) -> np.ndarray:
    """Drop the first row of a (stages, size) array and repeat the last."""
    return np.concatenate([blocks[1:], blocks[-1:]], axis=0)


def shift_guess(tr: Transcription, prev: Guess, q: np.ndarray) -> Guess:
    """``x_k ← x_{k+1}``, ``u_k ← u_{k+1}`` (last ones repeated), ``x_0 ← measurement``;
    multipliers shifted the same way: those of the dynamics of stage k ← stage k+1, those of the
    path constraints on x_j ← x_{j+1} (j ≥ 1; the last ones repeated)."""
    xi, ui = np.stack(tr.x_idx), np.stack(tr.u_idx)
    w = prev.w.copy()
    w[xi] = shift_array(prev.w[xi])
    w[ui] = shift_array(prev.w[ui])
    w[xi[0][: len(q)]] = q
    lam_w = lam_g = None
    if prev.lam_w is not None:
        lam_w = prev.lam_w.copy()
        lam_w[xi] = shift_array(prev.lam_w[xi])
        lam_w[ui] = shift_array(prev.lam_w[ui])
    if prev.lam_g is not None:
        lam_g = prev.lam_g.copy()
        dyn = np.stack(tr.dyn_rows)
        lam_g[dyn] = shift_array(prev.lam_g[dyn])
        path = np.stack(tr.path_rows[1:])  # x_0 has none; the others have the same count
        lam_g[path] = shift_array(prev.lam_g[path])
    return Guess(w, lam_w, lam_g)
