"""The scenario and log of a saved run, for a replay."""

from __future__ import annotations

from pathlib import Path

from cnmpc.errors import InputError, ScenarioError
from cnmpc.scenarios.scenario import Scenario
from cnmpc.sim.log import RunLog


def load_run(log_path: str | Path, scenario: str | None = None) -> tuple[Scenario, RunLog]:
    """The run saved in ``log_path`` (a ``log.npz``) and its scenario, rebuilt by name or file
    from the name stored in the log, or from ``scenario`` if given (for older logs)."""
    from cnmpc.scenarios import resolve_scenario

    path = Path(log_path)
    if not path.is_file():
        raise InputError(f"log file {str(path)!r} does not exist (a log.npz from `cnmpc run`)")
    try:
        log = RunLog.load(path)
    except (OSError, ValueError, KeyError) as exc:
        raise InputError(f"{str(path)!r} is not a cnmpc run log: {exc}") from None
    ref = scenario or log.scenario
    if not ref:
        raise ScenarioError(
            f"{str(path)!r} does not name its scenario (written by an older cnmpc); "
            "give it with --scenario NAME"
        )
    return resolve_scenario(ref), log
