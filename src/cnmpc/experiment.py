"""Running a scenario end to end: build, simulate, measure, write outputs."""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cnmpc._validate import positive_int
from cnmpc.control import Command, Controller
from cnmpc.scenarios.scenario import Scenario
from cnmpc.sim import RunLog, simulate
from cnmpc.sim.metrics import compute_metrics

QUIET = {"ipopt": {"sb": "yes"}}  # no IPOPT banner in the CLI's output


@dataclass(frozen=True, eq=False)
class RunResult:
    """A finished run: its log, its metrics and the controller's build time [s]."""

    scenario: Scenario
    log: RunLog
    metrics: dict[str, Any]


def run_scenario(
    scenario: Scenario,
    solver: str | None = None,
    steps: int | None = None,
    solver_options: Mapping[str, Any] | None = None,
    on_step: Callable[[int, Command], None] | None = None,
) -> RunResult:
    """Simulate ``scenario`` in closed loop with the kinematic plant."""
    name = solver or scenario.solver
    opts = {**QUIET.get(name, {}), **(solver_options or {})}
    n_steps = scenario.steps if steps is None else positive_int("steps", steps)
    controller = Controller(scenario.problem, solver=name, solver_options=opts)
    log = simulate(controller, scenario.q0, n_steps, obstacles=scenario.obstacles, on_step=on_step)
    return RunResult(scenario, log, compute_metrics(log, scenario, name))


def write_outputs(result: RunResult, out: Path) -> list[Path]:
    """Write ``metrics.json``, ``log.npz`` and the run's plots to ``out``."""
    from cnmpc.plots import plot_run

    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(result.metrics, indent=2) + "\n")
    result.log.save(out / "log.npz")
    return [out / "metrics.json", out / "log.npz", *plot_run(result.log, result.scenario, out)]
