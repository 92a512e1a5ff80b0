"""Tests of cnmpc.ocp.transcription: derivatives, stage structure, bounds and parameters.

Every case is checked against an independent reference: central finite differences for
derivatives, and a NumPy evaluation of the cost and constraints from the robot's numeric
forward kinematics. The reference uses its own stage layout, ``x_k = (q_k, v_{k−1}, θ_k, σ_k)``
and ``u_k = (Δv_k, v_θ,k, s_k)`` with ``v_k = v_{k−1} + Δv_k`` and
``q_{k+1} = q_k + Ts·(v_{k−1} + v_k)/2`` (θ for paths, σ and s for constraint modes), not the
transcription's offsets.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import casadi as cs
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cnmpc import ObstacleMode, Obstacles, ObstacleSettings, Pose, PoseTarget, Problem, Trajectory
from cnmpc.ocp import Weights, transcribe
from cnmpc.ocp.obstacles import nearest_slots
from cnmpc.ocp.transcription import PLAN_DV_FRACTION, SLACK_QUADRATIC, Transcription
from cnmpc.robots import lwr4, mobile_lwr4
from cnmpc.scenarios import paper
from cnmpc.servo import max_velocity_change
from cnmpc.tasks.pose_error import pose_residual, residual_weights

N = 3
TS = 0.1
H_FD = 1e-6


@dataclass
class Case:
    tr: Transcription
    w: np.ndarray  # a random point
    p: np.ndarray  # packed parameters
    refs: list[Pose] | None
    obstacles: Obstacles | None
    funs: cs.Function  # (w, p) -> residual, g, cost, J_r, J_g, grad, hess
    values: cs.Function  # (w, p) -> residual, g, cost, grad (cheap, for finite differences)


def _weights(n: int, n_platform: int) -> Weights:
    rng = np.random.default_rng(n)
    Qq = rng.uniform(0.01, 0.2, n)
    Qq[:n_platform] = 0.0
    return Weights(
        Qv=rng.uniform(0.5, 2.0, n),
        Qa=rng.uniform(0.1, 0.8, n),
        Qq=Qq,
        Qe=[100.0, 80.0, 120.0, 10.0, 20.0, 30.0],
        Rq=0.3,
        Re=[1000.0, 900.0, 800.0, 50.0, 60.0, 70.0],
        q_vtheta=0.2,
        q_theta=1.0,
        r_theta=10.0,
        r_O=2.0,
    )


def _random_w(tr: Transcription, rng: np.random.Generator) -> np.ndarray:
    pb = tr.problem
    robot = pb.robot
    n = robot.n_joints
    lo = np.where(np.isfinite(robot.q_min), robot.q_min, -1.0)
    hi = np.where(np.isfinite(robot.q_max), robot.q_max, 1.0)
    w = np.zeros(tr.n_w)
    for k in range(tr.N + 1):
        x = [rng.uniform(0.8 * lo, 0.8 * hi), rng.uniform(-0.8, 0.8) * robot.v_max]
        if pb.is_path:
            x.append([rng.uniform(pb.task.theta_min + 0.5, pb.task.theta_max - 0.5)])
        if tr.has_slack:
            x.append([rng.uniform(0.0, 0.05)])
        w[tr.x_idx[k]] = np.concatenate(x)
    for k in range(tr.N):
        w[tr.u_idx[k]] = rng.uniform(-1.0, 1.0, tr.nu)
    assert n == len(lo)
    return w


def _obstacles_near(tr: Transcription, w: np.ndarray, m: int, rng) -> Obstacles:
    """m obstacle points scattered around the test points of x_1, some inside d_min."""
    robot = tr.problem.robot
    q1 = w[tr.x_idx[1]][: robot.n_joints]
    pts = robot.test_point_positions(q1, tr.problem.test_points)
    centre = pts[rng.integers(0, len(pts), m)]
    return Obstacles(
        centre + rng.normal(scale=0.25, size=(m, 3)), rng.normal(scale=0.3, size=(m, 3))
    )


def _build(robot, task, mode: ObstacleMode, m_obstacles: int, seed: int) -> Case:
    rng = np.random.default_rng(seed)
    pb = Problem(
        robot,
        task,
        Ts=TS,
        horizon=N,
        weights=_weights(robot.n_joints, robot.n_platform),
        obstacles=ObstacleSettings(mode=mode, slots=6, self_collision=False),  # paper rows only
        v_theta_min=0.1,
        v_theta_max=0.7,
    )
    tr = transcribe(pb)
    w = _random_w(tr, rng)
    refs = None
    if not pb.is_path:
        if isinstance(task, Trajectory):
            refs = [task.reference(0.7 + k * TS) for k in range(1, N + 1)]
        else:
            rots = Rotation.random(N, random_state=seed).as_matrix()
            refs = [Pose(rng.normal(scale=0.4, size=3), R) for R in rots]
    obstacles = _obstacles_near(tr, w, m_obstacles, rng) if mode is not ObstacleMode.NONE else None
    n_r = tr.params.n_points
    p = np.full(tr.params.size, np.nan)
    tr.pack_params(
        p,
        home=rng.uniform(-0.3, 0.3, robot.n_joints),
        refs=refs,
        obstacles=obstacles,
        predicted_points=np.zeros((N + 1, n_r, 3)),
    )
    assert np.all(np.isfinite(p))
    cost = tr.cost()
    hess, grad = cs.hessian(cost, tr.w)
    funs = cs.Function(
        "all",
        [tr.w, tr.p],
        [
            tr.residual,
            tr.g,
            cost,
            cs.jacobian(tr.residual, tr.w),
            cs.jacobian(tr.g, tr.w),
            grad,
            hess,
        ],
    )
    values = cs.Function("values", [tr.w, tr.p], [tr.residual, tr.g, cost, grad])
    return Case(tr, w, p, refs, obstacles, funs, values)


CASES = ("lwr4-pose", "lwr4-pose-constraint", "mobile-trajectory-both", "mobile-path-cost")


@pytest.fixture(scope="module")
def mobile_path():
    return paper.mobile_path_task()


@pytest.fixture(scope="module", params=CASES)
def case(request, mobile_path) -> Case:
    name = request.param
    if name == "lwr4-pose":
        target = PoseTarget(Pose(np.array([0.4, 0.2, 0.6]), np.eye(3)))
        return _build(lwr4(), target, ObstacleMode.NONE, 0, seed=1)
    if name == "lwr4-pose-constraint":
        target = PoseTarget(Pose(np.array([0.4, 0.2, 0.6]), np.eye(3)))
        return _build(lwr4(), target, ObstacleMode.CONSTRAINT, 9, seed=2)
    if name == "mobile-trajectory-both":
        times = np.arange(5) * 0.5
        traj = Trajectory.from_poses(times, [paper.mobile_pose_at(0.3 * t) for t in times])
        return _build(mobile_lwr4(), traj, ObstacleMode.BOTH, 10, seed=3)
    # Fewer obstacles than slots: some slots are parked.
    return _build(mobile_lwr4(), mobile_path, ObstacleMode.COST, 4, seed=4)


def _eval(case: Case, w: np.ndarray) -> list[np.ndarray]:
    return [np.array(o) for o in case.funs(w, case.p)]


def _value(case: Case, w: np.ndarray, i: int) -> np.ndarray:
    """Output i (0 residual, 1 g, 2 cost, 3 gradient) at w, flattened."""
    return np.array(case.values(w, case.p)[i]).ravel()


def _fd_columns(fun, w: np.ndarray, h: float = H_FD) -> np.ndarray:
    cols = []
    for j in range(len(w)):
        e = np.zeros_like(w)
        e[j] = h
        cols.append((fun(w + e) - fun(w - e)) / (2 * h))
    return np.column_stack(cols)


def _assert_close(A: np.ndarray, B: np.ndarray, rel: float) -> None:
    scale = max(1.0, float(np.max(np.abs(B))))
    err = float(np.max(np.abs(A - B))) if A.size else 0.0
    assert err <= rel * scale, f"max error {err:.3e} > {rel:.0e} × {scale:.3e}"


# -- derivatives ---------------------------------------------------------------------------------
def test_jacobians_match_finite_differences(case):
    _, _, _, J_r, J_g, grad, _ = _eval(case, case.w)
    fd_r = _fd_columns(lambda w: _value(case, w, 0), case.w)
    fd_g = _fd_columns(lambda w: _value(case, w, 1), case.w)
    fd_f = _fd_columns(lambda w: _value(case, w, 2), case.w)
    assert J_r.shape == (case.tr.residual.numel(), case.tr.n_w)
    _assert_close(J_r, fd_r, 1e-6)
    _assert_close(J_g, fd_g, 1e-6)
    _assert_close(grad.ravel(), fd_f.ravel(), 1e-6)
    # The cost is ‖r‖² + lᵀw, so its gradient is 2Jᵀr + l.
    r = _eval(case, case.w)[0].ravel()
    _assert_close(grad.ravel(), 2 * J_r.T @ r + case.tr.linear_cost, 1e-10)


def test_exact_hessian_matches_finite_differences_of_gradient(case):
    H = _eval(case, case.w)[6]
    fd = _fd_columns(lambda w: _value(case, w, 3), case.w)
    np.testing.assert_allclose(H, H.T, atol=1e-9 * max(1.0, np.abs(H).max()))
    _assert_close(H, fd, 1e-5)


# -- values against a NumPy reference ------------------------------------------------------------
def _np_barrier(s: float, c: float, s0: float) -> float:
    if s >= s0:
        return c / s
    ds = s - s0
    return c / s0 - c / s0**2 * ds + c / s0**3 * ds**2


def _reference_cost_and_constraints(case: Case, w: np.ndarray) -> tuple[float, np.ndarray]:
    tr, pb = case.tr, case.tr.problem
    robot, wts = pb.robot, pb.weights
    n = robot.n_joints
    home = case.p[tr.params.home]
    Qv, Qa, Qq, Rq = (wts.per_joint(k, n) for k in ("Qv", "Qa", "Qq", "Rq"))
    Qe, Re = residual_weights(wts.pose("Qe")), residual_weights(wts.pose("Re"))
    points = pb.test_points if pb.obstacles.mode is not ObstacleMode.NONE else ()
    K = pb.obstacles.slots
    if points:
        pos, vel, active = nearest_slots(
            np.zeros((N + 1, len(points), 3)), case.obstacles, K, dt=TS
        )
    th = 2 * n  # θ after q and v in x; v_θ after Δv in u; the slacks last
    cost, dyn, on_x = 0.0, [], [np.zeros(0)]  # on_x[j]: obstacle rows on x_j
    for k in range(N):
        xk, uk, x1 = w[tr.x_idx[k]], w[tr.u_idx[k]], w[tr.x_idx[k + 1]]
        dv, v_prev = uk[:n], xk[n : 2 * n]
        v = v_prev + dv  # the velocity of stage k, reached by a symmetric ramp
        cost += Qa @ dv**2 + Qv @ x1[n : 2 * n] ** 2
        nxt = [xk[:n] + TS * (v_prev + v) / 2, v]
        if pb.is_path:
            cost += wts.q_vtheta * uk[n] ** 2
            nxt.append([xk[th] + TS * uk[n]])
        if tr.has_slack:
            nxt.append([uk[-1]])
        dyn.append(x1 - np.concatenate(nxt))
        j, q = k + 1, x1[:n]
        T = robot.fk(q)
        ref = pb.task.pose(x1[th]) if pb.is_path else case.refs[k]
        e = pose_residual(T[:3, 3], T[:3, :3], ref.p, ref.R)
        cost += Qq @ (q - home) ** 2 + Qe @ e**2
        if pb.is_path:
            cost += wts.q_theta * (x1[th] - pb.task.theta_max) ** 2
        if j == N:
            cost += Rq @ (q - home) ** 2 + Re @ e**2
            if pb.is_path:
                cost += wts.r_theta * (x1[th] - pb.task.theta_max) ** 2
        cons = []
        tp_pos = robot.test_point_positions(q, points) if points else []
        for i, tp in enumerate(points):
            for jj in range(K):
                o = pos[i, jj] + j * TS * vel[i, jj] if active[i, jj] else np.full(3, 1e3)
                s = np.sum((tp_pos[i] - o) ** 2) - tp.d_min**2
                if pb.obstacles.mode.cost:
                    b = active[i, jj] * _np_barrier(
                        s, tp.c, pb.obstacles.barrier_margin * tp.d_min**2
                    )
                    cost += b * (1.0 + (wts.r_O if j == N else 0.0))
                if tr.has_slack:
                    cons.append(s + x1[-1])
        if tr.has_slack:
            cost += SLACK_QUADRATIC * x1[-1] ** 2 + pb.obstacles.slack_weight * x1[-1]
        on_x.append(np.array(cons))
    # fatrop's / HPIPM's order: dyn_0, then dyn_k and the rows on x_k, the terminal rows last.
    g = [dyn[0]]
    for k in range(1, N):
        g += [dyn[k], on_x[k]]
    g.append(on_x[N])
    return float(cost), np.concatenate(g)


def test_cost_and_constraints_match_numpy_reference(case):
    for w in (case.w, _random_w(case.tr, np.random.default_rng(99))):
        r, g, cost = (a.ravel() for a in _eval(case, w)[:3])
        ref_cost, ref_g = _reference_cost_and_constraints(case, w)
        np.testing.assert_allclose(float(cost[0]), ref_cost, rtol=1e-10)
        np.testing.assert_allclose(float(cost[0]), r @ r + case.tr.linear_cost @ w, rtol=1e-12)
        np.testing.assert_allclose(g, ref_g, rtol=1e-10, atol=1e-10)
    # g bounds: dynamics are equalities, obstacle rows are one-sided.
    rows = _row_blocks(case.tr)
    for k in range(N):
        dyn, cons = rows[k]
        np.testing.assert_array_equal(case.tr.lbg[dyn], 0.0)
        np.testing.assert_array_equal(case.tr.ubg[dyn], 0.0)
        np.testing.assert_array_equal(case.tr.lbg[cons], 0.0)
        assert np.all(np.isposinf(case.tr.ubg[cons]))


def test_terms_partition_the_residual(case):
    tr = case.tr
    rows = np.concatenate(list(tr.terms.values()))
    np.testing.assert_array_equal(rows, np.arange(tr.residual.numel()))
    expected = {"velocity", "acceleration", "posture", "pose", "terminal_posture", "terminal_pose"}
    mode = tr.problem.obstacles.mode
    if tr.problem.is_path:
        expected |= {"path_speed", "path_progress", "terminal_path_progress"}
    if mode.cost:
        expected |= {"obstacle", "terminal_obstacle"}
    if mode.constraint:
        expected |= {"slack"}
    assert set(tr.terms) == expected


def test_each_residual_row_has_the_stage_of_what_it_reads(case):
    """``residual_stages``: k for the terms on u_k (from 0), j for those on x_j (from 1)."""
    tr = case.tr
    stages = tr.residual_stages
    assert stages.shape == (tr.residual.numel(),)
    var_stage = np.empty(tr.n_w, dtype=int)
    for k, idx in enumerate(tr.x_idx):
        var_stage[idx] = k
    for k, idx in enumerate(tr.u_idx):
        var_stage[idx] = k
    rows, cols = (np.asarray(a) for a in cs.jacobian(tr.residual, tr.w).sparsity().get_triplet())
    np.testing.assert_array_equal(stages[rows], var_stage[cols])
    assert set(stages[tr.terms["acceleration"]]) == set(range(N))
    assert set(stages[tr.terms["pose"]]) == set(range(1, N + 1))
    assert set(stages[tr.terms["terminal_pose"]]) == {N}


# -- structure -----------------------------------------------------------------------------------
def _row_blocks(tr: Transcription) -> list[tuple[np.ndarray, np.ndarray]]:
    """(dynamics rows of stage k, obstacle rows on x_{k+1}) for k = 0..N−1, from the
    transcription's row indices, checked to be fatrop's order
    ``[dyn_0, dyn_1, P_1, …, dyn_{N−1}, P_{N−1}, P_N]`` covering every row once."""
    assert len(tr.dyn_rows) == tr.N and len(tr.path_rows) == tr.N + 1
    assert len(tr.path_rows[0]) == 0 and tr.ng == tuple(len(r) for r in tr.path_rows)
    assert all(len(r) == tr.nx for r in tr.dyn_rows)
    order = [tr.dyn_rows[0]]
    for k in range(1, tr.N):
        order += [tr.dyn_rows[k], tr.path_rows[k]]
    order.append(tr.path_rows[tr.N])
    np.testing.assert_array_equal(np.concatenate(order), np.arange(tr.n_g))
    return [(tr.dyn_rows[k], tr.path_rows[k + 1]) for k in range(tr.N)]


def _dynamics_jacobians(tr: Transcription) -> tuple[np.ndarray, np.ndarray]:
    """d f/d x (nx, nx) and d f/d u (nx, nu) of ``f(x, u) = (q + Ts·(v + Δv/2), v + Δv,
    θ + Ts·v_θ, s)``, written out block by block."""
    n, path, slack = tr.problem.robot.n_joints, tr.problem.is_path, tr.has_slack
    eye, zero = np.eye(n), np.zeros((n, n))
    dx_rows = [np.hstack([eye, TS * eye]), np.hstack([zero, eye])]  # q, v rows; columns q, v
    du_rows = [TS / 2 * eye, eye]  # columns Δv
    dx = np.zeros((tr.nx, tr.nx))
    du = np.zeros((tr.nx, tr.nu))
    dx[: 2 * n, : 2 * n] = np.vstack(dx_rows)
    du[: 2 * n, :n] = np.vstack(du_rows)
    if path:
        dx[2 * n, 2 * n] = 1.0  # θ_k
        du[2 * n, n] = TS  # v_θ,k
    if slack:
        du[-1, -1] = 1.0  # σ_{k+1} = s_k; σ_k does not carry over
    return dx, du


def test_stage_structure_of_constraint_jacobian(case):
    tr = case.tr
    J_g = _eval(case, case.w)[4]
    fd = _fd_columns(lambda w: _value(case, w, 1), case.w)
    sp = cs.jacobian(tr.g, tr.w).sparsity()
    pattern = np.zeros((tr.n_g, tr.n_w), dtype=bool)
    pattern[sp.get_triplet()] = True
    n_q = tr.problem.robot.n_joints
    for k, (dyn, cons) in enumerate(_row_blocks(tr)):
        allowed = np.zeros(tr.n_w, dtype=bool)
        allowed[np.concatenate([tr.x_idx[k], tr.u_idx[k], tr.x_idx[k + 1]])] = True
        assert not pattern[np.ix_(dyn, ~allowed)].any()
        np.testing.assert_allclose(fd[np.ix_(dyn, ~allowed)], 0.0, atol=1e-9)
        # x_{k+1} − f(x_k, u_k): identity on x_{k+1}; −d f/d x_k and −d f/d u_k on x_k, u_k.
        np.testing.assert_allclose(J_g[np.ix_(dyn, tr.x_idx[k + 1])], np.eye(tr.nx), atol=0)
        dx, du = _dynamics_jacobians(tr)
        np.testing.assert_allclose(J_g[np.ix_(dyn, tr.x_idx[k])], -dx, atol=0)
        np.testing.assert_allclose(J_g[np.ix_(dyn, tr.u_idx[k])], -du, atol=1e-15)
        # Obstacle rows of stage k+1 involve x_{k+1} only: its joints and its slack (not v, θ).
        if len(cons):
            only = np.zeros(tr.n_w, dtype=bool)
            only[tr.x_idx[k + 1][:n_q]] = True
            only[tr.x_idx[k + 1][-1]] = True
            assert not pattern[np.ix_(cons, ~only)].any()
            np.testing.assert_allclose(fd[np.ix_(cons, ~only)], 0.0, atol=1e-9)
            np.testing.assert_allclose(fd[cons, tr.x_idx[k + 1][-1]], 1.0, atol=1e-6)
            assert np.any(np.abs(fd[np.ix_(cons, tr.x_idx[k + 1][:n_q])]) > 1e-3)
    expected_ng = (0,) + (len(tr.problem.test_points) * 6,) * N if tr.has_slack else (0,) * (N + 1)
    assert tr.ng == expected_ng


def test_variable_order_is_stage_interleaved(case):
    tr = case.tr
    order = []
    for k in range(N + 1):
        order.append(tr.x_idx[k])
        if k < N:
            order.append(tr.u_idx[k])
    np.testing.assert_array_equal(np.concatenate(order), np.arange(tr.n_w))
    for idx in (*tr.x_idx, *tr.u_idx):
        np.testing.assert_array_equal(np.diff(idx), 1)
    assert len(tr.x_idx) == N + 1 and len(tr.u_idx) == N
    # The symbols themselves: x_k then u_k.
    names = [str(tr.w[i]) for i in range(tr.n_w)]
    for k in range(N + 1):
        assert all(names[i].startswith(f"x{k}_") for i in tr.x_idx[k])
        if k < N:
            assert all(names[i].startswith(f"u{k}_") for i in tr.u_idx[k])
    n = tr.problem.robot.n_joints
    extra = int(tr.problem.is_path) + int(tr.has_slack)
    assert (tr.nx, tr.nu) == (2 * n + extra, n + extra)
    # The transcription's offsets are the ones this file assumes.
    st = tr.stage
    assert (st.q, st.v, st.dv) == (slice(0, n), slice(n, 2 * n), slice(0, n))
    if tr.problem.is_path:
        assert (st.theta, st.v_theta) == (2 * n, n)
    else:
        assert st.theta is None and st.v_theta is None
    if tr.has_slack:
        assert (st.slack, st.slack_input) == (tr.nx - 1, tr.nu - 1)
    else:
        assert st.slack is None and st.slack_input is None


def test_velocities_are_the_last_command_plus_the_changes(case):
    """A w rolled out through the dynamics by hand: its dynamics rows vanish, and the planned
    velocities are ``v_{−1} + Δv_0 + … + Δv_k``."""
    tr = case.tr
    n = tr.problem.robot.n_joints
    rng = np.random.default_rng(5)
    w = case.w.copy()
    dv = rng.uniform(-0.5, 0.5, (N, n))
    v_prev = w[tr.x_idx[0]][n : 2 * n]
    for k in range(N):
        xk, uk = w[tr.x_idx[k]], w[tr.u_idx[k]]
        uk[:n] = dv[k]
        v = xk[n : 2 * n] + dv[k]
        x1 = w[tr.x_idx[k + 1]]
        x1[:n], x1[n : 2 * n] = xk[:n] + TS * (xk[n : 2 * n] + v) / 2, v
        if tr.problem.is_path:
            x1[2 * n] = xk[2 * n] + TS * uk[n]
        if tr.has_slack:
            x1[-1] = uk[-1]
        w[tr.u_idx[k]], w[tr.x_idx[k + 1]] = uk, x1
    g = _value(case, w, 1)
    np.testing.assert_allclose(g[np.concatenate(tr.dyn_rows)], 0.0, atol=1e-14)
    np.testing.assert_allclose(tr.velocities(w), v_prev + np.cumsum(dv, axis=0), atol=1e-14)


# -- bounds --------------------------------------------------------------------------------------
def _stage_bounds(tr: Transcription, bound: np.ndarray, part: slice) -> np.ndarray:
    """``bound[x_k][part]`` for k = 0..N, stacked (N+1, len)."""
    return np.array([bound[tr.x_idx[k]][part] for k in range(tr.N + 1)])


def test_bounds(case):
    tr, pb = case.tr, case.tr.problem
    robot = pb.robot
    n = robot.n_joints
    rng = np.random.default_rng(7)
    q0 = rng.uniform(0.5 * np.maximum(robot.q_min, -1), 0.5 * np.minimum(robot.q_max, 1))
    dv_max = max_velocity_change(robot.a_max, robot.j_max, TS)
    assert np.all(dv_max > 0) and np.all(dv_max < robot.v_max)
    np.testing.assert_array_equal(tr.dv_max, dv_max)
    # Slow enough to stop within one sample: the joint limits stay as they are.
    v0 = rng.uniform(-0.9, 0.9, n) * dv_max
    theta0 = 0.3
    lbw, ubw = tr.bounds(q0, theta0, v0)
    assert lbw.shape == ubw.shape == (tr.n_w,)
    assert np.all(lbw <= ubw)
    x0 = np.concatenate([q0, v0, [theta0] if pb.is_path else [], [0.0] if tr.has_slack else []])
    np.testing.assert_array_equal(lbw[tr.x_idx[0]], x0)
    np.testing.assert_array_equal(ubw[tr.x_idx[0]], x0)
    assert 0.0 < PLAN_DV_FRACTION < 1.0
    for k in range(N):
        lu, uu = lbw[tr.u_idx[k]], ubw[tr.u_idx[k]]
        # The command (stage 0) may change by all of dv_max, the plan after by a fraction.
        limit = dv_max if k == 0 else PLAN_DV_FRACTION * dv_max
        np.testing.assert_allclose(lu[:n], -limit, rtol=1e-15)
        np.testing.assert_allclose(uu[:n], limit, rtol=1e-15)
        if pb.is_path:
            assert (lu[n], uu[n]) == (pb.v_theta_min, pb.v_theta_max) == (0.1, 0.7)
        if tr.has_slack:
            assert lu[-1] == 0.0 and np.isposinf(uu[-1])
    for k in range(1, N + 1):
        lx, ux = lbw[tr.x_idx[k]], ubw[tr.x_idx[k]]
        np.testing.assert_array_equal(lx[:n], robot.q_min)
        np.testing.assert_array_equal(ux[:n], robot.q_max)
        np.testing.assert_array_equal(lx[n : 2 * n], -robot.v_max)  # v_{k−1}
        np.testing.assert_array_equal(ux[n : 2 * n], robot.v_max)
        if pb.is_path:
            assert (lx[2 * n], ux[2 * n]) == (pb.task.theta_min, pb.task.theta_max)
            assert pb.task.theta_min == 0.0 and pb.task.theta_max > 4.0
        if tr.has_slack:
            assert lx[-1] == 0.0 and np.isposinf(ux[-1])
    # Without v0: at rest.
    lbw, ubw = tr.bounds(q0, theta0)
    np.testing.assert_array_equal(lbw[tr.x_idx[0]][n : 2 * n], 0.0)
    np.testing.assert_array_equal(ubw[tr.x_idx[0]][n : 2 * n], 0.0)


def _solve_within(case: Case, lbw: np.ndarray, ubw: np.ndarray) -> np.ndarray:
    """Solve the case's NLP with IPOPT within the bounds; assert it found a point that meets
    every bound and constraint (the bounds are feasible); return it."""
    tr = case.tr
    opts = {"print_time": False, "ipopt": {"print_level": 0, "max_iter": 500, "tol": 1e-8}}
    solver = cs.nlpsol("feasible", "ipopt", tr.nlp(), opts)
    w0 = np.clip(tr.hold(lbw[tr.x_idx[0]][: tr.problem.robot.n_joints]), lbw, ubw)
    sol = solver(x0=w0, p=case.p, lbx=lbw, ubx=ubw, lbg=tr.lbg, ubg=tr.ubg)
    assert solver.stats()["success"], solver.stats()["return_status"]
    w = np.array(sol["x"]).ravel()
    g = np.array(sol["g"]).ravel()
    assert np.all(w >= lbw - 1e-7) and np.all(w <= ubw + 1e-7)
    assert np.all(g >= tr.lbg - 1e-7) and np.all(g <= tr.ubg + 1e-7)
    return w


def _return_positions(
    q0: np.ndarray, v0: np.ndarray, v_in: np.ndarray, rate: np.ndarray
) -> np.ndarray:
    """Joint positions (N, n) at x_1..x_N when the velocity goes from v0 towards v_in by at
    most ``rate`` per stage, simulated stage by stage (each sample covers the mean of its two
    velocities)."""
    q, v, out = q0.copy(), v0.copy(), []
    for _ in range(N):
        v_next = v + np.clip(v_in - v, -rate, rate)
        q = q + TS * (v + v_next) / 2
        v = v_next
        out.append(q)
    return np.array(out)


def test_bounds_relax_for_a_joint_that_cannot_brake_before_its_limit(case):
    """After a guarded or fallback step a joint may run towards its limit faster than the
    acceleration limits can stop it in time: the bound then gives way to the joint's return
    (braking, then back at half speed, at the tightened rate), no further, and the problem
    stays feasible."""
    tr, pb = case.tr, case.tr.problem
    robot = pb.robot
    n, a = robot.n_joints, robot.n_platform  # first arm joint
    dv_max = max_velocity_change(robot.a_max, robot.j_max, TS)
    rate, half = PLAN_DV_FRACTION * dv_max, 0.5 * robot.v_max
    q0, v0 = np.zeros(n), np.zeros(n)
    q0[a + 1], v0[a + 1] = robot.q_max[a + 1] - 0.05, robot.v_max[a + 1]  # towards q_max
    q0[a + 3], v0[a + 3] = robot.q_min[a + 3] + 0.03, -robot.v_max[a + 3]  # towards q_min
    up = _return_positions(q0, v0, -half, rate)
    down = _return_positions(q0, v0, half, rate)
    # Braking is the least any plan overshoots: the plain limits are infeasible here.
    assert up[:, a + 1].max() > robot.q_max[a + 1] + 0.05
    assert down[:, a + 3].min() < robot.q_min[a + 3] - 0.05
    lbw, ubw = tr.bounds(q0, 0.3, v0)
    assert np.all(lbw <= ubw)
    lb = _stage_bounds(tr, lbw, slice(0, n))[1:]
    ub = _stage_bounds(tr, ubw, slice(0, n))[1:]
    # Relaxed to the return, and by no more than a micro-slack.
    hi = np.maximum(robot.q_max[a + 1], up[:, a + 1])
    lo = np.minimum(robot.q_min[a + 3], down[:, a + 3])
    assert np.all(ub[:, a + 1] >= hi) and np.all(ub[:, a + 1] <= hi + 1e-5)
    assert np.all(lb[:, a + 3] <= lo) and np.all(lb[:, a + 3] >= lo - 1e-5)
    # The other side and the other joints keep their limits.
    np.testing.assert_array_equal(lb[:, a + 1], robot.q_min[a + 1])
    np.testing.assert_array_equal(ub[:, a + 3], robot.q_max[a + 3])
    others = np.ones(n, dtype=bool)
    others[[a + 1, a + 3]] = False
    np.testing.assert_array_equal(lb[:, others], np.tile(robot.q_min[others], (N, 1)))
    np.testing.assert_array_equal(ub[:, others], np.tile(robot.q_max[others], (N, 1)))
    # Feasible, with the plan within the relaxed bounds (checked by _solve_within).
    _solve_within(case, lbw, ubw)


def test_bounds_relax_for_q0_outside_joint_limits(case):
    tr, pb = case.tr, case.tr.problem
    robot = pb.robot
    n, a = robot.n_joints, robot.n_platform  # first arm joint
    q0 = np.zeros(n)
    q0[a + 1] = robot.q_max[a + 1] + 0.4
    q0[a + 3] = robot.q_min[a + 3] - 0.2
    lbw, ubw = tr.bounds(q0)
    assert np.all(lbw <= ubw)
    np.testing.assert_array_equal(lbw[tr.x_idx[0]][:n], q0)
    lb = _stage_bounds(tr, lbw, slice(0, n))
    ub = _stage_bounds(tr, ubw, slice(0, n))
    # The relaxed bound never lets the joint go further out (beyond a micro-slack) ...
    assert np.all(np.diff(ub[1:, a + 1]) <= 0) and np.all(ub[1:, a + 1] <= q0[a + 1] + 1e-5)
    assert np.all(np.diff(lb[1:, a + 3]) >= 0) and np.all(lb[1:, a + 3] >= q0[a + 3] - 1e-5)
    # ... and leaves a plan within the velocity and acceleration limits.
    _solve_within(case, lbw, ubw)
    # Joints inside their limits keep them.
    inside = np.ones(n, dtype=bool)
    inside[[a + 1, a + 3]] = False
    np.testing.assert_array_equal(lb[1:, inside], np.tile(robot.q_min[inside], (N, 1)))
    np.testing.assert_array_equal(ub[1:, inside], np.tile(robot.q_max[inside], (N, 1)))


def test_bounds_bring_a_joint_outside_its_limits_back_inside(case):
    """A joint measured outside its limits is made to move back in, as fast as half its speed
    limit within the acceleration limits (the bounds docstring's promise)."""
    tr, robot = case.tr, case.tr.problem.robot
    n, a = robot.n_joints, robot.n_platform
    q0 = np.zeros(n)
    q0[a + 1] = robot.q_max[a + 1] + 0.4
    q0[a + 3] = robot.q_min[a + 3] - 0.2
    lbw, ubw = tr.bounds(q0)
    lb = _stage_bounds(tr, lbw, slice(0, n))
    ub = _stage_bounds(tr, ubw, slice(0, n))
    assert np.all(np.diff(ub[:, a + 1]) < 0)
    assert np.all(np.diff(lb[:, a + 3]) > 0)
    assert lb[-1, a + 3] == robot.q_min[a + 3]  # 0.2 rad back inside within N steps
    _solve_within(case, lbw, ubw)


def test_hold_is_the_state_at_every_stage_with_zero_inputs() -> None:
    pb = paper.mobile_path_constrained().problem
    tr = transcribe(replace(pb, horizon=3))
    n = pb.robot.n_joints
    q = paper.MOBILE_Q0 + 0.1
    v = np.linspace(-0.04, 0.04, n)  # the last command
    x = tr.state(q, 0.7)
    np.testing.assert_array_equal(x, [*q, *np.zeros(n), 0.7, 0.0])  # joints, v, θ, slack
    np.testing.assert_array_equal(tr.state(q, 0.7, v), [*q, *v, 0.7, 0.0])
    w = tr.hold(q, 0.7, v)
    # x_0 carries the last command; the plan after is at rest.
    np.testing.assert_array_equal(w[tr.x_idx[0]], [*q, *v, 0.7, 0.0])
    for idx in tr.x_idx[1:]:
        np.testing.assert_array_equal(w[idx], x)
    for idx in tr.u_idx:
        np.testing.assert_array_equal(w[idx], 0.0)
    np.testing.assert_array_equal(tr.hold(q, 0.7)[tr.x_idx[0]], x)
    lbw, ubw = tr.bounds(q, 0.7, v)
    np.testing.assert_array_equal(lbw[tr.x_idx[0]], [*q, *v, 0.7, 0.0])
    np.testing.assert_array_equal(ubw[tr.x_idx[0]], [*q, *v, 0.7, 0.0])
