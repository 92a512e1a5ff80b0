"""The scenario files shipped with cnmpc in ``cnmpc/scenarios/builtin``."""

from __future__ import annotations

import tomllib
from importlib.resources import files
from pathlib import Path

from cnmpc.errors import ScenarioError

#: The paper's experiments, in its order.
PAPER = (
    "fixed-pose",
    "fixed-pose-obstacles",
    "mobile-trajectory",
    "mobile-trajectory-cost",
    "mobile-trajectory-constrained",
    "mobile-path",
    "mobile-path-cost",
    "mobile-path-constrained",
)


def builtin_dir() -> Path:
    """The folder of the shipped scenario files."""
    return Path(str(files("cnmpc.scenarios") / "builtin"))


def builtin_names() -> list[str]:
    """Every shipped scenario: the paper's in its order, then the others by name."""
    shipped = sorted(p.stem for p in builtin_dir().glob("*.toml"))
    return [n for n in PAPER if n in shipped] + [n for n in shipped if n not in PAPER]


def builtin_path(name: str) -> Path:
    """The file of the shipped scenario ``name``."""
    path = builtin_dir() / f"{name}.toml"
    if not isinstance(name, str) or "/" in name or not path.is_file():
        raise ScenarioError(
            f"unknown scenario {name!r}; built-in scenarios: {', '.join(builtin_names())}"
        )
    return path


def builtin_description(name: str) -> str:
    """The ``description`` of a shipped scenario, without building its robot."""
    return str(tomllib.loads(builtin_path(name).read_text(encoding="utf-8")).get("description", ""))
