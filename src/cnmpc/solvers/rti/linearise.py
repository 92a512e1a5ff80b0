"""The QP of one real-time iteration, as CasADi Functions of the linearisation point.

At ``w`` the QP in ``Δw`` is ``min ½ΔwᵀHΔw + gᵀΔw  s.t.  lba ≤ AΔw ≤ uba`` with
``g = 2Jᵀr + l``, ``A`` the constraint Jacobian (the NLP's rows, already in HPIPM's order,
dynamics rows negated) and ``lba, uba`` the
constraint bounds minus their values. The Gauss–Newton Hessian is ``H = 2JᵀJ + εI``: positive
definite for the whole cost, barrier included, since every term is a squared residual.
"""

from __future__ import annotations

import casadi as cs
import numpy as np

from cnmpc.ocp.transcription import Transcription
from cnmpc.solvers.rti.layout import QpLayout

#: [m²] An obstacle constraint ``d² − d_min² + σ ≥ 0`` with a larger value belongs to a parked
#: (unused) obstacle slot, 1 km away: it is left out of the QP (zero row, no bound). Kept in, its
#: 10⁶-sized value and 10³-sized gradient make HPIPM's interior point stall.
PARKED = 1e4


def _qp_rows(tr: Transcription, lay: QpLayout) -> tuple[cs.SX, cs.SX, cs.SX, cs.SX]:
    """Constraints in QP sign (rows as in the NLP), their Jacobian, and the QP's bounds
    ``lba, uba`` on ``AΔw`` (parked obstacle rows zeroed and unbounded)."""
    g = tr.g * cs.DM(lay.sign)
    pos = lay.sign > 0
    lo = cs.DM(np.where(pos, tr.lbg, -tr.ubg))
    hi = cs.DM(np.where(pos, tr.ubg, -tr.lbg))
    A = cs.jacobian(g, tr.w)
    gap = np.zeros(tr.n_g, dtype=bool)
    gap[lay.sign < 0] = True  # dynamics rows are never parked
    keep = cs.vertcat(*[1 if gap[i] else g[i] < PARKED for i in range(tr.n_g)])
    A = cs.mtimes(cs.diag(keep), A)
    lba = cs.if_else(keep, lo - g, -np.inf)
    uba = cs.if_else(keep, hi - g, np.inf)
    return A, lba, uba


def gauss_newton_qp(
    tr: Transcription, lay: QpLayout, reg: float, *, compiled: bool
) -> tuple[cs.Function, cs.Sparsity]:
    """``(w, p) -> (H, g, A, lba, uba)`` with the Gauss–Newton Hessian, and A's sparsity.

    Args:
        compiled: the Function will be compiled to C: build it all in SX. Otherwise the
            products ``JᵀJ`` and ``Jᵀr`` are sparse MX products around an SX core, which the
            interpreter evaluates about 20 % faster than the same products in SX.
    """
    w, p, r = tr.w, tr.p, tr.residual
    J = cs.jacobian(r, w)
    A, lba, uba = _qp_rows(tr, lay)
    sp_a = A.sparsity()
    if compiled:
        W, P, sym = w, p, cs.SX
    else:
        core = cs.Function("rti_gn_core", [w, p], [J, r, A, lba, uba])
        W, P, sym = cs.MX.sym("w", tr.n_w), cs.MX.sym("p", tr.p.numel()), cs.MX
        J, r, A, lba, uba = core(W, P)
    H = 2 * cs.mtimes(J.T, J) + reg * sym.eye(tr.n_w)
    grad = 2 * cs.mtimes(J.T, r) + cs.DM(tr.linear_cost)
    fn = cs.Function(
        "rti_gn_qp",
        [W, P],
        [H, grad, A, lba, uba],
        ["w", "p"],
        ["h", "g", "a", "lba", "uba"],
    )
    return fn, sp_a


def exact_hessian(tr: Transcription, lay: QpLayout) -> cs.Function:
    """``(w, p, lam_g) -> H`` the exact Hessian of the Lagrangian (not convexified).

    Only for the exact-Hessian demonstration (``hessian="exact"``, not for use). ``lam_g`` are
    NLP constraint multipliers in CasADi's sign convention.
    """
    w, p = tr.w, tr.p
    lam = cs.SX.sym("lam_g", tr.n_g)
    lag = tr.cost() + cs.dot(lam, tr.g)
    H, _ = cs.hessian(lag, w)
    return cs.Function("rti_exact_h", [w, p, lam], [H], ["w", "p", "lam_g"], ["h"])


def stage_blocks(tr: Transcription) -> list[np.ndarray]:
    """Index blocks x_0, u_0, …, x_N: the Hessian's diagonal blocks (costs and constraints act on
    one block each)."""
    blocks = []
    for k in range(tr.N + 1):
        blocks.append(tr.x_idx[k])
        if k < tr.N:
            blocks.append(tr.u_idx[k])
    return blocks


def clip_eigenvalues(H: np.ndarray, blocks: list[np.ndarray], floor: float) -> np.ndarray:
    """``H`` with each diagonal block's eigenvalues raised to at least ``floor`` (off-block
    entries, zero for these problems, are dropped)."""
    out = np.zeros_like(H)
    for idx in blocks:
        lam, V = np.linalg.eigh(H[np.ix_(idx, idx)])
        out[np.ix_(idx, idx)] = (V * np.maximum(lam, floor)) @ V.T
    return out
