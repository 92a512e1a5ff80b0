"""How our stage-ordered NLP maps onto HPIPM's OCP-QP layout.

Variables match (``[x0, u0, x1, …, xN]``) and so does the row order: the transcription emits
``[dyn_0, dyn_1, P_1, …, dyn_{N−1}, P_{N−1}, P_N]``, which is CasADi's HPIPM layout
``[gap_0, lincon_0, gap_1, lincon_1, …, lincon_N]`` with ``lincon_k`` on ``(x_k, u_k)`` only
(``lincon_0`` empty: x_0 is fixed by its bounds). Only the sign differs: HPIPM's gaps are
``A_k x_k + B_k u_k − x_{k+1}`` (the ``x_{k+1}`` block ``−I``), ours ``x_{k+1} − f(x_k, u_k)``,
so the QP negates the dynamics rows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cnmpc.ocp.transcription import Transcription


@dataclass(frozen=True, eq=False)
class QpLayout:
    """Signs of the QP constraints (rows as in the NLP), and HPIPM's stage sizes.

    Attributes:
        sign: QP row i is ``sign[i]`` times NLP constraint i (−1 on dynamics rows).
        N, nx, nu, ng: stage sizes as CasADi's ``conic('hpipm')`` takes them (lists of N+1).
    """

    sign: np.ndarray
    N: int
    nx: list[int]
    nu: list[int]
    ng: list[int]

    def hpipm_structure(self) -> dict[str, object]:
        return {"N": self.N, "nx": self.nx, "nu": self.nu, "ng": self.ng}

    def to_nlp(self, lam_qp: np.ndarray) -> np.ndarray:
        """Multipliers of the QP rows as multipliers of the NLP constraints."""
        return self.sign * lam_qp


def qp_layout(tr: Transcription) -> QpLayout:
    """The layout for ``tr``'s constraints (``tr.path_rows[k]`` on x_k, none on x_0)."""
    if len(tr.path_rows[0]):
        raise AssertionError("transcription has constraints on the pinned x_0")
    sign = np.ones(tr.n_g)
    sign[np.concatenate(tr.dyn_rows)] = -1.0
    return QpLayout(
        sign=sign,
        N=tr.N,
        nx=[tr.nx] * (tr.N + 1),
        nu=[tr.nu] * tr.N + [0],
        ng=list(tr.ng),
    )
