"""The paper's experiments (Section VI) as scenarios. Each function documents its choices."""

from __future__ import annotations

import numpy as np

from cnmpc import robots
from cnmpc.ocp import ObstacleMode, ObstacleSettings, Problem, Weights
from cnmpc.scenarios.scenario import Scenario, static_obstacles
from cnmpc.tasks import Path, Pose, PoseTarget, Trajectory

TS, NP = 0.1, 10  # 0.1 s sample time, 10 steps: the paper's 1 s horizon

#: VI-A start: elbow bent, tool pointing down and forward.
FIXED_Q0 = np.deg2rad([0.0, 30.0, 0.0, -60.0, 0.0, 60.0, 0.0])
#: VI-B/C start: arm reaching 1 m ahead of the platform centre, tool pointing down.
MOBILE_Q0 = np.concatenate([[0.0, 0.0, 0.0], np.deg2rad([0.0, -50.0, 0.0, 70.0, 0.0, -60.0, 0.0])])

#: VI-B weights (paper): Qv 1, Qq 0.01 (arm) / 0 (platform), Qe 100, Rq 0, Re 1000.
MOBILE_WEIGHTS = Weights(Qv=1.0, Qq=np.r_[0.0, 0.0, 0.0, np.full(7, 0.01)], Qe=100.0, Rq=0.0, Re=1000.0)

#: VI-B/C obstacles: six points beside and below the trajectory where it dips, y ∈ [2.5, 3.2].
MOBILE_OBSTACLES = np.array(
    [
        [1.00, 2.55, 0.35],
        [1.00, 2.85, 0.35],
        [1.00, 3.15, 0.35],
        [0.35, 2.70, 1.05],
        [0.35, 3.00, 1.05],
        [1.45, 2.85, 0.75],
    ]
)


def fixed_target() -> Pose:
    """A reachable pose 0.58 m from the start's tool, turned by about 70°."""
    start = robots.lwr4().fk(FIXED_Q0)
    return Pose.from_rpy(start[:3, 3] + np.array([0.3, 0.4, -0.3]), [0.5, 0.3, 1.0])


def fixed_pose() -> Scenario:
    """VI-A without obstacles: the LWR IV moves to a reference pose (Fig. 1 a→b).

    Weights: Qv 1, Qq 0.01, Qe 100, Rq 0, Re 1000, as in VI-B (VI-A gives none).
    """
    pb = Problem(robots.lwr4(), PoseTarget(fixed_target()), Ts=TS, horizon=NP, weights=Weights())
    return Scenario(
        "fixed-pose",
        "VI-A: 7-DoF LWR IV to a reference pose, no obstacles",
        pb,
        FIXED_Q0,
        duration=10.0,
        paper="reaches the pose; max compute < 70 ms per step (2.8 GHz i7, one thread)",
    )


def fixed_pose_obstacles(mode: ObstacleMode = ObstacleMode.COST) -> Scenario:
    """VI-A with two obstacle points beside the no-obstacle motion (Fig. 1 c)."""
    base = fixed_pose()
    pts = fixed_obstacles()
    pb = Problem(
        base.problem.robot,
        base.problem.task,
        Ts=TS,
        horizon=NP,
        weights=base.problem.weights,
        obstacles=ObstacleSettings(mode=mode),
    )
    return Scenario(
        "fixed-pose-obstacles",
        "VI-A: LWR IV to the same pose around two obstacle points (cost)",
        pb,
        FIXED_Q0,
        duration=10.0,
        obstacles=static_obstacles(pts),
        position_tol=1e-2,
        orientation_tol=5e-2,
        paper="reaches the pose, farther from the obstacles; max compute < 70 ms per step",
    )


def fixed_obstacles() -> np.ndarray:
    """Two points near the elbow's and forearm's no-obstacle path (see tests)."""
    return np.array([[-0.35, 0.25, 0.85], [-0.05, 0.45, 0.75]])


def mobile_pose_at(y: float) -> Pose:
    """The VI-B/C geometry: ``y`` [m] ahead of the start along the world y axis,
    z = z_0 + 0.4 sin(π y / 2) (between about 0.6 and 1.4 m), the tool pointing down as at
    the start."""
    start = robots.mobile_lwr4().fk(MOBILE_Q0)
    return Pose(start[:3, 3] + np.array([0.0, y, 0.4 * np.sin(np.pi * y / 2)]), start[:3, :3])


def mobile_reference(t: float) -> Pose:
    """VI-B: 4 m along y in 30 s with a quintic time law, at rest at both ends."""
    tau = np.clip(t / 30.0, 0.0, 1.0)
    return mobile_pose_at(4.0 * (10 * tau**3 - 15 * tau**4 + 6 * tau**5))


def mobile_trajectory_task() -> Trajectory:
    """The VI-B trajectory as time-stamped poses every 0.5 s, interpolated C²."""
    times = np.arange(0.0, 30.0 + 1e-9, 0.5)
    return Trajectory.from_poses(times, [mobile_reference(t) for t in times])


def _mobile(name: str, desc: str, mode: ObstacleMode, paper: str) -> Scenario:
    obstacles = ObstacleSettings(mode=mode)
    pb = Problem(robots.mobile_lwr4(), mobile_trajectory_task(), Ts=TS, horizon=NP, weights=MOBILE_WEIGHTS, obstacles=obstacles)
    return Scenario(
        name,
        desc,
        pb,
        MOBILE_Q0,
        duration=32.0,
        obstacles=None if mode is ObstacleMode.NONE else static_obstacles(MOBILE_OBSTACLES),
        position_tol=1e-2,
        orientation_tol=5e-2,
        paper=paper,
    )


def mobile_trajectory() -> Scenario:
    """VI-B case 1: the 10-DoF robot follows the trajectory, no obstacles."""
    return _mobile("mobile-trajectory", "VI-B case 1: 10-DoF mobile LWR IV follows a 30 s trajectory", ObstacleMode.NONE, "max deviation 3.9 cm; compute < 20 ms per step (except the first)")


def mobile_trajectory_cost() -> Scenario:
    """VI-B case 2: six obstacle points in the cost."""
    return _mobile("mobile-trajectory-cost", "VI-B case 2: trajectory, six obstacle points in the cost", ObstacleMode.COST, "no collision; larger deviation near y ∈ [2.5, 3.2] m; compute slightly above case 1")


def mobile_trajectory_constrained() -> Scenario:
    """VI-B case 3: six obstacle points in cost and constraints."""
    return _mobile("mobile-trajectory-constrained", "VI-B case 3: trajectory, obstacles in cost and constraints", ObstacleMode.BOTH, "no collision; compute < 80 ms per step")


def mobile_path_task() -> Path:
    """The VI-B geometry without timing: poses every 0.1 m of y, arc-length parametrised."""
    return Path.from_poses([mobile_pose_at(y) for y in np.linspace(0.0, 4.0, 41)])
