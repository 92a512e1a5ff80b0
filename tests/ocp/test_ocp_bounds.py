"""Transcription.bounds, the velocities and the hold guess against their stage-by-stage forms
(computed as before the cached index arrays and the joint return of both sides at once)."""

from __future__ import annotations

import numpy as np
import pytest

from cnmpc.ocp.transcription import BRAKE_SLACK, PLAN_DV_FRACTION, Transcription


def _return_loop(tr: Transcription, q0: np.ndarray, v0: np.ndarray, v_in: np.ndarray):
    Ts, rate = tr.problem.Ts, PLAN_DV_FRACTION * tr.dv_max
    q, v_prev, out = q0.copy(), v0.copy(), []
    for k in range(tr.N):
        d = v0 - v_in
        v_k = v_in + np.sign(d) * np.maximum(np.abs(d) - (k + 1) * rate, 0.0)
        q = q + 0.5 * Ts * (v_prev + v_k)
        out.append(q)
        v_prev = v_k
    return np.array(out)


@pytest.mark.parametrize("name", ["fixed-pose", "mobile-path-constrained", "panda-self-collision"])
def test_bounds_match_the_stage_loop(name: str, first_step) -> None:
    tr = first_step(name)[0]
    robot, st = tr.problem.robot, tr.stage
    n = robot.n_joints
    rng = np.random.default_rng(0)
    for _ in range(10):
        lo_q = np.where(np.isfinite(robot.q_min), robot.q_min, -3.0)
        hi_q = np.where(np.isfinite(robot.q_max), robot.q_max, 3.0)
        q0 = lo_q + rng.uniform(-0.1, 1.1, n) * (hi_q - lo_q)  # some outside the limits
        v0 = rng.uniform(-1.0, 1.0, n) * robot.v_max
        theta0 = float(rng.uniform(0.0, 1.0))
        lbw, ubw = tr.bounds(q0, theta0, v0)
        half = 0.5 * robot.v_max
        lo = np.minimum(robot.q_min, _return_loop(tr, q0, v0, half) - BRAKE_SLACK)
        hi = np.maximum(robot.q_max, _return_loop(tr, q0, v0, -half) + BRAKE_SLACK)
        for k in range(1, tr.N + 1):
            np.testing.assert_allclose(lbw[tr.x_idx[k][st.q]], lo[k - 1], rtol=0, atol=1e-12)
            np.testing.assert_allclose(ubw[tr.x_idx[k][st.q]], hi[k - 1], rtol=0, atol=1e-12)
        x0 = tr.x_idx[0]
        np.testing.assert_array_equal(lbw[x0[st.q]], q0)
        np.testing.assert_array_equal(ubw[x0[st.v]], v0)
        w = rng.normal(size=tr.n_w)
        V = tr.velocities(w)
        for k in range(tr.N):
            np.testing.assert_array_equal(V[k], w[tr.x_idx[k + 1][st.v]])
    held = tr.hold(q0, theta0, v0)
    np.testing.assert_array_equal(held[tr.x_idx[0][st.v]], v0)
    for k in range(1, tr.N + 1):
        np.testing.assert_array_equal(held[tr.x_idx[k][st.q]], q0)
        np.testing.assert_array_equal(held[tr.x_idx[k][st.v]], 0.0)
