"""The QP solver of the RTI: HPIPM with the stage sizes, or any CasADi conic for checks."""

from __future__ import annotations

from typing import Any

import casadi as cs

from cnmpc.solvers.rti.layout import QpLayout
from cnmpc.solvers.rti.options import RtiOptions

#: HPIPM settings. Absolute tolerances of 1e-5 suit gradients of order 10⁴ (pose weights
#: 10³–10⁴). In closed loop the obstacle QPs take 4–11 iterations; on captured QPs "speed",
#: "balance", other ``mu0`` and tolerances were no faster than "robust" (docs/solvers.md).
HPIPM_DEFAULTS: dict[str, Any] = {
    "mode": "robust",
    "iter_max": 150,
    "res_g_max": 1e-5,
    "res_b_max": 1e-8,
    "res_d_max": 1e-8,
    "res_m_max": 1e-5,
}
_QUIET: dict[str, dict[str, Any]] = {
    "qrqp": {"print_iter": False, "print_header": False, "print_info": False, "max_iter": 1000},
    "osqp": {"osqp": {"verbose": False, "eps_abs": 1e-9, "eps_rel": 1e-9, "max_iter": 100000}},
    "qpoases": {"printLevel": "none"},
}


def make_qp(
    name: str, sp_h: cs.Sparsity, sp_a: cs.Sparsity, lay: QpLayout, opts: RtiOptions
) -> cs.Function:
    """``casadi.conic`` for the QP. HPIPM gets the stage sizes. A failed QP does not raise
    (``error_on_fail`` would also print every input): the backend reads the status."""
    base: dict[str, Any] = {"error_on_fail": False, "print_time": False}
    if opts.qp_solver == "hpipm":
        user = dict(opts.qp_options)
        hp = {**HPIPM_DEFAULTS, **dict(user.pop("hpipm", {}))}
        conic_opts = {**base, **lay.hpipm_structure(), "hpipm": hp, **user}
    else:
        conic_opts = {**base, **_QUIET.get(opts.qp_solver, {}), **opts.qp_options}
    return cs.conic(name, opts.qp_solver, {"h": sp_h, "a": sp_a}, conic_opts)
