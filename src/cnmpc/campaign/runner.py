"""Running campaign scenes: one scene per call, in worker processes or on a Ray cluster.

Each scene either completes its task or says why not:

* ``unreachable``: the same task without obstacles (a free-space reference run) does not
  complete either — the target lies outside the workspace or the joint limits, or the
  controller ends in a local minimum of the pose error;
* ``blocked``: the free-space run completes, so the obstacles held the robot back.

A scene that raises (which the controller must never do) is reported with ``error`` set; the
campaign goes on.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass

import numpy as np

from cnmpc.campaign.scenes import SceneSpec, build_scenario, draw_scene, scene_solver
from cnmpc.control import Controller
from cnmpc.errors import CnmpcError
from cnmpc.sim import simulate
from cnmpc.sim.metrics import compute_metrics

QUIET = {"sb": "yes"}  # no IPOPT banner from the workers


@dataclass(frozen=True, eq=False)
class SceneResult:
    """The outcome of one scene.

    Attributes:
        index, robot, task, mode, far, n_obstacles: what was drawn (see :class:`SceneSpec`).
        steps: control steps run.
        completed: the task was completed within tolerance.
        reason: ``""`` when completed, else ``"unreachable"`` or ``"blocked"``.
        collision_steps: steps whose measured state is inside a minimum distance.
        min_clearance_m: smallest ``d − d_min`` over the run [m] (``None``: no obstacles).
        solver_failures, fallback_steps, stopping_steps, guarded_steps: step counts by status
            (guarded: scaled down by the clearance guard).
        final_position_error_m, final_orientation_error_rad: at the end of the run.
        position_violation, velocity_violation: largest excess over a limit [rad, m, rad/s].
        solve_ms: wall time of every control step [ms].
        wall_s: wall time of the scene, free-space run included [s].
        error: the message of an exception that escaped, else ``""``.
        self_collision_steps: steps with a sphere pair of the robot's collision model inside
            its ``r_a + r_b + self_margin`` (0 without a model).
        min_self_clearance_m: smallest ``‖c_a − c_b‖ − R_ab`` over the run [m] (``None``:
            no collision model).
        n_primitives: the scene's primitives (Panda scenes: a box or a wall).
        near: the target was drawn near the robot's own body (Panda scenes).
        solver: the backend that ran the scene.
    """

    index: int
    robot: str
    task: str
    mode: str
    far: bool
    n_obstacles: int
    steps: int
    completed: bool
    reason: str
    collision_steps: int
    min_clearance_m: float | None
    solver_failures: int
    fallback_steps: int
    stopping_steps: int
    guarded_steps: int
    final_position_error_m: float
    final_orientation_error_rad: float
    position_violation: float
    velocity_violation: float
    solve_ms: tuple[float, ...]
    wall_s: float
    error: str = ""
    self_collision_steps: int = 0
    min_self_clearance_m: float | None = None
    n_primitives: int = 0
    near: bool = False
    solver: str = "ipopt"


def _run(spec: SceneSpec, mode: str | None = None) -> dict:
    scenario = build_scenario(spec, mode)
    solver = scene_solver(spec)
    options = QUIET if solver == "ipopt" else None
    controller = Controller(scenario.problem, solver=solver, solver_options=options)
    log = simulate(controller, scenario.q0, scenario.steps, obstacles=scenario.obstacles)
    return compute_metrics(log, scenario, solver) | {"_solve_ms": log.solve_ms}


def run_scene(seed: int, index: int, family: str = "lwr4") -> SceneResult:
    """Draw and run scene ``index`` of campaign ``seed`` in ``family`` (a top-level function:
    picklable)."""
    t0 = time.perf_counter()
    spec = draw_scene(seed, index, family)
    try:
        m = _run(spec)
        reason = ""
        if not m["reached"]:
            reason = "blocked" if _run(spec, "none")["reached"] else "unreachable"
    except (CnmpcError, RuntimeError, ArithmeticError, ValueError) as exc:
        return _failed(spec, f"{type(exc).__name__}: {exc}", time.perf_counter() - t0)
    return SceneResult(
        index=index,
        robot=spec.robot,
        task=spec.task,
        mode=spec.mode,
        far=spec.far,
        n_obstacles=len(spec.obstacles),
        steps=m["steps"],
        completed=bool(m["reached"]),
        reason=reason,
        collision_steps=int(m["collision_steps"] or 0),
        min_clearance_m=m["min_clearance_m"],
        solver_failures=m["solver_failures"],
        fallback_steps=m["fallback_steps"],
        stopping_steps=m["stopping_steps"],
        guarded_steps=m["guarded_steps"],
        final_position_error_m=m["position_error_m"]["final"],
        final_orientation_error_rad=m["orientation_error_rad"]["final"],
        position_violation=m["limit_violation"]["position"],
        velocity_violation=m["limit_violation"]["velocity"],
        solve_ms=tuple(float(x) for x in m["_solve_ms"]),
        wall_s=time.perf_counter() - t0,
        self_collision_steps=int(m["self_collision_steps"] or 0),
        min_self_clearance_m=m["min_self_clearance_m"],
        n_primitives=len(spec.primitives),
        near=spec.near,
        solver=scene_solver(spec),
    )


def _failed(spec: SceneSpec, error: str, wall_s: float) -> SceneResult:
    nan = float("nan")
    return SceneResult(
        spec.index, spec.robot, spec.task, spec.mode, spec.far, len(spec.obstacles), 0,
        False, "error", 0, None, 0, 0, 0, 0, nan, nan, nan, nan, (), wall_s, error,
        n_primitives=len(spec.primitives), near=spec.near, solver=scene_solver(spec),
    )  # fmt: skip


def run_local(
    seed: int,
    indices: Iterable[int],
    jobs: int = 1,
    deadline: float | None = None,
    family: str = "lwr4",
) -> Iterator[SceneResult]:
    """Run scenes of ``family`` in ``jobs`` worker processes (in this process when
    ``jobs == 1``), yielding results as they finish. After ``deadline`` (a
    ``time.monotonic()`` value) no new scene starts; the ones running finish."""
    indices = list(indices)

    def late() -> bool:
        return deadline is not None and time.monotonic() > deadline

    if jobs == 1:
        for i in indices:
            if late():
                return
            yield run_scene(seed, i, family)
        return
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        futures = [pool.submit(run_scene, seed, i, family) for i in indices]
        for fut in as_completed(futures):
            if late():
                for f in futures:
                    f.cancel()
            if not fut.cancelled():
                yield fut.result()


def run_ray(
    seed: int, indices: Iterable[int], address: str, family: str = "lwr4"
) -> Iterator[SceneResult]:
    """Run scenes of ``family`` as Ray tasks on the cluster at ``address`` (``"local"``: start a local Ray
    instance on this machine), yielding results as they finish."""
    ray = _import_ray()
    if not ray.is_initialized():
        ray.init(
            address=None if address == "local" else address,
            include_dashboard=False,
            log_to_driver=False,
        )
    remote: Callable = ray.remote(run_scene)
    pending = [remote.remote(seed, i, family) for i in indices]
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        yield ray.get(done[0])


def _import_ray():
    try:
        import ray
    except ImportError:
        raise CnmpcError(
            "--ray needs the optional dependency ray: pip install 'cnmpc[ray]'"
        ) from None
    return ray


def solve_times(results: Iterable[SceneResult]) -> np.ndarray:
    """Every control step's wall time [ms] over the results."""
    parts = [np.asarray(r.solve_ms) for r in results if r.solve_ms]
    return np.concatenate(parts) if parts else np.zeros(0)
