"""``cnmpc scenarios``: list the built-in scenarios."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    return sub.add_parser("scenarios", help="list the built-in scenarios")


def run(args: argparse.Namespace) -> int:
    from cnmpc.scenarios import get_scenario, scenario_names

    for name in scenario_names():
        print(f"{name:32s} {get_scenario(name).description}")
    return 0
