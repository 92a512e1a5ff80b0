"""``cnmpc verify``: every built-in scenario × backend × plant, judged against issue 12's targets.

Exit code 0 when every target holds, 1 when one fails, 2 for bad input.
"""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path

from cnmpc.cli.bench_cmd import TABLE_WIDTH, _check_writable, _names
from cnmpc.errors import InputError


def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "verify",
        help="run every scenario × solver × plant and check the targets (limits, accuracy, time)",
        description="Closed-loop runs of the built-in scenarios with each backend and plant, one "
        "table row each, then one verdict per target: the servo stream within the acceleration "
        "and jerk limits, no collision, the paper's results, mobile-trajectory-smooth within "
        "0.3 mm, no step longer than Ts. Exit code 0 when every target holds, 1 when one fails.",
    )
    p.add_argument(
        "--scenarios",
        nargs="+",
        metavar="NAME",
        default=None,
        help="built-in scenarios, space- or comma-separated [all built-in]",
    )
    p.add_argument(
        "--solvers",
        nargs="+",
        metavar="NAME",
        default=None,
        help="backends, space- or comma-separated [ipopt,rti,fatrop]",
    )
    p.add_argument(
        "--plants",
        nargs="+",
        metavar="NAME",
        default=None,
        help="plants, space- or comma-separated [kinematic,mujoco]",
    )
    p.add_argument(
        "--no-budget",
        action="store_true",
        help="run without a time budget per step, for the solvers' own step times [a budget "
        "of one sample time, as on a robot]",
    )
    p.add_argument("--jobs", type=int, default=1, help="worker processes [1]")
    p.add_argument("--json", type=Path, default=None, metavar="FILE", help="write the rows")
    p.add_argument(
        "--markdown", type=Path, default=None, metavar="FILE", help="write the rows as Markdown"
    )
    return p


def command_line(args: argparse.Namespace) -> str:
    """The ``cnmpc verify`` command that reproduces ``args``."""
    parts = ["cnmpc", "verify"]
    for opt in ("scenarios", "solvers", "plants"):
        names = _names(getattr(args, opt))
        if names:
            parts += [f"--{opt}", ",".join(names)]
    if args.no_budget:
        parts.append("--no-budget")
    if args.jobs != 1:
        parts += ["--jobs", str(args.jobs)]
    for opt in ("json", "markdown"):
        if getattr(args, opt) is not None:
            parts += [f"--{opt}", str(getattr(args, opt))]
    return shlex.join(parts)


def run(args: argparse.Namespace) -> int:
    from rich.console import Console

    from cnmpc.bench.machine import load_average, machine_info
    from cnmpc.bench.targets import all_hold
    from cnmpc.bench.verify import by_plant, in_case_order, run_cases, verify_cases
    from cnmpc.bench.verify_report import rich_table, verdict_lines
    from cnmpc.ui import console, progress

    if isinstance(args.jobs, bool) or args.jobs < 1:
        raise InputError(f"--jobs must be an integer ≥ 1, got {args.jobs}")
    _check_writable(args.json, "--json")
    _check_writable(args.markdown, "--markdown")
    cases = verify_cases(_names(args.scenarios), _names(args.solvers), _names(args.plants))
    meta = machine_info(command_line(args))
    meta["budget"] = "none" if args.no_budget else "one sample time per step"
    rows: list = []
    with progress(f"verify: {len(cases)} runs, {args.jobs} jobs", len(cases)) as advance:
        # Plant by plant (the kinematic runs are the quick ones), but tabled scenario-major.
        for row in run_cases(by_plant(cases), args.jobs, real_time=not args.no_budget):
            rows.append(row)
            advance()
            if len(rows) < len(cases):  # a long verification keeps what it has so far
                _write(args, in_case_order(rows, cases), meta | {"runs_done": len(rows)})
    rows = in_case_order(rows, cases)
    meta["load_end"] = load_average()
    results = _write(args, rows, meta)

    out = Console()  # the table and verdicts on stdout, progress and notes on stderr
    if not out.is_terminal:
        out = Console(width=TABLE_WIDTH)
    out.print(f"{meta['date']} · {meta['cpu']} · {meta['cores']} cores · load {meta['load_start']}"
              f" → {meta['load_end']}", markup=False, highlight=False)  # fmt: skip
    out.print(rich_table(rows))
    for line in verdict_lines(results):
        out.print(line, markup=False, highlight=False, soft_wrap=True)
    for r in rows:
        if r.error:
            out.print(f"error {r.scenario}/{r.solver}/{r.plant}: {r.error}", markup=False)
    for path in (args.json, args.markdown):
        if path is not None:
            console.print(f"wrote {path}")
    return 0 if all_hold(results) else 1


def _write(args: argparse.Namespace, rows: list, meta: dict) -> list:
    """The verdicts on ``rows``, written with them to ``--json`` and ``--markdown``."""
    from cnmpc.bench.table import write_json
    from cnmpc.bench.targets import verdicts
    from cnmpc.bench.verify_report import to_json, to_markdown

    results = verdicts(rows)
    if args.json is not None:
        write_json(args.json, to_json(rows, results, meta))
    if args.markdown is not None:
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text(to_markdown(rows, results, meta))
    return results
