"""The options of the RTI backend, parsed from the ``solver_options`` mapping."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

from cnmpc._validate import nonneg
from cnmpc.errors import InputError
from cnmpc.solvers.codegen import CodegenOptions

#: Hessian models. ``"exact"`` is the exact Lagrangian Hessian convexified by eigenvalue
#: clipping per stage block. NOT FOR USE: it exists to show (tests/solvers) that such an RTI
#: can walk into obstacles where the Gauss–Newton one keeps clear.
HESSIANS = ("gauss-newton", "exact")
#: Obstacle rows per stage kept in the QP (:mod:`.screening`).
DEFAULT_SCREEN = 8


@dataclass(frozen=True)
class RtiOptions:
    """How the RTI backend builds and solves its QP.

    Attributes:
        hessian: ``"gauss-newton"`` (``2JᵀJ`` of the residuals, the default) or ``"exact"``
            (convexified exact Hessian; a demonstration of the hazard, not for use).
        regularization: added to the Hessian's diagonal, keeps it positive definite where no
            residual has curvature (slack inputs) [cost units].
        qp_solver: ``"hpipm"`` (structure-exploiting, stage sizes passed) or the name of any
            other CasADi ``conic`` plugin (``"qrqp"``, ``"osqp"``, ``"daqp"``), for checks.
        qp_options: options for that QP solver, merged over the defaults.
        codegen: generated C (``cnmpc.solvers.codegen``): the linearisation and, with HPIPM,
            the whole feedback (QP, step, multipliers) are one compiled call each
            (:mod:`.compiled`). ``None`` (default): on where the C compiler works, else the
            interpreted path with one log line; ``True`` or a ``CodegenOptions``: always (a
            missing compiler is an error); ``False``: never.
        max_constraints_per_stage: keep only this many obstacle constraint rows per stage in
            the QP, those with the smallest value at the linearisation point (default 8:
            validated in closed loop on every paper scenario, docs/solvers.md); ``None`` keeps
            every row.
    """

    hessian: str = "gauss-newton"
    regularization: float = 1e-6
    qp_solver: str = "hpipm"
    qp_options: dict[str, Any] = field(default_factory=dict)
    codegen: bool | CodegenOptions | None = None
    max_constraints_per_stage: int | None = DEFAULT_SCREEN

    def __post_init__(self) -> None:
        if self.hessian not in HESSIANS:
            raise InputError(f"rti hessian must be one of {list(HESSIANS)}, got {self.hessian!r}")
        nonneg("rti regularization", self.regularization)
        if not isinstance(self.qp_solver, str):
            raise InputError(f"rti qp_solver must be a CasADi conic name, got {self.qp_solver!r}")
        if not isinstance(self.qp_options, Mapping):
            raise InputError(f"rti qp_options must be a mapping, got {self.qp_options!r}")
        if self.codegen is not None and not isinstance(self.codegen, bool | CodegenOptions):
            raise InputError(
                f"rti codegen must be None, True, False or a CodegenOptions, got {self.codegen!r}"
            )
        m = self.max_constraints_per_stage
        if m is not None and (isinstance(m, bool) or not isinstance(m, int) or m < 1):
            raise InputError(f"rti max_constraints_per_stage must be an integer ≥ 1, got {m!r}")

    @classmethod
    def from_mapping(cls, options: Mapping[str, Any] | None) -> RtiOptions:
        """Options from ``solver_options``; unknown keys are an error naming the allowed ones."""
        opts = dict(options or {})
        allowed = [f.name for f in fields(cls)]
        unknown = sorted(set(opts) - set(allowed))
        if unknown:
            raise InputError(f"unknown rti option(s) {unknown}; allowed: {', '.join(allowed)}")
        if "qp_options" in opts and isinstance(opts["qp_options"], Mapping):
            opts["qp_options"] = dict(opts["qp_options"])
        return cls(**opts)
