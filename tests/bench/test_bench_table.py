"""Tests of cnmpc.bench.table and sweeps: ratios to ipopt, columns, JSON, Markdown, growth fit."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from cnmpc.bench import BenchRow, horizon_growth, to_json, to_markdown, with_ratios
from cnmpc.bench.sweeps import HORIZONS, horizon_cases, obstacle_cases
from cnmpc.bench.table import COLUMNS, rich_tables

META = {
    "date": "2026-01-01 00:00 UTC",
    "command": "cnmpc bench",
    "cpu": "test cpu",
    "cores": 2,
    "platform": "test",
    "python": "3.11",
    "versions": {"casadi": "3.8.2"},
    "load_start": 0.1,
    "load_end": 0.2,
}

#: What the issue promises per row: step-time percentiles (first step apart), the ratio to
#: ipopt, iterations, build and load time, tracking and clearance.
PROMISED = {
    "solve_ms_median",
    "solve_ms_p95",
    "solve_ms_p99",
    "solve_ms_max",
    "solve_ms_first",
    "ratio_to_ipopt",
    "iterations_median",
    "iterations_max",
    "build_s",
    "load_s",
    "position_error_max_m",
    "path_distance_max_m",
    "min_clearance_m",
    "collision_steps",
    "feedback_ms_median",
    "python_ms_median",
    "kernel_ms_median",
}


def _row(solver, median, scenario="s", horizon=10, group="scenarios", **kw):
    return BenchRow(group, scenario, solver, horizon, 0, steps=5, solve_ms_median=median, **kw)


def test_ratios_are_to_the_same_cases_ipopt():
    rows = [
        _row("ipopt", 10.0),
        _row("rti", 2.0),
        _row("ipopt", 40.0, scenario="t"),
        _row("rti", 8.0, scenario="t"),
        _row("rti", 5.0, horizon=20, group="horizon"),  # no ipopt for this case
        _row("ipopt", 50.0, horizon=40, group="horizon"),
    ]
    out = with_ratios(rows)
    assert [r.ratio_to_ipopt for r in out] == [1.0, 0.2, 1.0, 0.2, None, 1.0]
    # Nothing else changed.
    assert [dataclasses.replace(r, ratio_to_ipopt=None) for r in out] == rows


def test_every_promised_column_is_in_json_markdown_and_terminal_tables():
    rows = with_ratios(
        [
            _row("ipopt", 10.0, solve_ms_p99=12.0),
            _row("rti", 1.0, feedback_ms_median=0.4, min_clearance_m=0.0123),
        ]
    )
    data = json.loads(json.dumps(to_json(rows, [], META)))
    assert set(data["columns"]) >= PROMISED
    assert all(set(r) >= PROMISED for r in data["rows"])
    assert data["rows"][1]["ratio_to_ipopt"] == pytest.approx(0.1)
    assert data["meta"]["cpu"] == "test cpu"
    md = to_markdown(rows, [], META)
    headers = {c.header for c in COLUMNS}
    table_lines = [line for line in md.splitlines() if line.startswith("| scenario")]
    assert len(table_lines) == 1
    assert headers == {h.strip() for h in table_lines[0].strip("|").split("|")}
    assert "| rti | 10 | 0 | 5 | 1.00 |" in md
    assert "12.3" in md  # clearance in mm
    assert "test cpu, 2 cores" in md and META["date"] in md and "cnmpc bench" in md
    shown = {col.header for t in rich_tables(rows) for col in t.columns}
    assert headers == shown


def test_feedback_columns_only_when_a_backend_reports_it():
    md = to_markdown([_row("ipopt", 1.0)], [], META)
    assert "feedback" not in md.split("## ")[-1]


def test_busy_machine_is_said_in_the_markdown():
    assert "busy" in to_markdown([_row("ipopt", 1.0)], [], {**META, "load_end": 6.0})
    assert "busy" not in to_markdown([_row("ipopt", 1.0)], [], META)


def test_error_rows_are_shown_not_dropped():
    md = to_markdown(
        [BenchRow("scenarios", "s", "fatrop", 10, 0, error="missing fatrop")], [], META
    )
    assert "error: missing fatrop" in md


@pytest.mark.parametrize(("power", "linear"), [(0.5, True), (1.0, True), (2.0, False)])
def test_horizon_growth_fits_the_exponent(power, linear):
    rows = [_row("ipopt", 3.0 * n**power, horizon=n, group="horizon") for n in HORIZONS]
    rows.append(_row("ipopt", 1e6, horizon=10))  # other groups are ignored
    (fit,) = horizon_growth(rows)
    assert fit.slope == pytest.approx(power)
    assert fit.at_most_linear is linear
    assert fit.horizons == HORIZONS
    assert horizon_growth(rows[:1]) == []  # one horizon: nothing to fit


def test_sweep_cases_change_only_horizon_or_obstacles():
    cases = horizon_cases(["ipopt", "rti"], steps=3)
    assert [c.scenario.problem.horizon for c in cases] == [10, 10, 20, 20, 40, 40, 80, 80]
    assert {c.scenario.name for c in cases} == {"mobile-trajectory-constrained"}
    assert {c.obstacle_points for c in cases} == {6}
    obs = obstacle_cases(["ipopt"], steps=3)
    assert [c.obstacle_points for c in obs] == [6, 16, 106, 1006]
    assert {c.scenario.problem.horizon for c in obs} == {10}
    assert np.all([c.steps == 3 for c in [*cases, *obs]])
