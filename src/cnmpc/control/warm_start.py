"""Shifting the previous solution one stage forward, for the next warm start."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cnmpc.ocp.transcription import Transcription
from cnmpc.solvers.base import Guess


def shift_array(blocks: np.ndarray) -> np.ndarray:
    """Drop the first row of a (stages, size) array and repeat the last."""
    return np.concatenate([blocks[1:], blocks[-1:]], axis=0)


@dataclass(frozen=True, eq=False)
class Shift:
    """A shift by a whole number of stages as one gather per vector: ``new = old[index]``.

    Attributes:
        w: source of each entry of ``w`` and ``lam_w`` (n_w,).
        g: source of each entry of ``lam_g`` (n_g,).
        q0, v0: the entries of x_0's joints and last command in ``w``.
    """

    w: np.ndarray
    g: np.ndarray
    q0: np.ndarray
    v0: np.ndarray


def shift_index(tr: Transcription, stages: int) -> Shift:
    """The gather indices of :func:`shift_guess` for ``stages`` (≥ 0): block k takes block
    ``min(k + stages, last)`` of its kind (x, u, dynamics rows, path rows on x_1..x_N)."""
    xi, ui = np.stack(tr.x_idx), np.stack(tr.u_idx)
    dyn = np.stack(tr.dyn_rows)
    path = np.stack(tr.path_rows[1:])
    w = np.arange(tr.n_w)
    g = np.arange(tr.n_g)
    for blocks, out in ((xi, w), (ui, w), (dyn, g), (path, g)):
        src = np.minimum(np.arange(len(blocks)) + stages, len(blocks) - 1)
        out[blocks] = blocks[src]
    return Shift(w=w, g=g, q0=xi[0][tr.stage.q], v0=xi[0][tr.stage.v])


def shift_guess(
    tr: Transcription,
    prev: Guess,
    q: np.ndarray,
    v_last: np.ndarray | None = None,
    stages: int = 1,
    index: Shift | None = None,
) -> Guess:
    """``x_k ← x_{k+s}``, ``u_k ← u_{k+s}`` for ``s = stages`` (the last ones repeated),
    ``x_0 ← (measurement q, last command v_last)``; multipliers shifted the same way: those of
    the dynamics of stage k ← stage k+s, those of the path constraints on x_j ← x_{j+s}
    (j ≥ 1; the last ones repeated). ``stages = 0`` only pins x_0 (the guess is for now).

    Args:
        index: :func:`shift_index` of ``tr`` for ``stages``, when the caller keeps it (the
            controller does: building it costs more than the shift).
    """
    ix = shift_index(tr, stages) if index is None else index
    w = prev.w[ix.w]  # fancy indexing copies
    lam_w = None if prev.lam_w is None else prev.lam_w[ix.w]
    lam_g = None if prev.lam_g is None else prev.lam_g[ix.g]
    w[ix.q0] = q
    if v_last is not None:
        w[ix.v0] = v_last
    return Guess(w, lam_w, lam_g)
