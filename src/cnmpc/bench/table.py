"""Benchmark rows as a rich table, JSON and Markdown, with each backend's ratio to ipopt."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from cnmpc.bench.cases import REFERENCE
from cnmpc.bench.measure import BenchRow
from cnmpc.bench.slots_timing import SlotTiming, markdown_slot_table
from cnmpc.bench.sweeps import LINEAR_TOLERANCE, SWEEP_SCENARIO, GrowthFit

TITLES = {
    "scenarios": "Paper scenarios",
    "horizon": f"Horizon sweep ({SWEEP_SCENARIO}, Np = 10…80)",
    "obstacles": f"Obstacle sweep ({SWEEP_SCENARIO} + a cloud of extra points)",
}


def with_ratios(rows: Sequence[BenchRow]) -> list[BenchRow]:
    """Each row with ``ratio_to_ipopt`` = its median step time over the ipopt row's of the same
    case (same group, scenario, horizon and obstacle points) from the same rows."""
    ref = {
        r.key: r.solve_ms_median
        for r in rows
        if r.solver == REFERENCE and r.solve_ms_median is not None
    }
    out = []
    for r in rows:
        base = ref.get(r.key)
        ratio = r.solve_ms_median / base if base and r.solve_ms_median is not None else None
        out.append(dataclasses.replace(r, ratio_to_ipopt=ratio))
    return out


@dataclass(frozen=True)
class Column:
    """A table column: the row field, its header, how a value is printed, and which part of
    the terminal output it goes to (``key`` columns go to both)."""

    field: str
    header: str
    fmt: Callable[[Any], str]
    part: str = "time"


def _num(digits: int, scale: float = 1.0) -> Callable[[Any], str]:
    return lambda v: "–" if v is None else f"{v * scale:.{digits}f}"


def _int(v: Any) -> str:
    return "–" if v is None else str(v)


def _yes(v: Any) -> str:
    return "–" if v is None else ("yes" if v else "no")


#: Every column of the tables, in order (the feedback columns only when a backend has them).
COLUMNS: tuple[Column, ...] = (
    Column("scenario", "scenario", str, "key"),
    Column("solver", "solver", str, "key"),
    Column("horizon", "Np", _int, "key"),
    Column("obstacle_points", "obst. pts", _int, "key"),
    Column("steps", "steps", _int),
    Column("solve_ms_median", "median ms", _num(2)),
    Column("solve_ms_p95", "p95 ms", _num(2)),
    Column("solve_ms_p99", "p99 ms", _num(2)),
    Column("solve_ms_max", "max ms", _num(2)),
    Column("solve_ms_first", "first ms", _num(1)),
    Column("ratio_to_ipopt", "× ipopt", _num(2)),
    Column("feedback_ms_median", "feedback median ms", _num(3)),
    Column("feedback_ms_p99", "feedback p99 ms", _num(3)),
    Column("python_ms_median", "Python median ms", _num(3)),
    Column("kernel_ms_median", "kernels median ms", _num(3)),
    Column("iterations_median", "iter median", _num(1)),
    Column("iterations_max", "iter max", _int),
    Column("build_s", "build s", _num(2)),
    Column("load_s", "load s", _num(3)),
    Column("position_error_max_m", "pos. err. max mm", _num(2, 1e3), "quality"),
    Column("position_error_final_m", "pos. err. final mm", _num(2, 1e3), "quality"),
    Column("path_distance_max_m", "path dist. max mm", _num(2, 1e3), "quality"),
    Column("min_clearance_m", "min clearance mm", _num(1, 1e3), "quality"),
    Column("collision_steps", "collision steps", _int, "quality"),
    Column("reached", "reached", _yes, "quality"),
    Column("solver_failures", "failures", _int, "quality"),
)
FEEDBACK = {"feedback_ms_median", "feedback_ms_p99", "python_ms_median", "kernel_ms_median"}


def columns_for(rows: Sequence[BenchRow]) -> list[Column]:
    """The columns to show: the feedback and Python ones only if some row has a feedback
    time."""
    has_fb = any(r.feedback_ms_median is not None for r in rows)
    return [c for c in COLUMNS if has_fb or c.field not in FEEDBACK]


def groups(rows: Sequence[BenchRow]) -> dict[str, list[BenchRow]]:
    """Rows by group, in :data:`TITLES` order."""
    return {g: [r for r in rows if r.group == g] for g in TITLES if any(r.group == g for r in rows)}


def _cells(row: BenchRow, cols: Sequence[Column]) -> list[str]:
    if row.error is not None:
        head = [c.fmt(getattr(row, c.field)) for c in cols[:4]]
        return [*head, f"error: {row.error}", *([""] * (len(cols) - 5))]
    return [c.fmt(getattr(row, c.field)) for c in cols]


def fit_lines(fits: Sequence[GrowthFit]) -> list[str]:
    """One sentence per solver on how step time grows with Np."""
    return [
        f"{f.solver}: median step time ∝ Np^{f.slope:.2f} over Np = "
        f"{', '.join(map(str, f.horizons))} → "
        + ("at most linear" if f.at_most_linear else "faster than linear")
        + f" (tolerance +{LINEAR_TOLERANCE})"
        for f in fits
    ]


def rich_tables(rows: Sequence[BenchRow]) -> list[Table]:
    """Two rich tables per group, to fit a terminal: step times, then tracking and clearance
    (both keyed by scenario, solver, Np and obstacle points)."""
    tables = []
    for group, grows in groups(rows).items():
        for part, what in (("time", "time per step"), ("quality", "tracking and clearance")):
            cols = [c for c in columns_for(grows) if c.part in ("key", part)]
            t = Table(title=f"{TITLES[group]}: {what}")
            for c in cols:
                t.add_column(
                    c.header, justify="left" if c.field in ("scenario", "solver") else "right"
                )
            for r in grows:
                t.add_row(*_cells(r, cols))
            tables.append(t)
    return tables


def print_tables(rows: Sequence[BenchRow], fits: Sequence[GrowthFit], console: Console) -> None:
    """Print the tables and the growth fits."""
    for t in rich_tables(rows):
        console.print(t)
    for line in fit_lines(fits):
        console.print(line)


def to_json(
    rows: Sequence[BenchRow],
    fits: Sequence[GrowthFit],
    meta: dict[str, Any],
    slot_timing: Sequence[SlotTiming] = (),
) -> dict[str, Any]:
    """The whole benchmark as a JSON-ready dictionary."""
    return {
        "meta": meta,
        "columns": [c.field for c in COLUMNS],
        "rows": [dataclasses.asdict(r) for r in rows],
        "horizon_growth": [dataclasses.asdict(f) for f in fits],
        "linear_tolerance": LINEAR_TOLERANCE,
        "slot_timing": [dataclasses.asdict(t) for t in slot_timing],
    }


def write_json(path: Path, data: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2) + "\n")


def markdown_table(rows: Sequence[BenchRow]) -> str:
    """A GitHub Markdown table of ``rows``."""
    cols = columns_for(rows)
    lines = [
        "| " + " | ".join(c.header for c in cols) + " |",
        "|" + "|".join("---" if c.field in ("scenario", "solver") else "--:" for c in cols) + "|",
    ]
    lines += ["| " + " | ".join(_cells(r, cols)) + " |" for r in rows]
    return "\n".join(lines)


def to_markdown(
    rows: Sequence[BenchRow],
    fits: Sequence[GrowthFit],
    meta: dict[str, Any],
    slot_timing: Sequence[SlotTiming] = (),
) -> str:
    """docs/benchmarks.md: how the figures were made, where, and the tables."""
    load = f"{meta['load_start']} at the start, {meta.get('load_end')} at the end"
    busy = (meta.get("load_start") or 0) > 0.5 * (meta.get("cores") or 1) or (
        meta.get("load_end") or 0
    ) > 0.5 * (meta.get("cores") or 1)
    out = [
        "# Benchmarks",
        "",
        "Closed-loop runs of the paper's scenarios (and, by default, `panda-self-collision`)",
        "with the kinematic plant. This file is written by `cnmpc bench --markdown",
        "docs/benchmarks.md`; re-run the command below to regenerate it (add `--json FILE`",
        "for every figure in machine-readable form).",
        "",
        "```sh",
        meta["command"],
        "```",
        "",
        f"- date: {meta['date']}",
        f"- machine: {meta['cpu']}, {meta['cores']} cores ({meta['platform']})",
        f"- software: Python {meta['python']}, "
        + ", ".join(f"{k} {v}" for k, v in meta["versions"].items()),
        f"- 1-minute load average: {load}"
        + (
            " — **the machine was busy with other work while this ran: the times are noisy"
            " and pessimistic; re-run on a quiet machine before comparing them**"
            if busy
            else ""
        ),
        "",
        "What the columns mean: times are of the whole `Controller.step` (parameters, warm",
        "start, solve) per control step, over steps 2… (median, p95, p99, max); `first` is the",
        "cold first step. `× ipopt` is the median over ipopt's median for the same case in the",
        "same run. `build` is the wall time of `Controller(...)` (transcription and solver",
        "build, compiling included), `load` a backend's time to load cached compiled code.",
        "`feedback` (rti): the part of a step that needs the measured state; `Python` (rti):",
        "the step less its time inside compiled code, the linearisations, the QPs and the small",
        "kernels around them; `kernels`: the time inside those kernels (the bounds, the clamp,",
        "the guard's first check, the reference rows, the screening, the kinematics maps,",
        "the slot choice, and the C between them in the usual step's one call).",
        "Position error: the largest tool position error after the first second, and the",
        "final one; path distance: the largest distance of the tool from the path (path",
        "tasks). Clearance: the smallest `d − d_min` of any test point to any obstacle point;",
        "a collision step has it below 0.",
        "",
    ]
    for group, grows in groups(rows).items():
        out += [f"## {TITLES[group]}", "", markdown_table(grows), ""]
        if group == "horizon":
            out += [f"- {line}" for line in fit_lines(fits)] + [""]
        if group == "obstacles":
            out += OBSTACLE_NOTES
    if slot_timing:
        out += [*SLOT_NOTES, markdown_slot_table(slot_timing), ""]
    return "\n".join(out)


OBSTACLE_NOTES = [
    "The cloud: n extra points on 3 cm spheres around the six obstacle points (seeded,",
    "`cnmpc.bench.with_cloud`). Each test point keeps K = 6 slots, so the NLP has the same size",
    "for every cloud; the slots are the 6 points of smallest distance over the predicted motion",
    "(the shifted last plan), chosen again every step (`ocp.obstacles.nearest_slots`).",
    "",
    "At a cold start the predicted motion is the robot standing still, so a test point's 6",
    "slots can all go to the nearest cluster while the first plan sweeps it into another one",
    "(with `fixed-pose-obstacles` and 400 points on 3 cm spheres: 45 mm inside d_min at step 1).",
    "The controller therefore chooses the slots again along the solved plan and solves once more",
    "when a new slot holds a point that the plan does not keep clear of: outside d_min in the",
    "constraint mode, 2·d_min in the cost modes, where the barrier pulls on every slot",
    "(`SlotCheck.clear_of` in `control/slot_check.py`, tests/bench/test_bench_obstacle_slots.py).",
    "A dense cloud's nearest few points change nearly every step; with 1000 points that leaves 1.23",
    "solves per step instead of 1.58. In the constraint modes the clearance guard checks each",
    "command against the cloud: against the points that a motion of its reach can bring inside",
    "a minimum distance, which are the same checks (`control/point_screen.py`). On the usual",
    "real-time step (rti) the choice along the shifted plan, the choice again along the new",
    "plan and the check of its clearance run inside the step's one C call",
    "(`ocp/point_choice.c`, the same slots and decisions); a step solved again is Python's.",
    "",
]
SLOT_NOTES = [
    "## Choosing the slots: time per step",
    "",
    "`nearest_slots` (squared distances as one matrix product of augmented rows per chunk of",
    "stages, minimum over",
    "stages, `argpartition`) against a `scipy.spatial.cKDTree` query of each stage's k nearest",
    "(`cnmpc.bench.slots_timing`), random points, median of 15 calls. The tree only pays from",
    "several thousand points at long horizons, so the product is what the controller uses.",
    "",
]
