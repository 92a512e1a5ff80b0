"""More SQP iterations after the real-time iteration's first QP, while the budget allows.

The first QP of a step is the RTI's: linearised at the shifted guess, its bounds pin ``x_0``
to the measurement, and its full step is taken (the guess violates those bounds, so there is
nothing to compare a shorter step with). Each further iteration is a real Gauss–Newton SQP
iteration on the same NLP: re-linearise at the new iterate (same parameters, same bounds),
solve the QP, and take the step ``α·Δw`` that a backtracking line search accepts on the ℓ1
merit function

    φ(w) = f(w) + Σᵢ νᵢ·vᵢ(w),   vᵢ = max(lbgᵢ − gᵢ, 0) + max(gᵢ − ubgᵢ, 0),

with the Armijo condition ``φ(w + αΔw) ≤ φ(w) + η·α·D``, ``D = ∇fᵀΔw − Σ νᵢ vᵢ(w)`` (φ's
directional derivative along a step that satisfies the linearised constraints, negative for a
positive definite Hessian). The weights follow the QP multipliers as acados'
``merit_backtracking`` and Nocedal & Wright's (18.36) do: ``νᵢ ← max(|λᵢ|, (νᵢ + |λᵢ|)/2)``.
Variable bounds need no term: every iterate is a convex combination of points within them.
Gauss–Newton with full steps diverges on ``mobile-trajectory-constrained`` at Np = 40 (the
cost grows by 10³ over a few iterations): the line search is what makes it converge.

Far from a local optimum (a cold start, an obstacle across the plan: the first QP step is
longer than ``max_first_step``) the step keeps the one QP of the real-time iteration.
Converging there commits to the nearest local optimum: on ``fixed-pose-obstacles`` the SQP
settles in front of the obstacle (466 mm from the target after 6 s, clearance 0) where the
real-time iteration's full steps, one per sample, take the plan round it (ipopt: 4.6 mm).

Levenberg–Marquardt damping: every QP of an iterating step, the first included, has ``μ·I``
added to its Gauss–Newton Hessian. Along the self-motion of a redundant arm the pose
residuals' Jacobian is nearly singular, so ``2JᵀJ`` has almost no curvature there, while the
residuals' own curvature (``Σ rᵢ∇²rᵢ``, which Gauss–Newton leaves out) is large: on
mobile-trajectory-constrained at Np = 80 the step along the last joint of the last stages had
a sixth of the true curvature (0.137 against 0.88), so full steps went 6× too far, the line
search halved them, and the iterates zigzagged, 6.6 QPs a step. ``μ`` damps the directions of little curvature and hardly
the others; it does not move the solution (``Δw = 0`` there whatever ``μ``). It adapts
(:class:`Damping`): up after a shortened step, down after a full one.

Convergence: a QP step ``‖Δw‖∞ ≤ tol``, the first QP's included; that step is then taken in
full. The Gauss–Newton
QP's stationarity ``HΔw + ∇f + Aᵀλ + λ_w = 0`` makes a small step a small NLP stationarity
residual (``‖HΔw‖``) at the QP's multipliers, and the QP's solution satisfies the linearised
constraints, so the new iterate violates the NLP's by O(‖Δw‖²).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import casadi as cs
import numpy as np

from cnmpc.ocp.transcription import Transcription
from cnmpc.solvers.base import Guess, SolveResult
from cnmpc.solvers.rti.buffers import Evaluator

#: Armijo's sufficient-decrease fraction η of the merit's directional derivative.
ARMIJO = 1e-4
#: Each rejected trial step is this fraction of the one before.
BACKTRACK = 0.5
#: The shortest step tried; if even that is rejected the iterations stop (the last iterate
#: is kept: it is the previous QP's solution, feasible for the linearised problem).
MIN_STEP = 1.0 / 64


@dataclass(frozen=True)
class SqpReport:
    """How the iterations after the first QP went.

    Attributes:
        iterations: QPs solved in the step, the first included.
        converged: the last QP step was within ``tol`` (``‖Δw‖∞``).
        step_norm: ``‖Δw‖∞`` of the last QP solved [units of w: rad, m, …].
        reason: why the loop stopped: ``"converged"``, ``"max_iterations"``, ``"time_budget"``,
            ``"line_search"`` (no step accepted), ``"qp_failed"`` or ``"far"`` (the first
            step was longer than ``max_first_step``: only the real-time iteration).
        damping: the Levenberg–Marquardt ``μ`` the next step starts from [cost units per
            (unit of w)²].
    """

    iterations: int
    converged: bool
    step_norm: float
    reason: str
    damping: float = 0.0


#: The damping's factor after a step the line search shortened, and after a full step.
DAMPING_UP = 4.0
DAMPING_DOWN = 0.5
#: [cost units per (unit of w)²] The damping's range while it adapts (0 stays 0: off).
DAMPING_MIN = 1e-3
DAMPING_MAX = 1e2


class Damping:
    """The Levenberg–Marquardt ``μ`` of the SQP iterations, carried from step to step.

    After each line search: ×:data:`DAMPING_UP` if the step was shortened (the model's
    curvature too small along it), ×:data:`DAMPING_DOWN` if taken in full, within
    [:data:`DAMPING_MIN`, :data:`DAMPING_MAX`]. A fixed ``μ`` has no good value for every
    stretch of a run: on mobile-trajectory-constrained at Np = 80 (the later QPs damped,
    ``tol`` 1e-2) ``μ`` = 0.3, 0.5 and 2 took 5.3, 3.3 and 5.9 QPs a step, against 6.6
    undamped (docs/solvers-history.md).

    Args:
        initial: the ``μ`` of the first step and after :meth:`reset` [cost units per (unit of
            w)²]; 0: no damping.
    """

    def __init__(self, initial: float) -> None:
        self.initial = float(initial)
        self.value = self.initial

    def reset(self) -> None:
        """Back to the initial ``μ`` (a cold start)."""
        self.value = self.initial

    def after_step(self, full: bool) -> None:
        """Adapt after a line search that took the full step (``full``) or a shorter one."""
        if self.value > 0.0:
            mu = self.value * (DAMPING_DOWN if full else DAMPING_UP)
            self.value = min(DAMPING_MAX, max(DAMPING_MIN, mu))


class Merit:
    """The ℓ1 merit function ``φ = f + Σ νᵢ vᵢ`` of a transcription, on preallocated arrays.

    Args:
        tr: the transcription.
        fn: :func:`merit_function` of ``tr`` or an equivalent (its stage-mapped, compiled
            version, :mod:`.stage_map`); ``None``: that function, interpreted.
    """

    def __init__(self, tr: Transcription, fn: cs.Function | None = None) -> None:
        self._eval = self.evaluator = Evaluator(fn if fn is not None else merit_function(tr))
        self._linear = tr.linear_cost
        self.weights = np.zeros(tr.n_g)

    def reset(self) -> None:
        """Forget the weights (a new control step: new multipliers)."""
        self.weights[:] = 0.0

    def update_weights(self, lam_g: np.ndarray) -> None:
        """``νᵢ ← max(|λᵢ|, (νᵢ + |λᵢ|)/2)``: at least the multipliers, so that φ is exact."""
        a = np.abs(lam_g)
        np.maximum(a, 0.5 * (self.weights + a), out=self.weights)

    def evaluate(self, w: np.ndarray, p: np.ndarray) -> tuple[float, np.ndarray]:
        """``(f(w), v(w))``: the cost and each constraint's violation (a copy) for ``p``."""
        ev = self._eval
        np.copyto(ev.ins["w"], w)
        np.copyto(ev.ins["p"], p)
        if ev() != 0:
            raise RuntimeError("rti: evaluating the merit function failed")
        r = ev.outs["r"]
        return float(r @ r + self._linear @ w), ev.outs["v"].copy()

    def penalty(self, v: np.ndarray) -> float:
        """``Σ νᵢ vᵢ`` with the current weights."""
        return float(self.weights @ v)


def merit_function(tr: Transcription) -> cs.Function:
    """``(w, p) -> (r, v)``: the cost's residuals (``f = ‖r‖² + lᵀw``) and each constraint's
    violation ``vᵢ``; both can be cut by stage (:mod:`.stage_split`)."""
    g = tr.g
    lo, hi = cs.DM(tr.lbg), cs.DM(tr.ubg)
    viol = cs.fmax(lo - g, 0) + cs.fmax(g - hi, 0)  # infinite bounds give 0, not NaN
    return cs.Function("rti_merit", [tr.w, tr.p], [tr.residual, viol], ["w", "p"], ["r", "v"])


@dataclass(frozen=True)
class Budget:
    """When to stop iterating.

    Attributes:
        max_iterations: QPs per step, the first included.
        tol: converged when the QP step ``‖Δw‖∞ ≤ tol``.
        max_first_step: no iterations after a first QP step ``‖Δw‖∞`` larger than this.
        time_budget_ms: no new iteration starts that would end (judged by the slowest so
            far) after this much time since the step's preparation began [ms]; ``None``: no
            limit but ``max_iterations``.
    """

    max_iterations: int
    tol: float
    time_budget_ms: float | None
    max_first_step: float


def iterate(
    first: SolveResult,
    first_step: float,
    p: np.ndarray,
    budget: Budget,
    merit: Merit,
    qp_step: Callable[[Guess], SolveResult],
    gradient: Callable[[], np.ndarray],
    started: float,
    damping: Damping | None = None,
) -> tuple[SolveResult, SqpReport]:
    """SQP iterations from the first QP's result ``first`` (module docstring).

    Args:
        first: the step's first QP, already taken in full.
        first_step: its ``‖Δw‖∞``.
        p: the NLP parameters (as prepared).
        budget: when to stop.
        merit: the merit function (its weights are reset here).
        qp_step: linearises at a guess and solves the QP for the step's bounds; returns the
            full step's result (``w`` = guess + Δw, the QP's multipliers).
        gradient: ``∇f`` at the point ``qp_step`` last linearised at.
        started: ``time.perf_counter()`` when the step's preparation began [s].
        damping: the damping ``qp_step`` adds to its Hessian, adapted here after each line
            search; ``None``: none.

    Returns:
        the last accepted iterate with the last QP's multipliers, and a report.
    """
    res, n, step = first, 1, np.inf
    mu = damping.value if damping is not None else 0.0
    merit.reset()
    if not first.success:
        return first, SqpReport(1, False, step, "qp_failed", mu)
    if first_step <= budget.tol:
        return first, SqpReport(1, True, first_step, "converged", mu)
    if first_step > budget.max_first_step:
        return first, SqpReport(1, False, first_step, "far", mu)
    slowest = (time.perf_counter() - started) * 1e3  # the first iteration's time [ms]
    w = first.w
    fv: tuple[float, np.ndarray] | None = None  # φ's parts at w, evaluated when first needed
    reason = "max_iterations"
    while n < budget.max_iterations:
        if budget.time_budget_ms is not None:
            elapsed = (time.perf_counter() - started) * 1e3
            if elapsed + slowest > budget.time_budget_ms:
                reason = "time_budget"
                break
        t0 = time.perf_counter()
        trial = qp_step(Guess(w, res.lam_w, res.lam_g))
        n += 1
        if not trial.success:
            reason = "qp_failed"
            break
        dw = trial.w - w
        step = float(np.abs(dw).max())
        if step <= budget.tol:  # converged: the QP's point, no line search on rounding noise
            res, reason = trial, "converged"
            break
        # Not before: a second QP within tol (most steps that iterate) needs no merit.
        f, v = fv if fv is not None else merit.evaluate(w, p)
        merit.update_weights(trial.lam_g)
        penalty = merit.penalty(v)
        phi = f + penalty
        slope = min(float(gradient() @ dw) - penalty, 0.0)
        alpha, accepted = 1.0, False
        while alpha >= MIN_STEP:
            w_try = w + alpha * dw if alpha < 1.0 else trial.w
            f_try, v_try = merit.evaluate(w_try, p)
            if f_try + merit.penalty(v_try) <= phi + ARMIJO * alpha * slope:
                accepted = True
                break
            alpha *= BACKTRACK
        if damping is not None:
            damping.after_step(accepted and alpha == 1.0)
        if not accepted:
            reason = "line_search"
            break
        w, fv = w_try, (f_try, v_try)
        res = replace(trial, w=w)
        slowest = max(slowest, (time.perf_counter() - t0) * 1e3)
    mu = damping.value if damping is not None else 0.0
    report = SqpReport(n, reason == "converged", step, reason, mu)
    return replace(res, iterations=n, status=f"sqp_{reason}"), report
