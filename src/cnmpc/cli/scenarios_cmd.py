"""``cnmpc scenarios``: list the built-in scenarios, or print one's file with ``--show NAME``."""

from __future__ import annotations

import argparse
import sys


def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser("scenarios", help="list the built-in scenarios or print one's TOML file")
    p.add_argument("--show", metavar="NAME", default=None, help="print the scenario file of NAME")
    return p


def run(args: argparse.Namespace) -> int:
    from cnmpc.scenarios.files import builtin_description, builtin_names, builtin_path

    if args.show is not None:
        sys.stdout.write(builtin_path(args.show).read_text(encoding="utf-8"))
        return 0
    # Read only the descriptions: a robot of an optional extra needs not be installed to list it.
    for name in builtin_names():
        print(f"{name:32s} {builtin_description(name)}")
    return 0
