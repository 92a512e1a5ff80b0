"""``cnmpc verify``: every scenario × backend × plant in closed loop, one row of metrics each.

The rows are judged against issue 12's targets by :mod:`cnmpc.bench.targets`.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Any, NamedTuple

from cnmpc.errors import CnmpcError, InputError
from cnmpc.experiment import run_scenario
from cnmpc.scenarios import builtin_names, get_scenario
from cnmpc.sim.plants import available_plants
from cnmpc.solvers import available_backends

#: What ``cnmpc verify`` runs when not told otherwise.
DEFAULT_SOLVERS = ("ipopt", "rti", "fatrop")
DEFAULT_PLANTS = ("kinematic", "mujoco")


class VerifyCase(NamedTuple):
    """One closed-loop run: a built-in scenario, a backend and a plant, all by name."""

    scenario: str
    solver: str
    plant: str


@dataclass(frozen=True)
class VerifyRow:
    """The metrics of one run that the targets are judged on (units as in ``metrics.json``).

    Attributes:
        scenario, solver, plant: the case.
        Ts: control period [s] (NaN when the run raised).
        steps: control steps run.
        reached: the task was completed within the scenario's tolerances.
        position_error_after_1s_m, position_error_final_m: largest tool position error after
            the first second, and at the end [m].
        collision_steps: steps inside a minimum distance (``None``: no obstacles).
        min_clearance_m: smallest ``d − d_min`` [m] (``None``: no obstacles).
        path_progress: fraction of the path covered (``None``: not a path task).
        position_violation, velocity_violation: largest excess over a joint limit [rad, m,
            rad/s, m/s].
        acceleration_violation, jerk_violation: largest excess of the servo stream over
            ``a_max`` and ``j_max`` [rad/s², rad/s³ or m/s², m/s³] (``None``: no stream).
        max_acceleration_ratio, max_jerk_ratio: largest ``|a|/a_max`` and ``|j|/j_max``.
        solve_ms_max, solve_ms_p99: wall time of the slowest and the 99th-percentile step [ms].
        solver_failures: steps whose command the solver did not produce.
        error: the message of an exception that ended the run, else ``""`` (then every
            metric is ``None`` or 0).
    """

    scenario: str
    solver: str
    plant: str
    Ts: float
    steps: int = 0
    reached: bool = False
    position_error_after_1s_m: float | None = None
    position_error_final_m: float | None = None
    collision_steps: int | None = None
    min_clearance_m: float | None = None
    path_progress: float | None = None
    position_violation: float | None = None
    velocity_violation: float | None = None
    acceleration_violation: float | None = None
    jerk_violation: float | None = None
    max_acceleration_ratio: float | None = None
    max_jerk_ratio: float | None = None
    solve_ms_max: float | None = None
    solve_ms_p99: float | None = None
    solver_failures: int = 0
    error: str = ""

    @property
    def within_period(self) -> bool:
        """No step took longer than the control period Ts."""
        return self.solve_ms_max is not None and self.solve_ms_max <= 1e3 * self.Ts


def row_from_metrics(case: VerifyCase, m: Mapping[str, Any]) -> VerifyRow:
    """The row of a run's ``metrics.json`` dictionary."""
    lv = m["limit_violation"]
    return VerifyRow(
        scenario=case.scenario,
        solver=case.solver,
        plant=case.plant,
        Ts=float(m["Ts"]),
        steps=int(m["steps"]),
        reached=bool(m["reached"]),
        position_error_after_1s_m=m["position_error_m"]["max_after_1s"],
        position_error_final_m=m["position_error_m"]["final"],
        collision_steps=m["collision_steps"],
        min_clearance_m=m["min_clearance_m"],
        path_progress=m["path_progress"],
        position_violation=lv["position"],
        velocity_violation=lv["velocity"],
        acceleration_violation=lv["acceleration"],
        jerk_violation=lv["jerk"],
        max_acceleration_ratio=m["max_acceleration_ratio"],
        max_jerk_ratio=m["max_jerk_ratio"],
        solve_ms_max=m["solve_time_ms"]["max"],
        solve_ms_p99=m["solve_time_ms"]["p99"],
        solver_failures=int(m["solver_failures"]),
    )


def run_case(case: VerifyCase, real_time: bool = True) -> VerifyRow:
    """Run one case for its whole duration (a top-level function: picklable for workers).

    Args:
        real_time: give the controller a time budget of one sample time, as a robot's loop
            does (its solver stops in time; ``cnmpc.control.budget``); ``False``: none, so that
            the step times are the solvers' own.
    """
    try:
        scenario = get_scenario(case.scenario)
        budget = scenario.problem.Ts * 1e3 if real_time else math.inf  # [ms]
        result = run_scenario(scenario, case.solver, plant=case.plant, max_solve_time=budget)
    except (CnmpcError, RuntimeError, ArithmeticError, ValueError) as exc:
        # A run that raises (or a scenario that does not load) is a failed row, not the end
        # of the verification.
        return VerifyRow(case.scenario, case.solver, case.plant, float("nan"),
                         error=f"{type(exc).__name__}: {exc}")  # fmt: skip
    return row_from_metrics(case, result.metrics)


def _checked(names: Sequence[str] | None, known: Sequence[str], default: Sequence[str],
             what: str) -> list[str]:  # fmt: skip
    wanted = list(dict.fromkeys(names)) if names else list(default)
    for name in wanted:
        if name not in known:
            raise InputError(f"unknown {what} {name!r}; available: {', '.join(known)}")
    return wanted


def verify_cases(
    scenarios: Sequence[str] | None = None,
    solvers: Sequence[str] | None = None,
    plants: Sequence[str] | None = None,
) -> list[VerifyCase]:
    """Every scenario × solver × plant, checked by name (``None``: every built-in scenario,
    :data:`DEFAULT_SOLVERS`, :data:`DEFAULT_PLANTS`)."""
    names = _checked(scenarios, builtin_names(), builtin_names(), "scenario")
    backends = _checked(solvers, available_backends(), DEFAULT_SOLVERS, "solver")
    kinds = _checked(plants, available_plants(), DEFAULT_PLANTS, "plant")
    return [VerifyCase(s, b, p) for s in names for b in backends for p in kinds]


def run_cases(
    cases: Sequence[VerifyCase], jobs: int = 1, real_time: bool = True
) -> Iterator[VerifyRow]:
    """Run ``cases`` in ``jobs`` worker processes (in this process when ``jobs == 1``),
    yielding rows as they finish (``real_time``: as :func:`run_case`)."""
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise InputError(f"jobs must be an integer ≥ 1, got {jobs!r}")
    if jobs == 1:
        yield from (run_case(c, real_time) for c in cases)
        return
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        futures = [pool.submit(run_case, c, real_time) for c in cases]
        for fut in as_completed(futures):
            yield fut.result()


def by_plant(cases: Sequence[VerifyCase]) -> list[VerifyCase]:
    """``cases`` plant by plant in the order the plants first appear (stable otherwise): a
    long verification that is stopped early then has every run of the first plant."""
    rank = {p: i for i, p in enumerate(dict.fromkeys(c.plant for c in cases))}
    return sorted(cases, key=lambda c: rank[c.plant])


def in_case_order(rows: Sequence[VerifyRow], cases: Sequence[VerifyCase]) -> list[VerifyRow]:
    """``rows`` (in the order they finished) in the order of ``cases``."""
    rank = {c: i for i, c in enumerate(cases)}
    return sorted(rows, key=lambda r: rank[VerifyCase(r.scenario, r.solver, r.plant)])
