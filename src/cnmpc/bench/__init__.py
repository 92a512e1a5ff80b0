"""``cnmpc bench``: scenarios × backends, measured against ipopt in the same run."""

from cnmpc.bench.cases import (
    REFERENCE,
    BenchCase,
    resolve_scenarios,
    resolve_solvers,
    scenario_cases,
)
from cnmpc.bench.cloud import sphere_offsets, with_cloud
from cnmpc.bench.measure import BenchRow, measure
from cnmpc.bench.sweeps import GrowthFit, horizon_cases, horizon_growth, obstacle_cases
from cnmpc.bench.table import to_json, to_markdown, with_ratios

__all__ = [
    "REFERENCE",
    "BenchCase",
    "BenchRow",
    "GrowthFit",
    "horizon_cases",
    "horizon_growth",
    "measure",
    "obstacle_cases",
    "resolve_scenarios",
    "resolve_solvers",
    "scenario_cases",
    "sphere_offsets",
    "to_json",
    "to_markdown",
    "with_cloud",
    "with_ratios",
]
