"""The command line as a user runs it."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cnmpc.cli import main


def test_scenarios_lists_builtins(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    assert "fixed-pose " in out and "mobile-trajectory " in out


def test_run_writes_metrics_log_and_plots(tmp_path: Path) -> None:
    assert main(["run", "fixed-pose", "--out", str(tmp_path), "--steps", "12"]) == 0
    m = json.loads((tmp_path / "metrics.json").read_text())
    for key in (
        "scenario",
        "robot",
        "n_joints",
        "solver",
        "Ts",
        "horizon",
        "steps",
        "solve_time_ms",
        "position_error_m",
        "orientation_error_rad",
        "limit_violation",
        "reached",
        "solver_failures",
        "min_clearance_m",
        "collision_steps",
        "path_progress",
    ):
        assert key in m
    assert m["steps"] == 12 and m["solver"] == "ipopt" and m["n_joints"] == 7
    with np.load(tmp_path / "log.npz") as log:
        assert log["q"].shape == (12, 7)
    assert (tmp_path / "position.png").stat().st_size > 5000
    assert (tmp_path / "compute_time.png").exists() and (tmp_path / "errors.png").exists()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["run", "nope"], "unknown scenario 'nope'"),
        (["run", "fixed-pose", "--solver", "nope"], "unknown solver 'nope'"),
        (["run", "fixed-pose", "--steps", "0"], "--steps must be an integer ≥ 1"),
        (["run", "fixed-pose", "--steps", "x"], "invalid int value"),
        (["run", "fixed-pose", "--servo-rate", "7"], "whole number ≥ 1 of servo periods"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_errors_exit_2_with_one_line(argv: list[str], message: str) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "cnmpc.cli", *argv], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert message in proc.stderr
    assert "Traceback" not in proc.stderr
    assert lines[-1].startswith("cnmpc: error:")


def test_python_dash_m_cnmpc_is_the_cli() -> None:
    def listing(module: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [sys.executable, "-m", module, "scenarios"], capture_output=True, text=True, timeout=120
        )

    package, cli = listing("cnmpc"), listing("cnmpc.cli")
    assert package.returncode == cli.returncode == 0, package.stderr
    assert "fixed-pose " in package.stdout and package.stdout == cli.stdout
