"""``cnmpc reproduce``: all paper scenarios, their figures and report.md."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    rep = sub.add_parser("reproduce", help="run all paper scenarios, write figures and report.md")
    rep.add_argument("--out", type=Path, default=Path("out"), help="output directory [out]")
    rep.add_argument("--solver", default=None, help="solver backend [each scenario's]")
    return rep


def run(args: argparse.Namespace) -> int:
    from cnmpc.reproduce import reproduce

    reproduce(args.out, solver=args.solver)
    return 0
