"""The horizon sweep (time per step vs Np, and its growth) and the obstacle-cloud sweep."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from cnmpc.bench.cases import BenchCase
from cnmpc.bench.cloud import with_cloud
from cnmpc.bench.measure import BenchRow
from cnmpc.scenarios import get_scenario
from cnmpc.scenarios.scenario import Scenario

HORIZONS = (10, 20, 40, 80)
CLOUD_SIZES = (0, 10, 100, 1000)
#: Both sweeps run the hardest trajectory case: obstacles in the cost and the constraints.
SWEEP_SCENARIO = "mobile-trajectory-constrained"
#: A fitted log-log slope up to 1 + this counts as "at most linear" (timing noise on a shared
#: machine moves the slope by about this much between runs).
LINEAR_TOLERANCE = 0.1


def with_horizon(scenario: Scenario, horizon: int) -> Scenario:
    """``scenario`` with its problem's prediction horizon Np replaced."""
    return dataclasses.replace(
        scenario, problem=dataclasses.replace(scenario.problem, horizon=horizon)
    )


def horizon_cases(
    solvers: Sequence[str],
    steps: int | None = None,
    horizons: Sequence[int] = HORIZONS,
    scenario: str = SWEEP_SCENARIO,
) -> list[BenchCase]:
    """``scenario`` at each horizon with each solver."""
    return _sweep("horizon", with_horizon, horizons, solvers, steps, scenario)


def obstacle_cases(
    solvers: Sequence[str],
    steps: int | None = None,
    sizes: Sequence[int] = CLOUD_SIZES,
    scenario: str = SWEEP_SCENARIO,
) -> list[BenchCase]:
    """``scenario`` with a cloud of each size around its obstacle points, with each solver."""
    return _sweep("obstacles", with_cloud, sizes, solvers, steps, scenario)


def _sweep(
    group: str,
    vary: Callable[[Scenario, int], Scenario],
    values: Sequence[int],
    solvers: Sequence[str],
    steps: int | None,
    scenario: str,
) -> list[BenchCase]:
    """One case per value of the swept quantity and solver, ``vary(base, value)``."""
    base = get_scenario(scenario)
    return [BenchCase(group, vary(base, v), solver, steps) for v in values for solver in solvers]


@dataclass(frozen=True)
class GrowthFit:
    """Median time per step vs horizon, fitted as ``t ≈ a·Np^slope`` (least squares in logs).

    Attributes:
        solver: backend.
        horizons: Np of the points fitted.
        medians_ms: median step time at each [ms].
        slope: the fitted exponent (1 = linear growth).
        at_most_linear: ``slope ≤ 1 + LINEAR_TOLERANCE``.
    """

    solver: str
    horizons: tuple[int, ...]
    medians_ms: tuple[float, ...]
    slope: float
    at_most_linear: bool


def horizon_growth(rows: Sequence[BenchRow]) -> list[GrowthFit]:
    """One fit per solver over the horizon sweep's rows (solvers with fewer than two
    measured horizons are left out)."""
    fits = []
    for solver in dict.fromkeys(r.solver for r in rows if r.group == "horizon"):
        pts = sorted(
            (r.horizon, r.solve_ms_median)
            for r in rows
            if r.group == "horizon" and r.solver == solver and r.solve_ms_median is not None
        )
        if len({n for n, _ in pts}) < 2:
            continue
        n, t = np.array(pts, dtype=float).T
        slope = float(np.polyfit(np.log(n), np.log(t), 1)[0])
        fits.append(
            GrowthFit(
                solver,
                tuple(int(x) for x in n),
                tuple(float(x) for x in t),
                slope,
                slope <= 1.0 + LINEAR_TOLERANCE,
            )
        )
    return fits
