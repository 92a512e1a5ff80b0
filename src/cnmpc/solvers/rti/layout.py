"""How our stage-ordered NLP maps onto HPIPM's OCP-QP layout.

Variables already match (``[x0, u0, x1, …, xN]``). Constraints do not: ours are, per stage k,
the dynamics ``x_{k+1} − x_k − Ts·u_k = 0`` and then the path constraints on ``x_{k+1}``;
CasADi's HPIPM interface wants ``[gap_0, lincon_0, gap_1, lincon_1, …, lincon_N]`` with
``gap_k = A_k x_k + B_k u_k − x_{k+1}`` and ``lincon_k`` on ``(x_k, u_k)`` only. So the
constraint on ``x_{k+1}`` moves behind ``gap_{k+1}`` (the last one to the end), and the gap rows
change sign so that the ``x_{k+1}`` block is ``−I``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cnmpc.ocp.transcription import Transcription


@dataclass(frozen=True, eq=False)
class QpLayout:
    """Row order and signs of the QP constraints, and HPIPM's stage sizes.

    Attributes:
        perm: QP row i is NLP constraint ``perm[i]``.
        sign: QP row i is ``sign[i]`` times that constraint (−1 on dynamics rows).
        N, nx, nu, ng: stage sizes as CasADi's ``conic('hpipm')`` takes them (lists of N+1).
    """

    perm: np.ndarray
    sign: np.ndarray
    N: int
    nx: list[int]
    nu: list[int]
    ng: list[int]

    def hpipm_structure(self) -> dict[str, object]:
        return {"N": self.N, "nx": self.nx, "nu": self.nu, "ng": self.ng}

    def to_nlp(self, lam_qp: np.ndarray) -> np.ndarray:
        """Multipliers of the QP rows as multipliers of the NLP constraints."""
        lam = np.empty_like(lam_qp)
        lam[self.perm] = self.sign * lam_qp
        return lam


def qp_layout(tr: Transcription) -> QpLayout:
    """The layout for ``tr``'s constraints (``tr.ng[k]`` rows on x_k, ``tr.ng[0] = 0``)."""
    N, nx, ng = tr.N, tr.nx, tr.ng
    gaps, cons, offset = [], [], 0
    for k in range(N):
        gaps.append(np.arange(offset, offset + nx))
        offset += nx
        cons.append(np.arange(offset, offset + ng[k + 1]))  # constraints on x_{k+1}
        offset += ng[k + 1]
    if offset != tr.n_g or ng[0] != 0:
        raise AssertionError("transcription constraints are not stage-ordered as expected")
    rows = [gaps[0]]  # lincon_0 is empty: x_0 is fixed by its bounds
    for k in range(1, N):
        rows += [gaps[k], cons[k - 1]]
    rows.append(cons[N - 1])
    perm = np.concatenate(rows).astype(int)
    sign = np.ones(tr.n_g)
    sign[np.concatenate(gaps)] = -1.0
    return QpLayout(
        perm=perm,
        sign=sign[perm],
        N=N,
        nx=[nx] * (N + 1),
        nu=[tr.nu] * N + [0],
        ng=list(ng),
    )
