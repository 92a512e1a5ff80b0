"""fatrop's time budget: a wall-time limit turned into iteration caps.

fatrop has no wall-time option, and CasADi's plugin never calls an iteration callback, so a
limit cannot stop a solve from outside. What it can do is cap the iterations (``max_iter``,
fixed when the solver is built). The time per iteration changes with the machine's load,
so one cap, measured once, is too long on a busier machine (steps over the period) and too
short on a quieter one. The backend builds a few warm solvers with caps from
:data:`CAP_FRACTIONS`, keeps a running estimate of the time per iteration
(:func:`updated_iteration_time`: up at once, down slowly) and runs, each step, the solver
with the largest cap that fits (:func:`choose_cap`).
"""

from __future__ import annotations

import math

from cnmpc.errors import InputError

#: A cap assumes an iteration takes this times the estimated time per iteration: room for
#: the spread between iterations (line search, restoration). At 1.25, 3 of 32 runs of
#: `cnmpc verify` (2026-12-17 12:51 UTC) had one step 4–7 ms over its 100 ms period.
ITERATION_TIME_MARGIN = 1.5
#: The warm solvers' caps as fractions of the cap at the first cold solve's time per
#: iteration: for a machine up to about three times slower than during the warm-up.
CAP_FRACTIONS = (1.0, 0.6, 0.35)
#: How fast the estimate follows a faster iteration (a slower one is taken at once).
DECAY = 0.2
#: fatrop's ``tol`` (on the scaled problem) for warm solves under a time limit, unless the
#: caller set one. Measured in closed loop against the default 1e-9 (docs/solvers.md):
#: fixed-pose-obstacles 10 instead of 20 iterations a step, mobile-panda-trajectory 7
#: instead of 14, with the same tracking and clearance to 0.3 mm. The next step solves again
#: one sample later.
REAL_TIME_TOL = 1e-4


def wall_time_option(value: object) -> float | None:
    """The ``max_wall_time`` option [s]: ``None`` or a finite number > 0."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
        raise InputError(f"fatrop max_wall_time must be a number of seconds > 0, got {value!r}")
    if not math.isfinite(value):
        raise InputError(f"fatrop max_wall_time must be finite, got {value!r}")
    return float(value)


def iteration_cap(max_wall_time: float, iteration_time: float, max_iter: int) -> int:
    """The iterations that fit in ``max_wall_time`` [s] at ``iteration_time`` [s] each, times
    :data:`ITERATION_TIME_MARGIN`: at most ``max_iter + 1`` (what fatrop takes with
    ``max_iter``), all of them if no time was measured."""
    if not iteration_time > 0:
        return max_iter + 1
    fit = math.floor(max_wall_time / (ITERATION_TIME_MARGIN * iteration_time))
    return max(0, min(max_iter + 1, fit))


def capped_max_iter(cap: int) -> int:
    """fatrop's ``max_iter`` for at most ``cap`` iterations: it counts its first step as
    iteration 0 and stops after ``max_iter + 1``, and with ``max_iter=0`` returns the guess
    (a failure, which the controller replaces by the previous plan)."""
    return max(0, cap - 1)


def bank_caps(cap: int) -> tuple[int, ...]:
    """Distinct caps for the warm solvers, largest first: ``cap`` times each of
    :data:`CAP_FRACTIONS`, rounded up, at least 1 (a cap of 0 would only return the guess);
    ``(0,)`` when not even one iteration fits."""
    if cap <= 0:
        return (0,)
    caps = {max(1, math.ceil(cap * f)) for f in CAP_FRACTIONS}
    return tuple(sorted(caps, reverse=True))


def choose_cap(caps: tuple[int, ...], max_wall_time: float, iteration_time: float) -> int:
    """Index in ``caps`` (largest first) of the largest cap that fits in ``max_wall_time``
    [s] at ``iteration_time`` [s] per iteration with the margin; the smallest if none fits."""
    fit = iteration_cap(max_wall_time, iteration_time, max(caps))
    for i, cap in enumerate(caps):
        if cap <= fit:
            return i
    return len(caps) - 1


def updated_iteration_time(estimate: float, measured: float) -> float:
    """The estimate [s] after a solve that took ``measured`` [s] per iteration: a slower
    iteration is taken at once (the next step must not overrun), a faster one by
    :data:`DECAY` (one quick solve does not mean the machine is free again)."""
    if not (math.isfinite(measured) and measured > 0):
        return estimate
    if measured >= estimate:
        return measured
    return estimate + DECAY * (measured - estimate)
