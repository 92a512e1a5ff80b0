"""Shared checks of the scenario-file tests: two scenarios that build the same problem."""

from __future__ import annotations

from collections.abc import Callable

import casadi as cs
import numpy as np
import pytest

from cnmpc.ocp.transcription import Transcription, transcribe
from cnmpc.scenarios import Scenario
from cnmpc.tasks import Path


def _nlp_values(sc: Scenario, tr: Transcription, seed: int) -> tuple[np.ndarray, ...]:
    """Residual and constraints at a random point (w, p) of the seed, and the bounds."""
    rng = np.random.default_rng(seed)
    w = rng.uniform(-1.0, 1.0, tr.w.numel())
    p = rng.uniform(-1.0, 1.0, tr.p.numel())
    f = cs.Function("nlp", [tr.w, tr.p], [tr.residual, tr.g])
    r, g = (np.array(v).ravel() for v in f(w, p))
    lbw, ubw = tr.bounds(sc.q0, sc.problem.task.theta_min if sc.problem.is_path else 0.0)
    return r, g, tr.lbg, tr.ubg, lbw, ubw, tr.linear_cost


def assert_same_scenario(a: Scenario, *others: Scenario, seed: int = 0, rtol: float = 1e-7) -> None:
    """Each of ``others`` is ``a``: same transcription residual and constraints at a random
    point, same bounds, same references over time, same obstacles, start, duration and
    tolerances."""
    tr_a = transcribe(a.problem)
    values_a = _nlp_values(a, tr_a, seed)
    for b in others:
        _same(a, tr_a, values_a, b, seed, rtol)


def _same(
    a: Scenario,
    tr_a: Transcription,
    values_a: tuple[np.ndarray, ...],
    b: Scenario,
    seed: int,
    rtol: float,
) -> None:
    tr_b = transcribe(b.problem)
    assert (tr_a.n_w, tr_a.p.numel(), tr_a.n_g) == (tr_b.n_w, tr_b.p.numel(), tr_b.n_g)
    for x, y, name in zip(
        values_a,
        _nlp_values(b, tr_b, seed),
        ("residual", "g", "lbg", "ubg", "lbw", "ubw", "linear cost"),
        strict=True,
    ):
        assert x.shape == y.shape, name
        np.testing.assert_allclose(x, y, rtol=rtol, atol=1e-9, err_msg=name)
    pa, pb = a.problem, b.problem
    assert (pa.Ts, pa.horizon, pa.obstacles.mode) == (pb.Ts, pb.horizon, pb.obstacles.mode)
    assert (pa.v_theta_min, pa.v_theta_max) == (pb.v_theta_min, pb.v_theta_max)
    np.testing.assert_allclose(a.q0, b.q0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(pa.robot.home, pb.robot.home, atol=1e-12)
    assert (a.duration, a.position_tol, a.orientation_tol, a.steps) == (
        b.duration,
        b.position_tol,
        b.orientation_tol,
        b.steps,
    )
    task_a, task_b = pa.task, pb.task
    assert type(task_a) is type(task_b)
    if isinstance(task_a, Path):
        assert task_a.theta_max == pytest.approx(task_b.theta_max, rel=rtol)
    else:
        for t in np.linspace(0.0, a.duration, 23):
            ra, rb = task_a.reference(t), task_b.reference(t)
            np.testing.assert_allclose(ra.p, rb.p, atol=1e-9, err_msg=f"reference at {t} s")
            np.testing.assert_allclose(ra.R, rb.R, atol=1e-9, err_msg=f"reference at {t} s")
    assert (a.obstacles is None) == (b.obstacles is None)
    if a.obstacles is not None:
        for t in (0.0, 1.0, a.duration):
            oa, ob = a.obstacles(t), b.obstacles(t)
            np.testing.assert_allclose(oa.points, ob.points, atol=1e-12)
            va = np.zeros_like(oa.points) if oa.velocities is None else oa.velocities
            vb = np.zeros_like(ob.points) if ob.velocities is None else ob.velocities
            np.testing.assert_allclose(va, vb, atol=1e-12)


@pytest.fixture
def same_scenario() -> Callable[..., None]:
    """:func:`assert_same_scenario`, for tests."""
    return assert_same_scenario
