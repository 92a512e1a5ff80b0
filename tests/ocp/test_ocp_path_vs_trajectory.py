"""The path OCP (18)–(31) is the trajectory OCP plus θ: one transcription, not a copy.

With θ held at θ0 (v_θ = 0) and the progress weights off, a path problem and a pose-target
problem at y_p(θ0) must give the same residuals and constraints at the same q, v and Δv, with
and without obstacles. Stage layout: ``x_k = (q_k, v_{k−1}, θ_k, σ_k)``, ``u_k = (Δv_k, v_θ,k,
s_k)`` (θ and v_θ only for the path).
"""

from __future__ import annotations

import casadi as cs
import numpy as np
import pytest

from cnmpc import ObstacleMode, Obstacles, ObstacleSettings, Path, PoseTarget, Problem
from cnmpc.ocp import Weights, transcribe
from cnmpc.ocp.transcription import Transcription
from cnmpc.robots import mobile_lwr4
from cnmpc.scenarios import paper

THETA0 = 1.7  # [m] along the VI-C path


def _evaluate(tr: Transcription, w: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    f = cs.Function("f", [tr.w, tr.p], [tr.residual, tr.g])
    r, g = f(w, p)
    return np.asarray(r).ravel(), np.asarray(g).ravel()


@pytest.mark.parametrize("mode", [ObstacleMode.NONE, ObstacleMode.BOTH])
def test_path_at_fixed_theta_equals_pose_target(mode: ObstacleMode) -> None:
    robot = mobile_lwr4()
    path: Path = paper.mobile_path_task()
    weights = Weights(
        Qv=1.0, Qa=0.5, Qq=0.05, Qe=100.0, Rq=0.1, Re=1000.0, q_theta=0.0, r_theta=0.0
    )
    settings = ObstacleSettings(mode=mode, slots=len(paper.MOBILE_OBSTACLES))
    kw = {"horizon": 4, "weights": weights, "obstacles": settings}
    tr_path = transcribe(Problem(robot, path, **kw))
    tr_pose = transcribe(Problem(robot, PoseTarget(path.pose(THETA0)), **kw))
    n, N = robot.n_joints, 4

    rng = np.random.default_rng(0)
    qs = paper.MOBILE_Q0 + 0.1 * rng.standard_normal((N + 1, n))
    vs = 0.3 * rng.standard_normal((N + 1, n))  # v_{k−1} in x_k
    dvs = 0.1 * rng.standard_normal((N, n))
    slack = 0.01 * rng.random(N + 1)

    def fill(tr: Transcription, with_theta: bool) -> np.ndarray:
        w = np.zeros(tr.n_w)
        for k in range(N + 1):
            x = [qs[k], vs[k], [THETA0] if with_theta else [], [slack[k]] if tr.has_slack else []]
            w[tr.x_idx[k]] = np.concatenate(x)
            if k < N:
                u = [dvs[k], [0.0] if with_theta else [], [slack[k + 1]] if tr.has_slack else []]
                w[tr.u_idx[k]] = np.concatenate(u)
        return w

    obstacles = Obstacles(paper.MOBILE_OBSTACLES)
    ps = []
    for tr in (tr_path, tr_pose):
        p = np.zeros(tr.params.size)
        refs = None if tr is tr_path else [path.pose(THETA0)] * N
        ps.append(tr.pack_params(p, home=robot.home, refs=refs, obstacles=obstacles))
    r_path, g_path = _evaluate(tr_path, fill(tr_path, True), ps[0])
    r_pose, g_pose = _evaluate(tr_pose, fill(tr_pose, False), ps[1])

    assert {"velocity", "acceleration"} <= set(tr_pose.terms)
    for name, rows in tr_pose.terms.items():
        np.testing.assert_allclose(r_path[tr_path.terms[name]], r_pose[rows], atol=1e-12)
    assert set(tr_path.terms) == set(tr_pose.terms)  # progress weights off: nothing extra
    # Constraints: the path adds one θ row per stage's dynamics; the rest is identical.
    nx_path, nx_pose = tr_path.nx, tr_pose.nx
    assert nx_path == nx_pose + 1
    keep = np.ones(len(g_path), dtype=bool)
    for rows in tr_path.dyn_rows:
        keep[rows[2 * n]] = False  # θ_{k+1} − θ_k − Ts·v_θ, after the q and v rows
    np.testing.assert_allclose(g_path[keep], g_pose, atol=1e-12)
    np.testing.assert_allclose(tr_path.lbg[keep], tr_pose.lbg)
    np.testing.assert_allclose(tr_path.ubg[keep], tr_pose.ubg)
