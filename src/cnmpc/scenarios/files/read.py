"""Reading a scenario file: TOML → checked document → cnmpc objects."""

from __future__ import annotations

import os
import tomllib
from pathlib import Path

from cnmpc.errors import ScenarioError
from cnmpc.scenarios.files.build import build_scenario
from cnmpc.scenarios.files.loaded import LoadedScenario
from cnmpc.scenarios.files.schema import Where, check_document


def load_scenario(path: str | os.PathLike[str]) -> LoadedScenario:
    """Read the scenario file ``path`` (TOML, see docs/scenario-files.md).

    Raises:
        ScenarioError: the file is missing or unreadable, not TOML, or a key is unknown, of the
            wrong type or length, or out of range; the message names the file and the key.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ScenarioError(f"{p}: no such scenario file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{p}: cannot read the scenario file: {exc}") from None
    return loads_scenario(text, source=str(p), base_dir=p.parent)


def loads_scenario(
    text: str, *, source: str = "<string>", base_dir: str | os.PathLike[str] = "."
) -> LoadedScenario:
    """Read a scenario from TOML ``text``; relative URDF paths are taken from ``base_dir``."""
    where = Where(source, text=text)
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:  # its message ends "(at line L, column C)"
        raise ScenarioError(f"{source}: malformed TOML: {exc}") from None
    return build_scenario(check_document(doc, where), where, Path(base_dir))
