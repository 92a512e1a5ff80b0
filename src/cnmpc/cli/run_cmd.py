"""``cnmpc run NAME``: one scenario in closed loop, with its outputs written."""

from __future__ import annotations

import argparse
from pathlib import Path

from cnmpc.errors import CnmpcError


def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    run = sub.add_parser("run", help="run one scenario in closed loop and write its outputs")
    run.add_argument("name", help="a built-in scenario (see `cnmpc scenarios`)")
    run.add_argument("--out", type=Path, default=None, help="output directory [out/NAME]")
    run.add_argument("--solver", default=None, help="solver backend [the scenario's]")
    run.add_argument(
        "--steps", type=int, default=None, help="number of control steps [whole scenario]"
    )
    return run


def run(args: argparse.Namespace) -> int:
    from cnmpc.experiment import run_scenario, write_outputs
    from cnmpc.scenarios import get_scenario
    from cnmpc.solvers import available_backends
    from cnmpc.ui import progress, summary

    scenario = get_scenario(args.name)
    if args.solver is not None and args.solver not in available_backends():
        raise CnmpcError(
            f"unknown solver {args.solver!r}; available: {', '.join(available_backends())}"
        )
    if args.steps is not None and args.steps < 1:
        raise CnmpcError(f"--steps must be an integer ≥ 1, got {args.steps}")
    steps = args.steps or scenario.steps
    out = args.out or Path("out") / scenario.name
    with progress(f"{scenario.name}", steps) as advance:
        result = run_scenario(scenario, args.solver, steps, on_step=lambda k, cmd: advance())
    write_outputs(result, out)
    summary(result.metrics, out)
    return 0
