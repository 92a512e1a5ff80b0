"""Built-in scenarios, by name: the TOML files shipped in ``cnmpc/scenarios/builtin``.

The paper's eight were Python in :mod:`cnmpc.scenarios.paper`, which stays for the code and
tests that use its pieces (start configurations, weights, targets, the path) and as the
reference that the shipped files are checked against.
"""

from __future__ import annotations

from cnmpc.scenarios import files
from cnmpc.scenarios.files.builtin import PAPER
from cnmpc.scenarios.scenario import Scenario, static_obstacles


def paper_scenario_names() -> list[str]:
    """Names of the paper's scenarios, in the paper's order (``cnmpc reproduce`` runs these)."""
    return list(PAPER)


def builtin_names() -> list[str]:
    """Every built-in scenario: :func:`paper_scenario_names`, then the other shipped files."""
    return files.builtin_names()


def get_scenario(name: str) -> Scenario:
    """The built-in scenario ``name`` (one of :func:`builtin_names`)."""
    return files.load_scenario(files.builtin_path(name)).scenario()


def resolve_scenario(name_or_path: str) -> Scenario:
    """A built-in scenario by name, or a scenario file by a path ending in ``.toml``."""
    if str(name_or_path).endswith(".toml"):
        return files.load_scenario(name_or_path).scenario()
    return get_scenario(name_or_path)


__all__ = [
    "Scenario",
    "builtin_names",
    "get_scenario",
    "paper_scenario_names",
    "resolve_scenario",
    "static_obstacles",
]
