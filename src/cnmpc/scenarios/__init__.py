"""Built-in scenarios, by name."""

from __future__ import annotations

from collections.abc import Callable

from cnmpc.scenarios import files, paper
from cnmpc.scenarios.scenario import Scenario, static_obstacles

_BUILTIN: dict[str, Callable[[], Scenario]] = {
    "fixed-pose": paper.fixed_pose,
    "fixed-pose-obstacles": paper.fixed_pose_obstacles,
    "mobile-trajectory": paper.mobile_trajectory,
    "mobile-trajectory-cost": paper.mobile_trajectory_cost,
    "mobile-trajectory-constrained": paper.mobile_trajectory_constrained,
    "mobile-path": paper.mobile_path,
    "mobile-path-cost": paper.mobile_path_cost,
    "mobile-path-constrained": paper.mobile_path_constrained,
}


def scenario_names() -> list[str]:
    """Names of the built-in scenarios, in the paper's order."""
    return list(_BUILTIN)


def builtin_names() -> list[str]:
    """Every built-in scenario: the paper's, then the other shipped files (Panda, ...)."""
    return files.builtin_names()


def get_scenario(name: str) -> Scenario:
    """The built-in scenario ``name`` (one of :func:`builtin_names`)."""
    if name in _BUILTIN:
        return _BUILTIN[name]()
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
    "resolve_scenario",
    "scenario_names",
    "static_obstacles",
]
