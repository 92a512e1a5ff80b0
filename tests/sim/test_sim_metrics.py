"""metrics.json: "final" is the end of the run (after the last command); solve-time percentiles."""

from __future__ import annotations

import numpy as np

from cnmpc.experiment import run_scenario
from cnmpc.scenarios import get_scenario
from cnmpc.sim.log import RunLog
from cnmpc.sim.metrics import compute_metrics
from cnmpc.tasks.pose_error import orientation_error_angle


def test_final_is_the_state_after_the_last_command(tmp_path) -> None:
    sc = get_scenario("mobile-trajectory")
    res = run_scenario(sc, steps=4)
    log, pb = res.log, sc.problem
    # The kinematic plant integrates the stream once more, the ramp from the command before to
    # the last one: q_end = q[-1] + Ts·(v[-2] + v[-1])/2.
    np.testing.assert_allclose(
        log.q_end, log.q[-1] + pb.Ts * (log.v[-2] + log.v[-1]) / 2, atol=1e-12
    )
    T = pb.robot.fk(log.q_end)
    ref = pb.task.reference(log.t[-1] + pb.Ts)
    m = res.metrics
    assert np.isclose(m["position_error_m"]["final"], np.linalg.norm(T[:3, 3] - ref.p))
    assert np.isclose(
        m["orientation_error_rad"]["final"], orientation_error_angle(T[:3, :3], ref.R)
    )
    # The last logged row is one sample earlier, and differs: the robot is moving.
    last_row = np.linalg.norm(log.ee_p[-1] - log.ref_p[-1])
    assert not np.isclose(m["position_error_m"]["final"], last_row)
    # q_end survives save/load; a log without it (older files) ends at its last row.
    log.save(tmp_path / "log.npz")
    np.testing.assert_array_equal(RunLog.load(tmp_path / "log.npz").q_end, log.q_end)
    old = RunLog(**{**log.__dict__, "q_end": None})
    old.save(tmp_path / "old.npz")
    assert RunLog.load(tmp_path / "old.npz").q_end is None
    m_old = compute_metrics(old, sc, "ipopt")
    assert np.isclose(m_old["position_error_m"]["final"], last_row)


def test_solve_time_percentiles() -> None:
    sc = get_scenario("fixed-pose")
    res = run_scenario(sc, steps=12)
    st, ms = res.metrics["solve_time_ms"], res.log.solve_ms
    assert st["p99"] == np.percentile(ms, 99)
    assert st["median"] <= st["p95"] <= st["p99"] <= st["max"] == ms.max()
