"""The ``cnmpc`` command line. Every error exits with code 2 and one line on stderr."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from cnmpc.errors import CnmpcError


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit code 2
        self.exit(2, f"cnmpc: error: {message}\n")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="cnmpc", description="Cartesian NMPC of redundant manipulators around obstacles."
    )
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    sub.add_parser("scenarios", help="list the built-in scenarios")
    run = sub.add_parser("run", help="run one scenario in closed loop and write its outputs")
    run.add_argument("name", help="a built-in scenario (see `cnmpc scenarios`)")
    run.add_argument("--out", type=Path, default=None, help="output directory [out/NAME]")
    run.add_argument("--solver", default=None, help="solver backend [the scenario's]")
    run.add_argument(
        "--steps", type=int, default=None, help="number of control steps [whole scenario]"
    )
    rep = sub.add_parser("reproduce", help="run all paper scenarios, write figures and report.md")
    rep.add_argument("--out", type=Path, default=Path("out"), help="output directory [out]")
    rep.add_argument("--solver", default=None, help="solver backend [each scenario's]")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "scenarios":
            return _scenarios()
        if args.command == "run":
            return _run(args)
        if args.command == "reproduce":
            from cnmpc.reproduce import reproduce

            reproduce(args.out, solver=args.solver)
            return 0
    except CnmpcError as exc:
        print(f"cnmpc: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("cnmpc: interrupted", file=sys.stderr)
        return 130
    return 2


def _scenarios() -> int:
    from cnmpc.scenarios import get_scenario, scenario_names

    for name in scenario_names():
        print(f"{name:32s} {get_scenario(name).description}")
    return 0


def _run(args: argparse.Namespace) -> int:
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


if __name__ == "__main__":
    raise SystemExit(main())
