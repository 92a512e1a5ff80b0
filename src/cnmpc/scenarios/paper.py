"""The paper's experiments (Section VI) as scenarios. Each function documents its choices."""

from __future__ import annotations

from dataclasses import replace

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
MOBILE_WEIGHTS = Weights(
    Qv=1.0, Qq=np.r_[0.0, 0.0, 0.0, np.full(7, 0.01)], Qe=100.0, Rq=0.0, Re=1000.0
)

#: VI-C weights: VI-B's plus a path progress pull strong enough to pass the obstacles.
PATH_WEIGHTS = replace(MOBILE_WEIGHTS, q_vtheta=30.0, q_theta=10.0, r_theta=100.0)

#: VI-B/C obstacles: six points beside and below the trajectory where it dips, y ∈ [2.5, 3.2].
MOBILE_OBSTACLES = np.array(
    [
        [-0.55, 2.80, 0.30],  # two low points in the platform's way
        [-0.55, 3.10, 0.30],
        [0.75, 2.75, 1.30],  # two above the elbow's way
        [0.75, 3.05, 1.30],
        [1.30, 2.90, 0.50],  # two beside the tool where the trajectory dips
        [1.30, 3.20, 0.55],
    ]
)


def fixed_target() -> Pose:
    """A reachable pose 0.58 m from the start's tool, turned by about 178° (a test of the
    pose error's unique minimum: the classic cross-product error vanishes near 180°)."""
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


def fixed_pose_obstacles() -> Scenario:
    """VI-A with two obstacle points beside the elbow's no-obstacle motion (Fig. 1 c).

    Choices (measured, see docs/scenarios.md): obstacles in the cost *and* the constraints, arm
    barrier weight c = 0.01 and pose weights Qe = 1000, Re = 10000. With the cost alone and
    VI-B's weights the arm either stops 2–20 cm short of the pose or brushes an obstacle
    (clearance −1 cm): the barrier guarantees nothing, as the paper says. The constraints'
    exact penalty is 1e5: with acceleration limits the arm cannot stop at once, and with 1e4 the
    optimum cut 2.4 mm into a minimum distance where no braking the limits allow could save it.
    """
    robot = robots.lwr4()
    obstacles = ObstacleSettings(
        mode=ObstacleMode.BOTH, test_points=robots.lwr4_test_points(c=0.01), slack_weight=1e5
    )
    pb = Problem(
        robot,
        PoseTarget(fixed_target()),
        Ts=TS,
        horizon=NP,
        weights=Weights(Qe=1000.0, Re=10000.0),
        obstacles=obstacles,
    )
    return Scenario(
        "fixed-pose-obstacles",
        "VI-A: LWR IV to the same pose around two obstacle points (cost + constraints)",
        pb,
        FIXED_Q0,
        duration=10.0,
        obstacles=static_obstacles(FIXED_OBSTACLES),
        position_tol=1e-2,
        orientation_tol=1e-2,
        paper="reaches the pose, farther from the obstacles; max compute < 70 ms per step",
    )


#: Two points that the no-obstacle motion of ``fixed-pose`` passes within 7 cm of d_min.
FIXED_OBSTACLES = np.array([[-0.632, 0.205, 0.265], [-0.674, 0.298, 0.343]])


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


def _mobile_scenario(
    name: str, desc: str, pb: Problem, mode: ObstacleMode, duration: float, paper: str
) -> Scenario:
    """A VI-B/C scenario from its problem: the common start, obstacles and tolerances."""
    return Scenario(
        name,
        desc,
        pb,
        MOBILE_Q0,
        duration=duration,
        obstacles=None if mode is ObstacleMode.NONE else static_obstacles(MOBILE_OBSTACLES),
        # With obstacles the barrier still pulls at the end (paper: "acceptable deviations").
        position_tol=1e-2 if mode is ObstacleMode.NONE else 5e-2,
        orientation_tol=5e-2,
        paper=paper,
    )


def _mobile(name: str, desc: str, mode: ObstacleMode, paper: str) -> Scenario:
    obstacles = ObstacleSettings(mode=mode)
    pb = Problem(
        robots.mobile_lwr4(),
        mobile_trajectory_task(),
        Ts=TS,
        horizon=NP,
        weights=MOBILE_WEIGHTS,
        obstacles=obstacles,
    )
    return _mobile_scenario(name, desc, pb, mode, 32.0, paper)


def mobile_trajectory() -> Scenario:
    """VI-B case 1: the 10-DoF robot follows the trajectory, no obstacles."""
    return _mobile(
        "mobile-trajectory",
        "VI-B case 1: 10-DoF mobile LWR IV follows a 30 s trajectory",
        ObstacleMode.NONE,
        "max deviation 3.9 cm; compute < 20 ms per step (except the first)",
    )


def mobile_trajectory_cost() -> Scenario:
    """VI-B case 2: six obstacle points in the cost."""
    return _mobile(
        "mobile-trajectory-cost",
        "VI-B case 2: trajectory, six obstacle points in the cost",
        ObstacleMode.COST,
        "no collision; larger deviation near y ∈ [2.5, 3.2] m; compute slightly above case 1",
    )


def mobile_trajectory_constrained() -> Scenario:
    """VI-B case 3: six obstacle points in cost and constraints."""
    return _mobile(
        "mobile-trajectory-constrained",
        "VI-B case 3: trajectory, obstacles in cost and constraints",
        ObstacleMode.BOTH,
        "no collision; compute < 80 ms per step",
    )


def mobile_path_task() -> Path:
    """The VI-B geometry without timing: poses every 0.1 m of y, arc-length parametrised."""
    return Path.from_poses([mobile_pose_at(y) for y in np.linspace(0.0, 4.0, 41)])


def _mobile_path(name: str, desc: str, mode: ObstacleMode, paper: str) -> Scenario:
    """VI-C: the same geometry as a path; θ is arc length [m], v_θ ∈ [0, 0.2] m/s.

    Path weights (not given in the paper, measured): q_vθ 30, q_θ 10, r_θ 100. With q_θ 1 and
    r_θ 10 the progress pull loses to the obstacle barrier and the robot stalls halfway
    (θ/θ_max 0.54). Near the end v_θ decays like exp(−λt) with λ ≈ √(q_θ/(q_vθ + q_robot));
    q_vθ 0 gives λ ≈ 3/s, a visible kink (v_θ 0.2 → 0.11 m/s in 0.2 s), q_vθ 30 a smooth stop
    (largest change 0.5 mm/s per step). v_θ,max 0.3 m/s lets the tool lag the path by up to
    5.9 mm in the dips, 0.2 m/s by 2.9 mm (the 30 s trajectory peaks at 0.28 m/s).
    """
    pb = Problem(
        robots.mobile_lwr4(),
        mobile_path_task(),
        Ts=TS,
        horizon=NP,
        weights=PATH_WEIGHTS,
        obstacles=ObstacleSettings(mode=mode),
        v_theta_max=0.2,
    )
    return _mobile_scenario(name, desc, pb, mode, 40.0, paper)


def mobile_path() -> Scenario:
    """VI-C case 1: path following without obstacles."""
    return _mobile_path(
        "mobile-path",
        "VI-C case 1: 10-DoF mobile LWR IV follows a path (no timing)",
        ObstacleMode.NONE,
        "deviation < 1.0 cm; ~40 ms per step; slows down smoothly at the end",
    )


def mobile_path_cost() -> Scenario:
    """VI-C case 2: path with the six obstacle points in the cost."""
    return _mobile_path(
        "mobile-path-cost",
        "VI-C case 2: path, obstacles in the cost",
        ObstacleMode.COST,
        "Fig. 5 shows its y–z path next to cases 1 and 3; the text states no number for this case",
    )


def mobile_path_constrained() -> Scenario:
    """VI-C case 3: path with obstacles in cost and constraints."""
    return _mobile_path(
        "mobile-path-constrained",
        "VI-C case 3: path, obstacles in cost and constraints",
        ObstacleMode.BOTH,
        "Fig. 5 shows its y–z path next to cases 1 and 2; the text states no number for this case",
    )
