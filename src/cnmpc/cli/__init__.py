"""The ``cnmpc`` command line. Every error exits with code 2 and one line on stderr.

One module per subcommand; each has ``register(subparsers)`` and ``run(args) -> int``.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from types import ModuleType

from cnmpc.cli import (
    bench_cmd,
    campaign_cmd,
    init_cmd,
    replay_cmd,
    reproduce_cmd,
    run_cmd,
    scenarios_cmd,
    soak_cmd,
    verify_cmd,
)
from cnmpc.cli._parser import Parser
from cnmpc.errors import CnmpcError

#: Subcommands in the order ``cnmpc --help`` lists them.
COMMANDS: tuple[ModuleType, ...] = (
    scenarios_cmd,
    init_cmd,
    run_cmd,
    replay_cmd,
    reproduce_cmd,
    bench_cmd,
    campaign_cmd,
    soak_cmd,
    verify_cmd,
)


def build_parser() -> argparse.ArgumentParser:
    p = Parser(
        prog="cnmpc", description="Cartesian NMPC of redundant manipulators around obstacles."
    )
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)
    for cmd in COMMANDS:
        cmd.register(sub).set_defaults(handler=cmd.run)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.handler(args))
    except CnmpcError as exc:
        print(f"cnmpc: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("cnmpc: interrupted", file=sys.stderr)
        return 130


__all__ = ["COMMANDS", "build_parser", "main"]
