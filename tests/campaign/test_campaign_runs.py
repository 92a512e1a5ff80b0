"""A tiny campaign (4 scenes, 2 processes), the same on a local Ray instance, a 1-minute soak."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from cnmpc.campaign.soak import slope_per_hour, soak
from cnmpc.cli import main

MODE_KEYS = (
    "scenes",
    "completed",
    "collision_steps",
    "worst_clearance_m",
    "solver_failures",
    "fallback_steps",
)


def _check_summary(out: Path, n: int) -> dict:
    s = json.loads((out / "summary.json").read_text())
    with (out / "scenes.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert s["scenes"] == len(rows) == n
    for mode in ("cost", "constrained"):
        m = s["by_mode"][mode]
        assert set(MODE_KEYS) <= set(m)
        mine = [r for r in rows if r["mode"] == mode]
        # The summary agrees with the per-scene table.
        assert m["scenes"] == len(mine)
        assert m["completed"] == sum(r["completed"] == "True" for r in mine)
        assert m["collision_steps"] == sum(int(r["collision_steps"]) for r in mine)
        assert m["fallback_steps"] == sum(int(r["fallback_steps"]) for r in mine)
    # Every scene completes or says why not.
    for r in rows:
        assert (r["completed"] == "True") == (r["reason"] == "")
        assert r["reason"] in ("", "unreachable", "blocked")
    assert s["errors"] == []
    assert s["by_mode"]["constrained"]["collision_steps"] == 0
    assert s["solve_time_ms"]["steps"] > 0 and s["solve_time_ms"]["median"] > 0
    return s


def test_tiny_campaign_in_two_processes(tmp_path: Path) -> None:
    argv = ["campaign", "--n", "4", "--seed", "11", "--jobs", "2", "--out", str(tmp_path)]
    assert main(argv) == 0
    s = _check_summary(tmp_path, 4)
    assert s["run"]["runner"] == "processes" and s["run"]["jobs"] == 2


def test_tiny_panda_campaign_counts_self_collision(tmp_path: Path) -> None:
    argv = ["campaign", "--family", "panda", "--n", "2", "--seed", "3", "--out", str(tmp_path)]
    assert main(argv) == 0
    s = _check_summary(tmp_path, 2)
    assert s["family"] == "panda" and s["by_robot"]["panda"]["scenes"] == 2
    with (tmp_path / "scenes.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    for mode in ("cost", "constrained"):
        mine = [r for r in rows if r["mode"] == mode]
        got = s["by_mode"][mode]["self_collision_steps"]
        assert got == sum(int(r["self_collision_steps"]) for r in mine)
    assert s["by_mode"]["constrained"]["self_collision_steps"] == 0
    assert all(r["solver"] == "rti" and r["n_primitives"] == "1" for r in rows)


def test_bad_family_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["campaign", "--family", "ur5", "--n", "1", "--out", str(tmp_path)]) == 2
    assert "scene family must be one of lwr4, panda, got 'ur5'" in capsys.readouterr().err


def test_campaign_on_a_local_ray_instance(tmp_path: Path) -> None:
    ray = pytest.importorskip("ray")
    try:
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
        argv = ["campaign", "--n", "2", "--seed", "11", "--ray", "local", "--out", str(tmp_path)]
        assert main(argv) == 0
    finally:
        ray.shutdown()
    s = _check_summary(tmp_path, 2)
    assert s["run"]["runner"] == "ray local"


def test_one_minute_soak() -> None:
    res = soak(1.0, seed=3, block=200)
    assert res.steps == 600 and len(res.rss_mb) == 3 and len(res.step_ms_median) == 3
    assert sum(res.statuses.values()) == 600
    assert res.collision_steps == 0 and res.max_velocity_ratio <= 1.0 + 1e-12
    assert all(r > 0 for r in res.rss_mb) and all(t > 0 for t in res.step_cpu_ms)


def test_slope_per_hour_recovers_a_known_line() -> None:
    # 60 blocks of one minute growing by 0.5 MB each: 30 MB per hour.
    values = 100.0 + 0.5 * np.arange(60) + 0.01 * np.sin(np.arange(60))
    assert slope_per_hour(values, 60.0) == pytest.approx(30.0, rel=1e-3)
    assert slope_per_hour(np.array([1.0]), 60.0) == 0.0
