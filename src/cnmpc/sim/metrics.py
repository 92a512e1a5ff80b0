"""Summary metrics of a run, as written to ``metrics.json`` (other tools read these keys)."""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from cnmpc.scenarios.scenario import Scenario
from cnmpc.servo.differences import stream_derivatives
from cnmpc.sim.log import RunLog
from cnmpc.tasks import Path, PoseTarget
from cnmpc.tasks.pose_error import orientation_error_angle


def _f(x: float) -> float:
    return float(x)


#: The servo stream's acceleration and jerk count as beyond a limit only by more than this
#: fraction of it: ruckig's samples and their finite differences carry rounding of ~1e-12.
STREAM_TOL = 1e-9


class StreamLimits(NamedTuple):
    """How close the servo stream came to its acceleration and jerk limits.

    Attributes:
        acceleration, jerk: largest excess over the limit [rad/s², rad/s³ or m/s², m/s³]
            (0.0 within the limit, to a relative ``STREAM_TOL``).
        acceleration_ratio, jerk_ratio: largest ``|a|/a_max`` and ``|j|/j_max`` over joints
            and time.
    """

    acceleration: float
    jerk: float
    acceleration_ratio: float
    jerk_ratio: float


def stream_limits(log: RunLog) -> StreamLimits | None:
    """The stream's finite-difference acceleration and jerk against its limits; None for a
    run without a stream."""
    if not log.has_stream:
        return None
    d = stream_derivatives(log.t_servo, log.v_servo)

    def excess(x: np.ndarray, limit: np.ndarray) -> float:
        over = np.abs(x) - limit
        return _f(np.where(over > STREAM_TOL * limit, over, 0.0).max(initial=0.0))

    return StreamLimits(
        excess(d.acceleration, log.a_max),
        excess(d.jerk, log.j_max),
        _f((np.abs(d.acceleration) / log.a_max).max()),
        _f((np.abs(d.jerk) / log.j_max).max()),
    )


#: [rad or m] a joint that the clamp brings exactly onto its limit ends there to rounding
#: (~1e-16); only more than this counts as beyond the limit.
POSITION_TOL = 1e-12


def limit_violation(log: RunLog, scenario: Scenario) -> dict[str, float | None]:
    """Largest amount beyond a position, velocity, acceleration or jerk limit over the run
    (0.0 when none; acceleration and jerk of the servo stream, None without one)."""
    robot = scenario.problem.robot
    with np.errstate(invalid="ignore"):
        pos = np.maximum(
            np.nan_to_num(robot.q_min - log.q, nan=0.0, neginf=0.0),
            np.nan_to_num(log.q - robot.q_max, nan=0.0, neginf=0.0),
        )
    vel = np.abs(log.v) - robot.v_max
    stream = stream_limits(log)
    excess = pos.max(initial=0.0)
    return {
        "position": _f(excess if excess > POSITION_TOL else 0.0),
        "velocity": _f(max(vel.max(initial=0.0), 0.0)),
        "acceleration": None if stream is None else stream.acceleration,
        "jerk": None if stream is None else stream.jerk,
    }


#: A step counts as a collision when its clearance d − d_min is below −COLLISION_TOL [m]: an
#: active constraint (37) is met to IPOPT's tolerance (≈1e-8 m² on d² − d_min², i.e. a few
#: 1e-8 m), which is no collision the controller could have avoided. min_clearance_m keeps
#: the raw value.
COLLISION_TOL = 1e-6

#: A run that ends at rest (every |v| below this fraction of its limit over the last second)
#: short of its target, with no obstacle within NEAR_OBSTACLE of a minimum distance, has
#: tracked "as close as it can": the target is reported unreachable.
REST_FRACTION = 0.01
NEAR_OBSTACLE = 0.05  # [m]


def target_unreachable(log: RunLog, scenario: Scenario, reached: bool) -> bool:
    """True when the run stopped short of the target at rest and not held back by an obstacle:
    out of the workspace, beyond the joint limits, or a local minimum of the pose error."""
    if reached:
        return False
    robot = scenario.problem.robot
    last = log.t - log.t[-1] >= -1.0 + 1e-9
    at_rest = bool(np.all(np.abs(log.v[last]) <= REST_FRACTION * robot.v_max))
    near = np.isfinite(log.clearance[last]) & (log.clearance[last] < NEAR_OBSTACLE)
    task = scenario.problem.task
    finished = isinstance(task, PoseTarget | Path) or log.t[-1] >= task.t_end
    return at_rest and finished and not bool(near.any())


class EndState(NamedTuple):
    """The run's end, one sample after the log's last row: time [s], path parameter θ
    (NaN for other tasks), position [m] and orientation [rad] error to the reference then."""

    t: float
    theta: float
    position_error: float
    orientation_error: float


def end_state(log: RunLog, scenario: Scenario) -> EndState:
    """Where the run ended: after the last command, at ``t[-1] + Ts`` (the log's rows hold the
    state before each command). A log without ``q_end`` (older files) ends at its last row."""
    pb = scenario.problem
    if log.q_end is None:
        pos = float(np.linalg.norm(log.ee_p[-1] - log.ref_p[-1]))
        ori = float(orientation_error_angle(log.ee_R[-1], log.ref_R[-1]))
        return EndState(float(log.t[-1]), float(log.theta[-1]), pos, ori)
    t = float(log.t[-1] + pb.Ts)
    theta = float(log.theta[-1] + pb.Ts * log.v_theta[-1])
    task = pb.task
    ref = task.pose(theta) if isinstance(task, Path) else task.reference(t)
    T = pb.robot.fk(log.q_end)
    pos = float(np.linalg.norm(T[:3, 3] - ref.p))
    return EndState(t, theta, pos, float(orientation_error_angle(T[:3, :3], ref.R)))


def compute_metrics(log: RunLog, scenario: Scenario, solver: str) -> dict[str, Any]:
    """The metrics.json dictionary of a run. ``final`` errors are at the end of the run (after
    the last command, :func:`end_state`); ``max`` over the logged steps."""
    pb = scenario.problem
    pos_err = np.linalg.norm(log.ee_p - log.ref_p, axis=1)
    ori_err = np.array(
        [orientation_error_angle(R, Rd) for R, Rd in zip(log.ee_R, log.ref_R, strict=True)]
    )
    after = log.t - log.t[0] >= 1.0 - 1e-9
    ms = log.solve_ms
    task = pb.task
    end = end_state(log, scenario)
    final_pos, final_ori = end.position_error, end.orientation_error
    reached_pose = final_pos <= scenario.position_tol and final_ori <= scenario.orientation_tol
    if isinstance(task, PoseTarget):
        reached = reached_pose
    elif isinstance(task, Path):
        reached = reached_pose and end.theta >= task.theta_max * 0.999
    else:
        reached = reached_pose and end.t >= task.t_end - 1e-9  # t[-1] + Ts rounds either way
    cl = log.clearance
    scl = log.self_clearance
    has_self = np.isfinite(scl).any()
    has_obs = (
        (scenario.obstacles is not None or len(pb.scene) > 0)
        and pb.obstacles.mode.value != "none"
        and np.isfinite(cl).any()
    )
    stream = stream_limits(log)
    metrics: dict[str, Any] = {
        "scenario": scenario.name,
        "robot": pb.robot.name,
        "n_joints": pb.robot.n_joints,
        "solver": solver,
        "Ts": pb.Ts,
        "horizon": pb.horizon,
        "steps": len(log.t),
        "solve_time_ms": {
            "median": _f(np.median(ms)),
            "p95": _f(np.percentile(ms, 95)),
            "p99": _f(np.percentile(ms, 99)),
            "max": _f(ms.max()),
            "first": _f(ms[0]),
        },
        "position_error_m": {
            "max": _f(pos_err.max()),
            "max_after_1s": _f(pos_err[after].max()) if after.any() else None,
            "final": final_pos,
        },
        "orientation_error_rad": {"max": _f(ori_err.max()), "final": final_ori},
        "limit_violation": limit_violation(log, scenario),
        "max_acceleration_ratio": None if stream is None else stream.acceleration_ratio,
        "max_jerk_ratio": None if stream is None else stream.jerk_ratio,
        "reached": bool(reached),
        "solver_failures": int(np.sum(~np.isin(log.status, ("solved", "guarded")))),
        "guarded_steps": int(np.sum(log.status == "guarded")),
        "fallback_steps": int(np.sum(log.status == "fallback")),
        "stopping_steps": int(np.sum(log.status == "stopping")),
        "target_unreachable": target_unreachable(log, scenario, bool(reached)),
        "min_clearance_m": _f(cl.min()) if has_obs else None,
        "collision_steps": int(np.sum(cl < -COLLISION_TOL)) if has_obs else None,
        "min_self_clearance_m": _f(scl.min()) if has_self else None,
        "self_collision_steps": int(np.sum(scl < -COLLISION_TOL)) if has_self else None,
        "path_progress": None,
    }
    if isinstance(task, Path):
        metrics["path_progress"] = _f(
            (end.theta - task.theta_min) / (task.theta_max - task.theta_min)
        )
        dist = np.array([task.distance_to(p) for p in log.ee_p])
        metrics["path_distance_m"] = {"max": _f(dist.max()), "mean": _f(dist.mean())}
    return metrics
