"""Running a scenario end to end: build, simulate, measure, write outputs."""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cnmpc._validate import positive_int
from cnmpc.control import Command, Controller
from cnmpc.control.budget import as_budget
from cnmpc.scenarios.scenario import Scenario
from cnmpc.sim import Plant, RunLog, plants, simulate
from cnmpc.sim.metrics import compute_metrics
from cnmpc.sim.plants import PlantSpec, make_plant, plant_label
from cnmpc.sim.realtime import DelayCompensatedController

QUIET = {"ipopt": {"sb": "yes"}}  # no IPOPT banner in the CLI's output


@dataclass(frozen=True, eq=False)
class RunResult:
    """A finished run: its log, its metrics, the controller and its build time [s]
    (``Controller(...)``: transcription and solver build)."""

    scenario: Scenario
    log: RunLog
    metrics: dict[str, Any]
    controller: Controller | None = None
    build_time_s: float = 0.0


def run_scenario(
    scenario: Scenario,
    solver: str | None = None,
    steps: int | None = None,
    solver_options: Mapping[str, Any] | None = None,
    on_step: Callable[[int, Command], None] | None = None,
    plant: Plant | PlantSpec | str | None = None,
    compensate_delay: int = 0,
    source: str | None = None,
    servo_rate: float | None = None,
    max_solve_time: float | None = None,
    tracking_margin: float | None = None,
) -> RunResult:
    """Simulate ``scenario`` in closed loop.

    ``plant``: a :class:`Plant`, a plant name (``"kinematic"``, ``"mujoco"``) or a
    :class:`PlantSpec` (with noise and delay); the kinematic plant by default.
    ``compensate_delay``: plan for commands that act this many samples late
    (:class:`~cnmpc.sim.realtime.DelayCompensatedController`); 0: plain controller.
    ``source``: where the scenario came from, stored in the log for ``cnmpc replay`` (the
    absolute path of a scenario file); default ``scenario.name`` (a built-in).
    ``servo_rate``: rate of the jerk-limited stream that carries each command to the plant
    [Hz] (:func:`~cnmpc.sim.runner.simulate`); the scenario's by default.
    ``max_solve_time``: time budget per step [ms] (a later solution is discarded for the
    previous plan, as on a real robot); the scenario's by default (none unless its file sets
    ``[controller] max_solve_time``); ``math.inf``: none (:mod:`cnmpc.control.budget`).
    ``tracking_margin``: the room the controller keeps for the plant's tracking [m]
    (``Controller(tracking_margin=…)``); by default the scenario's (a file's ``[controller]
    tracking_margin``), else the plant's own (:func:`cnmpc.sim.plants.tracking_margin`: 1 mm
    for MuJoCo, 0 for the kinematic plant).
    """
    name = solver or scenario.solver
    # The scenario's own options are for its own solver only.
    own = scenario.solver_options if name == scenario.solver else {}
    opts = {**QUIET.get(name, {}), **own, **(solver_options or {})}
    rate = scenario.servo_rate if servo_rate is None else servo_rate
    budget = as_budget(
        "max_solve_time", scenario.max_solve_time if max_solve_time is None else max_solve_time
    )
    n_steps = scenario.steps if steps is None else positive_int("steps", steps)
    spec = plant if isinstance(plant, PlantSpec | str) else None
    driven = make_plant(spec, scenario.problem.robot) if spec is not None else plant
    margin = scenario.tracking_margin if tracking_margin is None else tracking_margin
    if margin is None:
        margin = plants.tracking_margin(driven)
    t_build = time.perf_counter()
    if compensate_delay:
        controller: Controller = DelayCompensatedController(
            scenario.problem,
            solver=name,
            solver_options=opts,
            delay=compensate_delay,
            servo_rate=rate,
            max_solve_time=budget,
            tracking_margin=margin,
        )
    else:
        controller = Controller(
            scenario.problem,
            solver=name,
            solver_options=opts,
            max_solve_time=budget,
            tracking_margin=margin,
        )
    build_time_s = time.perf_counter() - t_build
    log = simulate(
        controller,
        scenario.q0,
        n_steps,
        plant=driven,
        obstacles=scenario.obstacles,
        on_step=on_step,
        scenario=source or scenario.name,
        servo_rate=rate,
    )
    metrics = compute_metrics(log, scenario, name)
    metrics["plant"] = plant_label(plant)
    metrics["delay_compensation"] = compensate_delay
    metrics["tracking_margin_m"] = controller.tracking_margin  # the room planned for the plant
    metrics["servo_rate_hz"] = float(rate) if log.has_stream else None
    return RunResult(scenario, log, metrics, controller, build_time_s)


def write_outputs(result: RunResult, out: Path) -> list[Path]:
    """Write ``metrics.json``, ``log.npz`` and the run's plots to ``out``."""
    from cnmpc.plots import plot_run

    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(result.metrics, indent=2) + "\n")
    result.log.save(out / "log.npz")
    return [out / "metrics.json", out / "log.npz", *plot_run(result.log, result.scenario, out)]
