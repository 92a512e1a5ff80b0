"""Obstacle-constraint screening: only the M most critical rows per stage go into the QP.

With 10 test points and 6 obstacle slots there are 60 constraint rows per stage; HPIPM's cost
per iteration grows with them although almost all are far from active. Each step keeps, per
stage, the M rows with the smallest value ``d² − d_min² + σ`` at the linearisation point; the
others are left out of that step's QP (the barrier cost still sees every pair, and the next
step chooses again). The QP then has a fixed shape: ``ng = [0, M, …, M]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as cs
import numpy as np

from cnmpc.ocp.transcription import Transcription
from cnmpc.solvers.rti.layout import QpLayout


@dataclass(frozen=True, eq=False)
class Screen:
    """Index maps from the full QP (rows in HPIPM order) to the screened one.

    Attributes:
        layout: the screened QP's layout (``ng = [0, M, …, M]``).
        sparsity: the screened constraint matrix (gap rows, then M dense rows on x_k).
        con_rows: (N, m) full-QP rows of the constraints on x_1..x_N.
        rows: screened row → full row, with the constraint slots to fill in each step.
        slots: (N, M) positions in ``rows`` of each stage's kept constraints.
        gap_src, gap_dst: nonzeros of the gap rows, full → screened.
        c_src: (N, m, nx) full nonzero of (row, column of x_k), or the index of an extra 0.
        c_dst: (N, M, nx) screened nonzero of each kept row's entries.
    """

    layout: QpLayout
    sparsity: cs.Sparsity
    con_rows: np.ndarray
    rows: np.ndarray
    slots: np.ndarray
    gap_src: np.ndarray
    gap_dst: np.ndarray
    c_src: np.ndarray
    c_dst: np.ndarray

    def select(self, lba: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """This step's QP rows (screened row → full row) and, per stage, which of its m
        constraints are kept (N, M): those with the smallest value (``lba = −value`` on these
        rows; parked rows have ``lba = −∞``), in order of value, ties by row (a stable sort:
        what the compiled screening, ``screen_kernel.c``, does too)."""
        value = -lba[self.con_rows]
        M = self.slots.shape[1]
        keep = np.argsort(value, axis=1, kind="stable")[:, :M]
        rows = self.rows.copy()
        rows[self.slots] = self.con_rows[self._stages, keep]  # take_along_axis, without its checks
        return rows, keep

    def a_nonzeros(self, a_full: np.ndarray, keep: np.ndarray) -> np.ndarray:
        """Nonzeros of the screened constraint matrix from those of the full one."""
        ext = np.append(a_full, 0.0)
        out = np.empty(len(self.gap_dst) + self.c_dst.size)
        out[self.gap_dst] = ext[self.gap_src]
        out[self.c_dst] = ext[self.c_src[self._stages, keep]]
        return out

    @cached_property
    def _stages(self) -> np.ndarray:
        """``arange(N)[:, None]``: the stage of each row of ``keep``."""
        return np.arange(self.con_rows.shape[0])[:, None]


def screen(tr: Transcription, full: QpLayout, sp_a: cs.Sparsity, M: int) -> Screen | None:
    """The screen keeping M rows per stage, or ``None`` when there are no more than M."""
    N, nx, m = tr.N, tr.nx, tr.ng[1]
    if m <= M or any(n != m for n in tr.ng[1:]):
        return None
    # Full QP rows are the NLP's (already in HPIPM order): gaps and constraints on x_1..x_N.
    gap_rows = tr.dyn_rows
    con_rows = np.stack(tr.path_rows[1:])
    # Screened rows, same block order with M per constraint block.
    rows, slots, gap_red = [], [], []
    for k in range(N):
        gap_red.append(np.arange(len(rows), len(rows) + nx))
        rows.extend(gap_rows[k])
        if k >= 1:
            slots.append(np.arange(len(rows), len(rows) + M))
            rows.extend([-1] * M)
    slots.append(np.arange(len(rows), len(rows) + M))
    rows.extend([-1] * M)
    rows, slots = np.array(rows), np.array(slots)
    n_red = len(rows)
    # Full nonzero positions by (row, column).
    fr, fc = sp_a.get_triplet()
    pos = np.full((sp_a.size1(), tr.n_w), -1, dtype=int)
    pos[fr, fc] = np.arange(len(fr))
    zero = len(fr)  # index of the extra 0 appended to the full nonzeros
    # Screened pattern: gap rows as in the full matrix, constraint rows dense on x_k.
    tri_r, tri_c, tag = [], [], []
    g_full = np.concatenate(gap_rows)
    g_red = np.concatenate(gap_red)
    for fr_i, rr in zip(g_full, g_red, strict=True):
        cols = np.nonzero(pos[fr_i] >= 0)[0]
        tri_r += [rr] * len(cols)
        tri_c += list(cols)
        tag += [("g", pos[fr_i, c]) for c in cols]
    for k in range(N):
        xcols = tr.x_idx[k + 1]
        for j, rr in enumerate(slots[k]):
            tri_r += [rr] * nx
            tri_c += list(xcols)
            tag += [("c", (k, j, i)) for i in range(nx)]
    ids = cs.DM.triplet(tri_r, tri_c, cs.DM(np.arange(1, len(tag) + 1)), n_red, tr.n_w)
    order = np.array(ids.nonzeros(), dtype=int) - 1  # CCS position → triplet id
    where = np.empty(len(order), dtype=int)
    where[order] = np.arange(len(order))  # triplet id → CCS position
    gap_src, gap_dst = [], []
    c_dst = np.empty((N, M, nx), dtype=int)
    for t_id, (kind, val) in enumerate(tag):
        if kind == "g":
            gap_src.append(val)
            gap_dst.append(where[t_id])
        else:
            c_dst[val] = where[t_id]
    c_src = np.empty((N, m, nx), dtype=int)
    for k in range(N):
        p = pos[np.ix_(con_rows[k], tr.x_idx[k + 1])]
        c_src[k] = np.where(p >= 0, p, zero)
    layout = QpLayout(sign=full.sign, N=N, nx=full.nx, nu=full.nu, ng=[0] + [M] * N)
    return Screen(
        layout=layout,
        sparsity=ids.sparsity(),
        con_rows=con_rows,
        rows=rows,
        slots=slots,
        gap_src=np.array(gap_src, dtype=int),
        gap_dst=np.array(gap_dst, dtype=int),
        c_src=c_src,
        c_dst=c_dst,
    )
