"""Scenario files: a robot, a task, obstacles, weights, the controller and the run in TOML.

See docs/scenario-files.md for every key. :func:`load_scenario` reads a file into a
:class:`LoadedScenario` of cnmpc objects; :func:`dump_scenario` writes one back.
"""

from cnmpc.scenarios.files.builtin import (
    builtin_description,
    builtin_dir,
    builtin_names,
    builtin_path,
)
from cnmpc.scenarios.files.dump import dump_scenario, scenario_document
from cnmpc.scenarios.files.loaded import LoadedScenario
from cnmpc.scenarios.files.read import load_scenario, loads_scenario
from cnmpc.scenarios.files.settings import ControllerSettings, RunSettings

__all__ = [
    "ControllerSettings",
    "LoadedScenario",
    "RunSettings",
    "builtin_description",
    "builtin_dir",
    "builtin_names",
    "builtin_path",
    "dump_scenario",
    "load_scenario",
    "loads_scenario",
    "scenario_document",
]
