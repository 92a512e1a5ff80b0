"""The campaign's summary: per-mode figures, outcome counts, the solve-time distribution."""

from __future__ import annotations

import csv
import json
import platform
from collections import Counter
from collections.abc import Sequence
from dataclasses import asdict, fields
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from cnmpc.campaign.runner import SceneResult, solve_times
from cnmpc.campaign.scenes import MODES


def _worst(values: Sequence[float | None]) -> float | None:
    vals = [v for v in values if v is not None]
    return float(min(vals)) if vals else None


def mode_summary(results: Sequence[SceneResult]) -> dict[str, Any]:
    """Figures of the scenes of one mode."""
    return {
        "scenes": len(results),
        "completed": sum(r.completed for r in results),
        "unreachable": sum(r.reason == "unreachable" for r in results),
        "blocked": sum(r.reason == "blocked" for r in results),
        "errors": sum(bool(r.error) for r in results),
        "collision_steps": sum(r.collision_steps for r in results),
        "scenes_with_collision": sum(r.collision_steps > 0 for r in results),
        "worst_clearance_m": _worst([r.min_clearance_m for r in results]),
        "self_collision_steps": sum(r.self_collision_steps for r in results),
        "scenes_with_self_collision": sum(r.self_collision_steps > 0 for r in results),
        "worst_self_clearance_m": _worst([r.min_self_clearance_m for r in results]),
        "solver_failures": sum(r.solver_failures for r in results),
        "fallback_steps": sum(r.fallback_steps for r in results),
        "stopping_steps": sum(r.stopping_steps for r in results),
        "guarded_steps": sum(r.guarded_steps for r in results),
        "max_velocity_violation": max((r.velocity_violation for r in results), default=0.0),
    }


def timing(ms: np.ndarray) -> dict[str, Any]:
    """Distribution of step times [ms]."""
    if ms.size == 0:
        return {"steps": 0}
    q = np.percentile(ms, [50, 90, 99])
    return {
        "steps": int(ms.size),
        "median": float(q[0]),
        "p90": float(q[1]),
        "p99": float(q[2]),
        "max": float(ms.max()),
        "histogram_ms": _histogram(ms),
    }


def _histogram(ms: np.ndarray) -> dict[str, int]:
    edges = [0, 10, 20, 50, 100, 200, 500, np.inf]
    counts, _ = np.histogram(ms, bins=edges)
    return {
        f"{lo:g}-{hi:g}" if np.isfinite(hi) else f">{lo:g}": int(c)
        for lo, hi, c in zip(edges[:-1], edges[1:], counts, strict=True)
    }


def summarize(
    results: Sequence[SceneResult],
    *,
    seed: int,
    jobs: int,
    wall_s: float,
    runner: str,
    family: str = "lwr4",
) -> dict[str, Any]:
    """The ``summary.json`` dictionary."""
    results = sorted(results, key=lambda r: r.index)
    n = len(results)
    done = sum(r.completed for r in results)
    first = np.array([r.solve_ms[0] for r in results if r.solve_ms])
    rest = solve_times([_drop_first(r) for r in results])
    return {
        "seed": seed,
        "family": family,
        "scenes": n,
        "completed": done,
        "success_rate": done / n if n else None,
        "outcomes": dict(Counter(r.reason or "completed" for r in results)),
        "by_mode": {m: mode_summary([r for r in results if r.mode == m]) for m in MODES},
        "by_task": {
            t: {
                "scenes": sum(r.task == t for r in results),
                "completed": sum(r.completed and r.task == t for r in results),
            }
            for t in ("pose", "trajectory", "path")
        },
        "by_robot": {
            k: {
                "scenes": sum(r.robot == k for r in results),
                "completed": sum(r.completed and r.robot == k for r in results),
            }
            for k in ("fixed", "mobile", "panda")
            if k != "panda" or any(r.robot == k for r in results)
        },
        "near_targets": {
            "scenes": sum(r.near for r in results),
            "completed": sum(r.near and r.completed for r in results),
        },
        "far_targets": {
            "scenes": sum(r.far for r in results),
            "reported_unreachable": sum(r.far and r.reason == "unreachable" for r in results),
        },
        "solve_time_ms": timing(rest),
        "first_step_ms": timing(first),
        "errors": [f"scene {r.index}: {r.error}" for r in results if r.error],
        "run": {
            "runner": runner,
            "jobs": jobs,
            "wall_s": wall_s,
            "date": datetime.now(UTC).isoformat(timespec="seconds"),
            "machine": f"{platform.node()} {platform.machine()} {platform.processor()}".strip(),
            "python": platform.python_version(),
        },
    }


def _drop_first(r: SceneResult) -> SceneResult:
    """The result without its first (cold-start) step time."""
    return SceneResult(**{**asdict(r), "solve_ms": r.solve_ms[1:]})


def write_outputs(out: Path, results: Sequence[SceneResult], summary: dict[str, Any]) -> None:
    """``out/summary.json`` and ``out/scenes.csv`` (one row per scene, no step times)."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    cols = [f.name for f in fields(SceneResult) if f.name != "solve_ms"]
    with (out / "scenes.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        for r in sorted(results, key=lambda r: r.index):
            row = asdict(r)
            w.writerow({c: row[c] for c in cols})


def print_table(summary: dict[str, Any]) -> None:
    """The per-mode table on the terminal."""
    from rich.table import Table

    from cnmpc.ui import console

    t = Table(
        title=f"campaign seed {summary['seed']} ({summary['family']}): {summary['scenes']} scenes"
    )
    keys = (
        "scenes",
        "completed",
        "unreachable",
        "blocked",
        "errors",
        "collision_steps",
        "worst_clearance_m",
        "self_collision_steps",
        "worst_self_clearance_m",
        "solver_failures",
        "fallback_steps",
        "guarded_steps",
    )
    t.add_column("mode")
    short = {
        "worst_clearance_m": "min clear m",
        "collision_steps": "collisions",
        "self_collision_steps": "self coll",
        "worst_self_clearance_m": "min self m",
    }
    for k in keys:
        t.add_column(short.get(k, k.split("_")[0]), justify="right")
    for mode, m in summary["by_mode"].items():
        t.add_row(mode, *(_cell(m[k]) for k in keys))
    console.print(t)
    st = summary["solve_time_ms"]
    if st["steps"]:
        console.print(
            f"step time \\[ms]: median {st['median']:.1f} · p90 {st['p90']:.1f} · "
            f"p99 {st['p99']:.1f} · max {st['max']:.1f} over {st['steps']} steps; "
            f"success rate {summary['success_rate']:.1%}"
        )


def _cell(v: Any) -> str:
    if v is None:
        return "n/a"
    return f"{v:.4f}" if isinstance(v, float) else str(v)
