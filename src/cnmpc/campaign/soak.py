"""A long closed-loop run with randomly moving obstacles, watching memory and solve time.

The LWR IV follows a slow periodic trajectory (a horizontal circle, one lap per
:data:`LAP_TIME`) with obstacle points in constrained mode that random-walk around the circle.
Nothing is logged per step beyond two floats, so the process's own footprint stays flat unless
the controller leaks. Every block of steps records the resident set size (``VmRSS`` of
``/proc/self/status``, or ``ru_maxrss`` elsewhere) and the median step time; a least-squares
line through the blocks (the first, warm-up block excluded) gives the growth per hour.
"""

from __future__ import annotations

import resource
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from cnmpc import robots
from cnmpc._validate import positive, positive_int
from cnmpc.control import Controller, StepStatus
from cnmpc.ocp import ObstacleMode, Obstacles, ObstacleSettings, Problem
from cnmpc.scenarios.paper import FIXED_Q0
from cnmpc.sim.clearance import clearance
from cnmpc.tasks import Pose, Trajectory

TS = 0.1  # [s]
LAP_TIME = 20.0  # [s] per circle
RADIUS = 0.15  # [m]
N_OBSTACLES = 3
WALK_SPEED = 0.05  # [m/s] rms speed of an obstacle's random walk
QUIET = {"sb": "yes"}


@dataclass(frozen=True, eq=False)
class SoakResult:
    """Figures of a soak run.

    Attributes:
        steps: control steps run; block: steps per block.
        simulated_s, wall_s: simulated and wall time [s].
        rss_mb: resident set size after each block [MB].
        step_ms_median, step_ms_p99: per block [ms].
        step_cpu_ms: mean process CPU time per step, per block [ms] (less sensitive than
            wall time to other load on the machine).
        rss_slope_mb_per_h, step_ms_slope_per_h, step_cpu_ms_slope_per_h: least-squares
            growth over the blocks after the first, per simulated hour.
        statuses: step counts by status; collision_steps: steps inside a minimum distance;
        min_clearance_m: smallest d − d_min [m]; max_velocity_ratio: max |v|/v_max.
    """

    steps: int
    block: int
    simulated_s: float
    wall_s: float
    rss_mb: tuple[float, ...]
    step_ms_median: tuple[float, ...]
    step_ms_p99: tuple[float, ...]
    rss_slope_mb_per_h: float
    step_ms_slope_per_h: float
    step_cpu_ms: tuple[float, ...]
    step_cpu_ms_slope_per_h: float
    statuses: dict[str, int]
    collision_steps: int
    min_clearance_m: float
    max_velocity_ratio: float


def rss_mb() -> float:
    """Current resident set size of this process [MB]."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # peak, Linux: kB


def slope_per_hour(values: np.ndarray, block_s: float) -> float:
    """Least-squares slope of per-block values, per hour of simulated time (0 for < 2)."""
    if len(values) < 2:
        return 0.0
    t_h = np.arange(len(values)) * block_s / 3600.0
    return float(np.polyfit(t_h, values, 1)[0])


def soak(
    minutes: float,
    *,
    seed: int = 0,
    block: int = 600,
    on_block: Callable[[SoakResult], None] | None = None,
) -> SoakResult:
    """Run ``minutes`` of simulated time at Ts = 0.1 s.

    Args:
        minutes: simulated duration [min].
        seed: seed of the obstacles' random walk.
        block: steps per measurement block (600 = one simulated minute).
        on_block: called with the figures so far after each block (to save partial results).
    """
    steps = max(round(positive("minutes", minutes) * 60.0 / TS), 1)
    block = min(positive_int("block", block), steps)
    robot = robots.lwr4()
    centre = robot.fk(FIXED_Q0)
    start = Pose.from_matrix(centre)
    task = Trajectory.from_callable(lambda t: _circle(start, t), t_end=steps * TS + 10.0)
    pb = Problem(robot, task, Ts=TS, obstacles=ObstacleSettings(mode=ObstacleMode.CONSTRAINT))
    ctrl = Controller(pb, solver_options=QUIET)
    rng = np.random.default_rng(seed)
    home = start.p + np.array([[-0.15, 0.4, 0.0], [-0.15, -0.4, 0.0], [-0.5, 0.0, -0.2]])
    obs = home.copy()

    q = FIXED_Q0.copy()
    times = np.empty(block)
    rss, med, p99, cpu = [], [], [], []
    statuses = dict.fromkeys((s.value for s in StepStatus), 0)
    collisions, worst, vmax_ratio = 0, np.inf, 0.0
    t_wall, t_cpu = time.perf_counter(), time.process_time()

    def result(done: int) -> SoakResult:
        block_s = block * TS
        return SoakResult(
            steps=done,
            block=block,
            simulated_s=done * TS,
            wall_s=time.perf_counter() - t_wall,
            rss_mb=tuple(rss),
            step_ms_median=tuple(med),
            step_ms_p99=tuple(p99),
            rss_slope_mb_per_h=slope_per_hour(np.array(rss[1:]), block_s),
            step_ms_slope_per_h=slope_per_hour(np.array(med[1:]), block_s),
            step_cpu_ms=tuple(cpu),
            step_cpu_ms_slope_per_h=slope_per_hour(np.array(cpu[1:]), block_s),
            statuses=dict(statuses),
            collision_steps=int(collisions),
            min_clearance_m=float(worst),
            max_velocity_ratio=vmax_ratio,
        )

    for k in range(steps):
        # A random walk held near its home (Ornstein-Uhlenbeck), with its velocity.
        vel = WALK_SPEED * rng.normal(size=obs.shape) + 0.05 * (home - obs)
        cmd = ctrl.step(q, k * TS, Obstacles(obs, vel))
        statuses[cmd.status.value] += 1
        vmax_ratio = max(vmax_ratio, float(np.max(np.abs(cmd.v) / robot.v_max)))
        c = clearance(robot, q, pb.test_points, obs)
        collisions += c < 0
        worst = min(worst, c)
        times[k % block] = cmd.solve_time_ms
        q = q + TS * cmd.v
        obs = obs + TS * vel
        if (k + 1) % block == 0 or k + 1 == steps:
            n = (k % block) + 1
            rss.append(rss_mb())
            med.append(float(np.median(times[:n])))
            p99.append(float(np.percentile(times[:n], 99)))
            cpu.append((time.process_time() - t_cpu) * 1e3 / n)
            t_cpu = time.process_time()
            if on_block is not None:
                on_block(result(k + 1))

    return result(steps)


def _circle(start: Pose, t: float) -> Pose:
    """The start pose moved around a horizontal circle of RADIUS through it [m]."""
    a = 2 * np.pi * t / LAP_TIME
    return Pose(start.p + RADIUS * np.array([np.cos(a) - 1.0, np.sin(a), 0.0]), start.R)
