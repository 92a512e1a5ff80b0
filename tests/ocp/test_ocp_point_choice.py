"""A cloud's obstacle slots chosen in C (ocp/point_choice.py) are each test point's k nearest
points over the plan, as a brute-force NumPy choice finds them, and its missed() decision is
the controller's: the slots changed along the new plan and the plan comes nearer to a new one
than its minimum distance (twice it in the cost modes)."""

from __future__ import annotations

import numpy as np
import pytest

from cnmpc.control.controller import _points_at
from cnmpc.control.slot_check import SLOT_BARRIER_CLEARANCE
from cnmpc.ocp import transcribe
from cnmpc.ocp.obstacles import Obstacles
from cnmpc.ocp.point_choice import PointChoice, library, point_choice
from cnmpc.scenarios import get_scenario
from cnmpc.solvers.codegen import CodegenOptions

pytestmark = pytest.mark.skipif(library() is None, reason="needs a C compiler")

RNG = np.random.default_rng(5)
TOL = 1e-6


def _choice(name: str, barrier: float = 0.0):
    pb = get_scenario(name).problem
    tr = transcribe(pb)
    fun, entry = _points_at(pb, CodegenOptions())
    d_min = np.array([tp.d_min for tp in pb.test_points])
    block = np.zeros(tr.params.n_points * tr.params.slots * 7)
    return tr, fun, d_min, point_choice(entry, tr, d_min, barrier, TOL, block)


def _along(fun, Q: np.ndarray) -> np.ndarray:
    """The test points (h, nR, 3) along Q, from CasADi's function."""
    return np.stack([np.array(fun(q)).T for q in Q])


def _slots(P: np.ndarray, obs: Obstacles, k: int, dt: float) -> np.ndarray:
    """Brute force: each test point's k points of smallest squared distance over the stages,
    ties by index, as (nR, k, 7) slot rows."""
    s = dt * np.arange(len(P))[:, None, None]
    vel = np.zeros_like(obs.points) if obs.velocities is None else obs.velocities
    at = obs.points[None] + s * vel[None]  # (h, m, 3)
    d2 = ((P[:, :, None, :] - at[:, None, :, :]) ** 2).sum(axis=-1).min(axis=0)  # (nR, m)
    idx = np.argsort(d2, axis=1, kind="stable")[:, :k]
    return np.concatenate([obs.points[idx], vel[idx], np.ones((*idx.shape, 1))], axis=-1)


def _clear(P: np.ndarray, slots: np.ndarray, d_min: np.ndarray, dt: float, barrier: float):
    s = dt * np.arange(len(P))[:, None, None, None]
    o = slots[None, :, :, 0:3] + s * slots[None, :, :, 3:6]
    d = np.linalg.norm(P[:, :, None, :] - o, axis=-1) - (1.0 + barrier) * d_min[None, :, None]
    return d.min() >= -TOL


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return all({tuple(r) for r in x} == {tuple(r) for r in y} for x, y in zip(a, b, strict=True))


def _cloud(P: np.ndarray, m: int, moving: bool, far: bool) -> Obstacles:
    """m points scattered by 0.1 m about test points along a plan (h, nR, 3), or by 0.5 m
    about points 3 m above them."""
    centres = P.reshape(-1, 3) + (np.array([0.0, 0.0, 3.0]) if far else 0.0)
    spread = 0.5 if far else 0.1
    pts = centres[RNG.integers(len(centres), size=m)] + RNG.normal(0.0, spread, (m, 3))
    return Obstacles(pts, RNG.normal(0.0, 0.2, (m, 3)) if moving else None)


@pytest.mark.parametrize(
    ("name", "m", "moving", "barrier"),
    [
        ("fixed-pose-obstacles", 16, False, 0.0),
        ("mobile-trajectory-constrained", 400, True, 0.0),
        ("mobile-trajectory-cost", 60, False, SLOT_BARRIER_CLEARANCE),
    ],
)
def test_the_choice_and_the_check_are_numpys_on_random_plans(name, m, moving, barrier):
    """Random plans around home and random clouds about them, static and moving: the packed slots, then the check along a second plan and what it leaves packed."""
    tr, fun, d_min, choice = _choice(name, barrier)
    robot, k, dt = tr.problem.robot, tr.params.slots, tr.problem.Ts
    assert choice is not None
    misses = kept = 0
    for trial in range(40):
        Q = robot.home + 0.05 * RNG.normal(0.0, 1.0, (tr.N + 1, robot.n_joints)).cumsum(axis=0)
        P0 = _along(fun, Q)
        obs = _cloud(P0, m, moving, far=trial % 2 == 1)
        choice.set_points(obs)
        choice.pack(Q)
        want = _slots(P0, obs, k, dt)
        assert np.array_equal(choice.block.reshape(want.shape), want)
        later = Q + RNG.normal(0.0, 0.2, Q.shape)
        P = _along(fun, later)
        fresh = _slots(P, obs, k, dt)
        missed = not _same(want, fresh) and not _clear(P, fresh, d_min, dt, barrier)
        assert choice.missed(later) is missed
        kept_now = want if missed else fresh  # a miss leaves the slots solved with
        assert np.array_equal(choice.block.reshape(want.shape), kept_now)
        if missed:  # to solve again with the slots chosen along the new plan
            choice.keep()
            assert np.array_equal(choice.block.reshape(want.shape), fresh)
        misses += missed
        kept += not missed and not _same(want, fresh)
    assert 0 < misses < 40  # both answers were asked for
    assert kept > 0 or barrier  # and changed slots that the plan keeps clear of


def test_clouds_that_grow_shrink_and_start_moving_are_each_chosen_from():
    """One choice fed clouds of 7 to 300 points, with and without velocities, in an order that
    outgrows its buffers twice: each packs the brute-force slots of its own points, which it
    copied (changing the caller's arrays after set_points changes nothing)."""
    tr, fun, _, choice = _choice("mobile-trajectory-constrained")
    robot, k, dt = tr.problem.robot, tr.params.slots, tr.problem.Ts
    for m, moving in [(7, False), (40, True), (12, True), (300, False), (9, True), (120, False)]:
        Q = robot.home + 0.05 * RNG.normal(0.0, 1.0, (tr.N + 1, robot.n_joints)).cumsum(axis=0)
        P = _along(fun, Q)
        obs = _cloud(P, m, moving, far=False)
        want = _slots(P, obs, k, dt)
        choice.set_points(obs)
        obs.points[:] += 10.0  # the caller's arrays, reused after the call
        if moving:
            obs.velocities[:] = 0.0
        choice.pack(Q)
        assert np.array_equal(choice.block.reshape(want.shape), want), (m, moving)


def test_the_same_points_in_another_order_are_the_same_slots():
    """A plan that changes no test point's nearest points (only, maybe, their order) is not
    checked further: missed() keeps the slots, even where the plan is inside d_min."""
    tr, fun, _, choice = _choice("fixed-pose-obstacles")
    Q = np.tile(tr.problem.robot.home, (tr.N + 1, 1))
    P = _along(fun, Q)
    near = P[0, 0] + np.array([[0.01, 0.0, 0.0]])  # inside every test point's d_min of it
    obs = Obstacles(np.vstack([near, near + 0.001 * np.arange(1, 8)[:, None]]))
    choice.set_points(obs)
    choice.pack(Q)
    assert choice.missed(Q) is False


def test_nothing_to_choose_gives_no_choice():
    """No obstacle slots (no points in the OCP), or the kinematics interpreted."""
    pb = get_scenario("fixed-pose").problem
    _, entry = _points_at(pb, CodegenOptions())
    assert point_choice(entry, transcribe(pb), np.zeros(0), 0.0, TOL, np.zeros(0)) is None
    tr, _, d_min, _ = _choice("fixed-pose-obstacles")
    block = np.zeros(tr.params.n_points * tr.params.slots * 7)
    assert point_choice(None, tr, d_min, 0.0, TOL, block) is None


def test_bad_blocks_and_too_few_points_are_refused():
    tr, _, d_min, choice = _choice("fixed-pose-obstacles")
    with pytest.raises(ValueError, match="contiguous"):
        PointChoice(choice._keep[0], tr, d_min, 0.0, TOL, np.zeros(3), library(), choice._keep[2])
    with pytest.raises(ValueError, match="6 obstacle points for 6 slots"):
        choice.set_points(Obstacles(np.ones((6, 3))))
