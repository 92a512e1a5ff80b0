"""The options of the RTI backend, parsed from the ``solver_options`` mapping."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

from cnmpc._validate import finite_or_none, nonneg, positive, positive_int
from cnmpc.errors import InputError
from cnmpc.solvers.codegen import CodegenOptions

#: Hessian models. ``"exact"`` is the exact Lagrangian Hessian convexified by eigenvalue
#: clipping per stage block. NOT FOR USE: it exists to show (tests/solvers) that such an RTI
#: can walk into obstacles where the Gauss–Newton one keeps clear.
HESSIANS = ("gauss-newton", "exact")
#: Obstacle rows per stage kept in the QP (:mod:`.screening`).
DEFAULT_SCREEN = 8
#: QPs per control step by default (:mod:`.sqp`), by horizon: (longest Np, QPs). At Np = 10
#: one QP tracks like ipopt on every paper scenario, and a converged SQP settles in front of
#: fixed-pose-obstacles' obstacle (466 mm final error against ipopt's 4.6 mm).
DEFAULT_ITERATIONS_BY_HORIZON: tuple[tuple[int, int], ...] = ((20, 1),)
#: QPs per step beyond the horizons above, at most; the ``tol`` exit ends most steps after one
#: or two. With the damping (:data:`DEFAULT_DAMPING`) mobile-trajectory-constrained takes 2.4
#: QPs a step at Np = 40 (157.2 mm largest tracking error; ipopt 149.9 mm) and 2.0 at Np = 80
#: (120.6 mm; ipopt 122.9 mm); without it, 4.2 and 6.6 (2026-12-18, docs/solvers-history.md).
DEFAULT_LONG_HORIZON_ITERATIONS = 8
#: [units of w: rad, m, …] The default convergence test ``‖Δw‖∞ ≤ tol``, the first QP's step
#: included: an early exit for the steps that need fewer QPs. On mobile-trajectory-constrained
#: 1e-2, 2e-2 and 3e-2 track alike (Np = 80: 120.8, 120.6, 120.9 mm); 2e-2 takes 2.0 QPs a step
#: there against 2.8 with 1e-2.
DEFAULT_TOL = 2e-2
#: [cost units per (unit of w)²] The Levenberg–Marquardt damping an iterating step starts
#: from (:class:`.sqp.Damping`).
DEFAULT_DAMPING = 0.1
#: [units of w] Iterate only after a first QP step ``‖Δw‖∞`` up to this (:mod:`.sqp`). Further
#: from a local optimum the real-time iteration's one QP takes the plan round an obstacle,
#: where a converged SQP settles in front of it. At Np = 40, with it, panda-pose-obstacles and
#: mobile-lwr4-platform reach their targets (4.3 and 0.0 mm final) where the SQP settled 417
#: and 384 mm away (ipopt: 417 and 0.0 mm), fixed-pose-obstacles ends 128 mm away (was 480),
#: and mobile-trajectory-constrained takes the same QPs. 0.5 also stops every iteration of
#: mobile-path-constrained at Np = 80 (331 mm largest error, against 123 mm) (2026-12-18,
#: docs/solvers-history.md). Undamped first steps were too long for it: 1.5 in the median at
#: Np = 80.
DEFAULT_MAX_FIRST_STEP = 1.0


@dataclass(frozen=True)
class RtiOptions:
    """How the RTI backend builds and solves its QP.

    Attributes:
        hessian: ``"gauss-newton"`` (``2JᵀJ`` of the residuals, the default) or ``"exact"``
            (convexified exact Hessian; a demonstration of the hazard, not for use).
        regularization: added to the Hessian's diagonal, keeps it positive definite where no
            residual has curvature (slack inputs) [cost units].
        qp_solver: ``"riccati"`` (cnmpc's own structure-exploiting interior-point solver in
            compiled C, :mod:`cnmpc.solvers.ocpqp`), ``"hpipm"`` (CasADi's HPIPM, stage sizes
            passed) or the name of any other CasADi ``conic`` plugin (``"qrqp"``, ``"osqp"``,
            ``"daqp"``), for checks. ``None`` (default): ``"riccati"`` where the C compiler
            works, else ``"hpipm"`` with one log line.
        qp_options: options for that QP solver, merged over the defaults (``"riccati"``:
            the fields of :class:`~cnmpc.solvers.ocpqp.OcpQpSettings`).
        codegen: generated C (``cnmpc.solvers.codegen``): the linearisation and, with HPIPM,
            the whole feedback (QP, step, multipliers) are one compiled call each
            (:mod:`.compiled`). ``None`` (default): on where the C compiler works and the
            linearisation is small enough to build in about a minute
            (``compiled.AUTO_CODEGEN_LIMIT``), else the interpreted path with one log line;
            ``True`` or a ``CodegenOptions``: always (a missing compiler is an error);
            ``False``: never. ``None`` and ``True`` build the stage Functions at ``-O2``
            (``backend.STAGE_FLAGS``); a ``CodegenOptions`` keeps its own flags.
        max_constraints_per_stage: keep only this many obstacle constraint rows per stage in
            the QP, those with the smallest value at the linearisation point (default 8:
            validated in closed loop on every paper scenario, docs/solvers.md); ``None`` keeps
            every row.
        max_iterations: QPs per control step, the first (the real-time iteration) included;
            1 is the plain RTI; ``None``: by horizon (:data:`DEFAULT_ITERATIONS_BY_HORIZON`).
            Later ones are SQP iterations with a merit line search (:mod:`.sqp`).
        tol: the SQP stops when a QP step, the first included, has ``‖Δw‖∞ ≤ tol`` [units
            of w: rad, m, …].
        time_budget_ms: no further iteration starts that would end (judged by the slowest so
            far) more than this after the step's preparation began [ms]; ``None``: only
            ``max_iterations`` and ``tol`` stop it. The controller sets it from its
            ``max_solve_time`` when it is not given.
        max_first_step: no SQP iterations after a first QP step ``‖Δw‖∞`` longer than this
            (far from a local optimum: converging would commit to the nearest one) [units
            of w]; ``math.inf`` iterates always.
        damping: where a step iterates (``max_iterations > 1``), ``μ·I`` is added to the
            Hessian of each of its QPs, the first included; ``μ`` starts from this value and
            adapts (:class:`.sqp.Damping`) [cost units per (unit of w)²]; 0: none.
    """

    hessian: str = "gauss-newton"
    regularization: float = 1e-6
    qp_solver: str | None = None
    qp_options: dict[str, Any] = field(default_factory=dict)
    codegen: bool | CodegenOptions | None = None
    max_constraints_per_stage: int | None = DEFAULT_SCREEN
    max_iterations: int | None = None
    tol: float = DEFAULT_TOL
    time_budget_ms: float | None = None
    max_first_step: float = DEFAULT_MAX_FIRST_STEP
    damping: float = DEFAULT_DAMPING

    def __post_init__(self) -> None:
        if self.hessian not in HESSIANS:
            raise InputError(f"rti hessian must be one of {list(HESSIANS)}, got {self.hessian!r}")
        nonneg("rti regularization", self.regularization)
        if self.qp_solver is not None and not isinstance(self.qp_solver, str):
            raise InputError(
                f"rti qp_solver must be None, 'riccati' or a CasADi conic name, "
                f"got {self.qp_solver!r}"
            )
        if not isinstance(self.qp_options, Mapping):
            raise InputError(f"rti qp_options must be a mapping, got {self.qp_options!r}")
        if self.codegen is not None and not isinstance(self.codegen, bool | CodegenOptions):
            raise InputError(
                f"rti codegen must be None, True, False or a CodegenOptions, got {self.codegen!r}"
            )
        m = self.max_constraints_per_stage
        if m is not None and (isinstance(m, bool) or not isinstance(m, int) or m < 1):
            raise InputError(f"rti max_constraints_per_stage must be an integer ≥ 1, got {m!r}")
        if self.max_iterations is not None:
            positive_int("rti max_iterations", self.max_iterations)
        positive("rti tol", self.tol)
        nonneg("rti damping", self.damping)
        finite_or_none("rti time_budget_ms", self.time_budget_ms)
        bad = isinstance(self.max_first_step, bool) or not isinstance(
            self.max_first_step, int | float
        )
        if bad or not self.max_first_step > 0:
            raise InputError(
                f"rti max_first_step must be a number > 0, got {self.max_first_step!r}"
            )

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

    def iterations_for(self, horizon: int) -> int:
        """QPs per step at prediction horizon ``horizon``: ``max_iterations`` or the default."""
        if self.max_iterations is not None:
            return self.max_iterations
        for longest, n in DEFAULT_ITERATIONS_BY_HORIZON:
            if horizon <= longest:
                return n
        return DEFAULT_LONG_HORIZON_ITERATIONS
