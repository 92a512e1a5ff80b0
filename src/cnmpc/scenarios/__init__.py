"""Built-in scenarios, by name."""

from __future__ import annotations

from collections.abc import Callable

from cnmpc.errors import ScenarioError
from cnmpc.scenarios import paper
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


def get_scenario(name: str) -> Scenario:
    """The built-in scenario ``name``."""
    if name not in _BUILTIN:
        raise ScenarioError(f"unknown scenario {name!r}; built-in scenarios: {', '.join(_BUILTIN)}")
    return _BUILTIN[name]()


__all__ = ["Scenario", "get_scenario", "scenario_names", "static_obstacles"]
