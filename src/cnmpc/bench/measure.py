"""One benchmark run: a scenario closed loop with one backend → a frozen :class:`BenchRow`."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from cnmpc.bench.cases import BenchCase
from cnmpc.control import Command
from cnmpc.errors import CnmpcError
from cnmpc.experiment import run_scenario


@dataclass(frozen=True)
class BenchRow:
    """The measured figures of one case. Times per step are of ``Controller.step`` (whole
    step: parameters, warm start, solve) and leave out the first (cold) step, reported apart.

    Attributes:
        group: ``"scenarios"``, ``"horizon"`` or ``"obstacles"``.
        scenario, solver: what was run.
        horizon: prediction steps Np.
        obstacle_points: obstacle points at t = 0 (the scenario's plus any cloud).
        steps: control steps run.
        solve_ms_*: median, p95, p99 and max over steps 2.. [ms]; ``first``: step 1 [ms].
        feedback_ms_*: the same for ``Command.feedback_time_ms`` (measurement → command) when
            the backend reports it, else ``None``.
        ratio_to_ipopt: ``solve_ms_median`` over ipopt's for the same case, same run.
        python_ms_median: median of the step less its time in compiled code: the backend's
            linearisations and QPs (``Command.compiled_time_ms``) and the small kernels
            around them (``Command.kernel_time_ms``: the bounds, the clamp, the guard's
            chain, …). What the step spends in Python, when the backend reports its compiled
            time, else ``None``. (Until 2026-12-25 the kernels counted as Python here.)
        kernel_ms_median: median of ``Command.kernel_time_ms``, under the same condition.
        iterations_median, iterations_max: solver iterations per step (steps 2..).
        build_s: ``Controller(...)`` wall time [s] (transcription, solver build, compiling).
        backend_build_s, load_s: the backend's own ``build_time_s`` / ``load_time_s`` [s]
            (code generation and compiling / loading a cached library), 0.0 if not reported.
        position_error_max_m: largest tool position error after the first second [m] (the
            whole run if shorter).
        position_error_final_m: at the last step [m].
        path_distance_max_m: largest distance of the tool from the path [m] (path tasks).
        min_clearance_m: smallest ``d − d_min`` over the run [m] (with obstacles).
        collision_steps: steps with a test point inside its minimum distance (with obstacles).
        reached: the run met its scenario's success test.
        solver_failures: steps whose command did not come from a converged solve.
        error: why the case could not run (then the figures are ``None``).
    """

    group: str
    scenario: str
    solver: str
    horizon: int
    obstacle_points: int
    steps: int = 0
    solve_ms_median: float | None = None
    solve_ms_p95: float | None = None
    solve_ms_p99: float | None = None
    solve_ms_max: float | None = None
    solve_ms_first: float | None = None
    ratio_to_ipopt: float | None = None
    feedback_ms_median: float | None = None
    feedback_ms_p95: float | None = None
    feedback_ms_p99: float | None = None
    feedback_ms_max: float | None = None
    python_ms_median: float | None = None
    kernel_ms_median: float | None = None
    iterations_median: float | None = None
    iterations_max: int | None = None
    build_s: float | None = None
    backend_build_s: float | None = None
    load_s: float | None = None
    position_error_max_m: float | None = None
    position_error_final_m: float | None = None
    path_distance_max_m: float | None = None
    min_clearance_m: float | None = None
    collision_steps: int | None = None
    reached: bool | None = None
    solver_failures: int | None = None
    error: str | None = None

    @property
    def key(self) -> tuple[str, str, int, int]:
        """What identifies the case apart from the solver (for ratios to ipopt)."""
        return (self.group, self.scenario, self.horizon, self.obstacle_points)


def percentiles(values: np.ndarray) -> tuple[float, float, float, float]:
    """Median, p95, p99 and max of ``values`` (linear interpolation between samples)."""
    med, p95, p99 = np.percentile(values, [50, 95, 99])
    return float(med), float(p95), float(p99), float(np.max(values))


def _after_first(values: np.ndarray) -> np.ndarray:
    """Steps 2.. (the first is cold); the first alone when there is nothing else."""
    return values[1:] if len(values) > 1 else values


def measure(case: BenchCase, on_step: Callable[[int, Command], None] | None = None) -> BenchRow:
    """Run ``case`` once and summarise it. An error of the backend (missing dependency, CasADi
    failure) becomes the row's ``error`` instead of ending the benchmark."""
    head = {
        "group": case.group,
        "scenario": case.scenario.name,
        "solver": case.solver,
        "horizon": case.scenario.problem.horizon,
        "obstacle_points": case.obstacle_points,
    }
    feedback: list[float] = []
    rest: list[float] = []  # the step less its compiled code [ms]: its Python
    kernel: list[float] = []  # its small compiled kernels [ms]

    def step(k: int, cmd: Command) -> None:
        fb = getattr(cmd, "feedback_time_ms", None)
        if fb is not None:
            feedback.append(float(fb))
        compiled = getattr(cmd, "compiled_time_ms", None)
        if compiled is not None:
            kernel.append(float(cmd.kernel_time_ms))
            rest.append(float(cmd.solve_time_ms - compiled - cmd.kernel_time_ms))
        if on_step is not None:
            on_step(k, cmd)

    try:
        result = run_scenario(case.scenario, case.solver, case.steps, on_step=step)
    except (CnmpcError, RuntimeError) as exc:
        return BenchRow(**head, error=f"{type(exc).__name__}: {exc}".splitlines()[0][:200])
    log, m = result.log, result.metrics
    backend = result.controller.backend if result.controller is not None else None
    ms = _after_first(log.solve_ms)
    it = _after_first(log.iterations)
    med, p95, p99, mx = percentiles(ms)
    fb = dict.fromkeys(("feedback_ms_median", "feedback_ms_p95", "feedback_ms_p99"))
    fb["feedback_ms_max"] = None
    if len(feedback) == len(log.solve_ms):
        fb = dict(
            zip(
                ("feedback_ms_median", "feedback_ms_p95", "feedback_ms_p99", "feedback_ms_max"),
                percentiles(_after_first(np.array(feedback))),
                strict=True,
            )
        )
    python_ms = kernel_ms = None
    if len(rest) == len(log.solve_ms):
        python_ms = float(np.median(_after_first(np.array(rest))))
        kernel_ms = float(np.median(_after_first(np.array(kernel))))
    pe = m["position_error_m"]
    path = m.get("path_distance_m")
    return BenchRow(
        **head,
        steps=len(log.t),
        solve_ms_median=med,
        solve_ms_p95=p95,
        solve_ms_p99=p99,
        solve_ms_max=mx,
        solve_ms_first=float(log.solve_ms[0]),
        **fb,
        python_ms_median=python_ms,
        kernel_ms_median=kernel_ms,
        iterations_median=float(np.median(it)),
        iterations_max=int(np.max(it)),
        build_s=result.build_time_s,
        backend_build_s=float(getattr(backend, "build_time_s", 0.0)),
        load_s=float(getattr(backend, "load_time_s", 0.0)),
        position_error_max_m=pe["max_after_1s"] if pe["max_after_1s"] is not None else pe["max"],
        position_error_final_m=pe["final"],
        path_distance_max_m=path["max"] if path else None,
        min_clearance_m=m["min_clearance_m"],
        collision_steps=m["collision_steps"],
        reached=m["reached"],
        solver_failures=m["solver_failures"],
    )
