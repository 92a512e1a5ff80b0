"""``cnmpc bench``: scenarios × backends (ipopt always among them), tables, JSON, Markdown."""

from __future__ import annotations

import argparse
import os
import shlex
import time
from pathlib import Path

from cnmpc.errors import CnmpcError

SWEEPS = ("none", "horizon", "obstacles", "all")
MAX_PAUSE_MS = 1000.0  # a pause between steps longer than a second measures nothing more
TABLE_WIDTH = 200  # characters, when stdout is a file or a pipe


def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "bench",
        help="measure scenarios × solver backends against ipopt in the same run",
        description="Closed-loop runs of scenarios with each backend: step-time percentiles, "
        "iterations, build/load time, tracking and clearance, and each median as a ratio to "
        "ipopt's from the same run.",
    )
    p.add_argument(
        "--scenarios",
        nargs="+",
        metavar="NAME",
        default=None,
        help="built-in scenarios, space- or comma-separated [the paper's eight and "
        "panda-self-collision]",
    )
    p.add_argument(
        "--solvers",
        nargs="+",
        metavar="NAME",
        default=None,
        help="backends, space- or comma-separated [all registered]; ipopt is always added",
    )
    p.add_argument(
        "--steps", type=int, default=None, help="cap on control steps per run [whole scenario]"
    )
    p.add_argument(
        "--sweep",
        choices=SWEEPS,
        default="none",
        help="also run the horizon sweep (Np = 10, 20, 40, 80), the obstacle sweep "
        "(0, 10, 100, 1000 extra points), or both [none]",
    )
    p.add_argument(
        "--pause-ms",
        type=float,
        default=0.0,
        metavar="MS",
        help="sleep this long between control steps, as a loop that waits for its next cycle "
        "does: the steps then start with the CPU's caches cold, as on a robot at 10 Hz [0: "
        "back to back]",
    )
    p.add_argument("--json", type=Path, default=None, metavar="FILE", help="write every figure")
    p.add_argument(
        "--markdown", type=Path, default=None, metavar="FILE", help="write docs/benchmarks.md"
    )
    return p


def _names(values: list[str] | None) -> list[str] | None:
    """``["a,b", "c"]`` → ``["a", "b", "c"]``; ``None`` stays ``None``."""
    if values is None:
        return None
    return [v for item in values for v in item.split(",") if v]


def _check_writable(path: Path | None, option: str) -> None:
    """Fail before a long benchmark, not after it, when an output file cannot be written."""
    if path is None:
        return
    if path.is_dir():
        raise CnmpcError(f"{option} must be a file path, got the directory {str(path)!r}")
    parent = next((p for p in path.absolute().parents if p.exists()), None)
    if parent is None or not parent.is_dir() or not os.access(parent, os.W_OK):
        raise CnmpcError(f"{option}: cannot write {str(path)!r} (no writable parent directory)")


def command_line(args: argparse.Namespace) -> str:
    """The ``cnmpc bench`` command that reproduces ``args``."""
    parts = ["cnmpc", "bench"]
    for opt in ("scenarios", "solvers"):
        names = _names(getattr(args, opt))
        if names:
            parts += [f"--{opt}", *names]
    if args.steps is not None:
        parts += ["--steps", str(args.steps)]
    if args.sweep != "none":
        parts += ["--sweep", args.sweep]
    if args.pause_ms:
        parts += ["--pause-ms", f"{args.pause_ms:g}"]
    for opt in ("json", "markdown"):
        if getattr(args, opt) is not None:
            parts += [f"--{opt}", str(getattr(args, opt))]
    return shlex.join(parts)


def run(args: argparse.Namespace) -> int:
    from rich.console import Console

    from cnmpc.bench import (
        horizon_cases,
        horizon_growth,
        measure,
        obstacle_cases,
        resolve_scenarios,
        resolve_solvers,
        scenario_cases,
        to_json,
        to_markdown,
        with_ratios,
    )
    from cnmpc.bench.machine import load_average, machine_info
    from cnmpc.bench.slots_timing import time_slots
    from cnmpc.bench.table import print_tables, write_json
    from cnmpc.ui import console, progress

    if args.steps is not None and args.steps < 1:
        raise CnmpcError(f"--steps must be an integer ≥ 1, got {args.steps}")
    if not 0.0 <= args.pause_ms <= MAX_PAUSE_MS:  # also NaN
        raise CnmpcError(f"--pause-ms must be in [0, {MAX_PAUSE_MS:g}] ms, got {args.pause_ms:g}")
    pause_s = args.pause_ms / 1e3
    _check_writable(args.json, "--json")
    _check_writable(args.markdown, "--markdown")
    scenarios = resolve_scenarios(_names(args.scenarios))
    solvers = resolve_solvers(_names(args.solvers))
    meta = machine_info(command_line(args))
    cases = scenario_cases(scenarios, solvers, args.steps)
    if args.sweep in ("horizon", "all"):
        cases += horizon_cases(solvers, args.steps)
    if args.sweep in ("obstacles", "all"):
        cases += obstacle_cases(solvers, args.steps)

    rows = []
    for i, case in enumerate(cases, 1):
        steps = case.steps or case.scenario.steps
        label = (
            f"[{i}/{len(cases)}] {case.scenario.name} Np={case.scenario.problem.horizon} "
            f"obst={case.obstacle_points} × {case.solver}"
        )
        with progress(label, steps) as advance:

            def step(k: int, cmd: object, advance=advance) -> None:
                advance()
                if pause_s:
                    time.sleep(pause_s)

            rows.append(measure(case, on_step=step))
    rows = with_ratios(rows)
    slot_timing = time_slots() if args.sweep in ("obstacles", "all") else []
    fits = horizon_growth(rows)
    meta["load_end"] = load_average()

    out = Console()  # the tables on stdout, progress and notes on stderr
    if not out.is_terminal:
        out = Console(width=TABLE_WIDTH)
    print_tables(rows, fits, out)
    if args.json is not None:
        write_json(args.json, to_json(rows, fits, meta, slot_timing))
        console.print(f"wrote {args.json}")
    if args.markdown is not None:
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text(to_markdown(rows, fits, meta, slot_timing))
        console.print(f"wrote {args.markdown}")
    return 0
