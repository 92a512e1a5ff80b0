"""The QP solver of the RTI: cnmpc's Riccati interior point in C (default), HPIPM with the
stage sizes, or any CasADi conic for checks."""

from __future__ import annotations

import functools
import logging
from typing import Any

import casadi as cs

from cnmpc.errors import InputError
from cnmpc.solvers.ocpqp import OcpQp, OcpQpSettings, riccati_unavailable
from cnmpc.solvers.rti.buffers import Evaluator
from cnmpc.solvers.rti.layout import QpLayout
from cnmpc.solvers.rti.options import RtiOptions
from cnmpc.toolchain import compiler_works

#: The default QP solver where a C compiler works: on the paper's and the Panda's QPs it
#: takes the same or fewer iterations than HPIPM and less time per iteration, with none of
#: the CasADi interface's fixed cost per call (docs/solvers.md).
DEFAULT_QP_SOLVER = "riccati"
_log = logging.getLogger("cnmpc")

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
    name: str,
    sp_h: cs.Sparsity,
    sp_a: cs.Sparsity,
    lay: QpLayout,
    opts: RtiOptions,
    solver: str = "hpipm",
) -> cs.Function:
    """``casadi.conic`` for the QP. HPIPM gets the stage sizes. A failed QP does not raise
    (``error_on_fail`` would also print every input): the backend reads the status."""
    base: dict[str, Any] = {"error_on_fail": False, "print_time": False}
    if solver == "hpipm":
        user = dict(opts.qp_options)
        hp = {**HPIPM_DEFAULTS, **dict(user.pop("hpipm", {}))}
        conic_opts = {**base, **lay.hpipm_structure(), "hpipm": hp, **user}
    else:
        conic_opts = {**base, **_QUIET.get(solver, {}), **opts.qp_options}
    return cs.conic(name, solver, {"h": sp_h, "a": sp_a}, conic_opts)


def choose_qp_solver(name: str | None) -> str:
    """``name``, or for ``None`` the default: ``"riccati"`` where it builds and loads (a
    working C compiler, a writable cache), else ``"hpipm"`` with one log line saying why."""
    if name is not None:
        return name
    why = riccati_unavailable()
    if why is None:
        return DEFAULT_QP_SOLVER
    if compiler_works("gcc"):  # riccati's compiler; else the probe's one line has said it
        _say_once(f"cnmpc: rti uses CasADi's HPIPM: the riccati QP solver is unavailable ({why})")
    return "hpipm"


@functools.cache
def _say_once(line: str) -> None:
    """One log line per process for each reason (a loop builds many backends)."""
    _log.warning(line)


def riccati_qp(sp_h: cs.Sparsity, sp_a: cs.Sparsity, lay: QpLayout, opts: RtiOptions) -> OcpQp:
    """The Riccati interior-point solver on this QP's stage structure, with ``qp_options``.

    Iterated QPs (more than one a step) keep riccati's own tolerances (1e-5). They were solved
    to 1e-7 while long horizons took at most 5 QPs a step: unconverged, the Np = 80 loop then
    went either way round an obstacle with a change of rounding (docs/solvers.md). With 8 QPs
    at 1e-5 it tracks as at 1e-7 with either rounding, 3-10 % faster (Np = 30-80).
    """
    if len(set(lay.nx)) != 1 or len(set(lay.nu[:-1])) != 1 or lay.nu[-1] != 0:
        raise InputError(f"rti: the riccati QP solver needs equal stages, got nx {lay.nx}")
    settings = OcpQpSettings.from_mapping(dict(opts.qp_options))
    return OcpQp(sp_h, sp_a, lay.N, lay.nx[0], lay.nu[0], lay.ng, settings)


def qp_evaluator(
    name: str, sp_h: cs.Sparsity, sp_a: cs.Sparsity, lay: QpLayout, opts: RtiOptions
) -> tuple[Evaluator | OcpQp, cs.Function | None]:
    """The QP on preallocated arrays, and its CasADi Function (``None`` for riccati)."""
    if name == "riccati":
        return riccati_qp(sp_h, sp_a, lay, opts), None
    qp = make_qp("rti_qp", sp_h, sp_a, lay, opts, name)
    return Evaluator(qp, rebind=True), qp
