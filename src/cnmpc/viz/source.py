"""The scenario and log of a saved run, for a replay."""

from __future__ import annotations

from pathlib import Path

from cnmpc.errors import InputError, ScenarioError
from cnmpc.scenarios.scenario import Scenario
from cnmpc.sim.log import RunLog


def load_run(log_path: str | Path, scenario: str | None = None) -> tuple[Scenario, RunLog]:
    """The run saved in ``log_path`` (a ``log.npz``) and its scenario, rebuilt from what the log
    stores (a built-in name or a scenario file's absolute path), or from ``scenario`` (a name
    or a ``.toml`` path) if given: for older logs, or a file that has moved."""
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
    # A log stores a built-in name or the absolute path of the scenario file that was run.
    if ref.endswith(".toml") and not Path(ref).is_file():
        given = "was given" if scenario else f"was run from, as stored in {str(path)!r},"
        raise ScenarioError(
            f"the scenario file {ref!r} that the run {given} no longer exists; "
            "give the scenario with --scenario NAME|FILE.toml"
        )
    return resolve_scenario(ref), log
