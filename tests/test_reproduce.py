"""``cnmpc reproduce``'s report and its on-screen table: paper against measurement."""

from __future__ import annotations

import pytest
from rich.console import Console

from cnmpc.bench.machine import cpu_model
from cnmpc.experiment import RunResult, run_scenario
from cnmpc.reproduce import comparison_table, report
from cnmpc.scenarios import get_scenario


@pytest.fixture(scope="module")
def results() -> dict[str, RunResult]:
    names = ("fixed-pose", "fixed-pose-obstacles", "mobile-path-cost")
    return {n: run_scenario(get_scenario(n), steps=3) for n in names}


def test_table_has_one_row_per_scenario_with_paper_and_measurement(
    results: dict[str, RunResult],
) -> None:
    console = Console(record=True, width=80)
    console.print(comparison_table(results))
    # Wrapped cells interleave across columns; each number stays whole.
    words = console.export_text().split()
    for name, r in results.items():
        assert name in words
        assert f"{r.metrics['position_error_m']['final'] * 1e3:.1f}" in words
        clearance = r.metrics["min_clearance_m"]
        if clearance is not None:  # the obstacle scenarios report their clearance
            assert f"{clearance * 1e3:.1f}" in words
    assert len(console.export_text().splitlines()) < 30  # one screen
    assert "error [mm]" in " ".join(words)  # the units, in the caption


def test_report_names_the_cpu_and_what_the_paper_shows(results: dict[str, RunResult]) -> None:
    text = report(results)
    assert cpu_model() in text and "unknown CPU" not in text
    assert "not in the extracted text" not in text
    assert "Fig. 5" in text  # VI-C case 2: the paper shows it in a figure, states no number
