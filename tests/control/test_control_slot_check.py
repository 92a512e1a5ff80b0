"""Whether a solved plan needs a second solve with the slots chosen along it: a cloud's new
nearest points in the plan's way (against distances computed here), sphere pairs left out
that the plan violates (against CollisionSlots.missed), and the same points in another order
as the same slots."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cnmpc.control import Controller
from cnmpc.control.slot_check import SLOT_BARRIER_CLEARANCE, SlotCheck, same_slots
from cnmpc.ocp.obstacles import ObstacleMode, Obstacles
from cnmpc.scenarios import get_scenario

RNG = np.random.default_rng(3)


def _check(name: str, **obstacle_changes: object) -> tuple[SlotCheck, Controller]:
    """A scenario's controller (ipopt: the Python path chooses the slots) and its check."""
    pb = get_scenario(name).problem
    if obstacle_changes:
        pb = dataclasses.replace(
            pb, obstacles=dataclasses.replace(pb.obstacles, **obstacle_changes)
        )
    ctl = Controller(pb, "ipopt")
    return ctl._slots, ctl


def _plan(ctl: Controller, Q: np.ndarray) -> np.ndarray:
    """A ``w`` whose joints at stages 0..N are the rows of ``Q``."""
    tr = ctl.transcription
    w = tr.hold(Q[0])
    w[np.stack(tr.x_idx)[:, : Q.shape[1]]] = Q
    return w


def test_the_same_points_in_another_order_are_the_same_slots() -> None:
    block = RNG.normal(size=(3, 4, 7))
    shuffled = block[:, ::-1].copy()
    assert same_slots(block.ravel(), shuffled.ravel(), 3)
    other = block.copy()
    other[1, 2, 0] += 1e-9  # one coordinate of one point
    assert not same_slots(block.ravel(), other.ravel(), 3)


@pytest.mark.parametrize("mode", [ObstacleMode.CONSTRAINT, ObstacleMode.BOTH])
def test_a_new_nearest_point_needs_a_second_solve_only_in_the_plans_way(mode) -> None:
    """Slots packed with a far cluster; then one more point near the plan, at distances
    around the minimum distances. The check says "solve again" exactly where some test point
    comes nearer to the new point than d_min (constraint mode), or than
    (1 + SLOT_BARRIER_CLEARANCE)·d_min where the barrier pulls (cost modes)."""
    check, ctl = _check("fixed-pose-obstacles", mode=mode)
    tr, q0 = ctl.transcription, ctl.robot.home
    Q = q0 + np.linspace(0.0, 0.3, tr.N + 1)[:, None] * np.ones(len(q0))  # a moving plan
    w = _plan(ctl, Q)
    P = check.points(w)  # (N+1, nR, 3) [m]
    d_min = np.array([tp.d_min for tp in tr.problem.test_points])
    far = Obstacles(P[0, 0] + np.array([5.0, 0.0, 0.0]) + 0.01 * RNG.normal(size=(12, 3)))
    p = ctl._p
    tr.pack_params(p, home=q0, obstacles=far, predicted_points=P)
    assert not check.changed(w, far, None, points_slotted=True)  # the same slots

    need = 1.0 + (SLOT_BARRIER_CLEARANCE if mode.cost else 0.0)
    verdicts = []
    out = P[tr.N // 2, 0] - P.reshape(-1, 3).mean(axis=0)  # away from the whole plan
    out /= np.linalg.norm(out)
    for s in np.linspace(0.5, 8.0, 16):
        new = P[tr.N // 2, 0] + s * d_min[0] * out
        obs = Obstacles(np.vstack([far.points, new]))
        tr.pack_params(p, home=q0, obstacles=far, predicted_points=P)
        again = check.changed(w, obs, None, points_slotted=True)
        gaps = np.linalg.norm(P - new, axis=2) - need * d_min  # every stage, every test point
        assert again is bool(gaps.min() < 0.0), s
        slots = p[tr.params.obstacles].reshape(tr.params.n_points, -1, 7)
        assert np.any(np.all(slots[..., :3] == new, axis=-1))  # packed as a slot
        verdicts.append(again)
    assert any(verdicts) and not all(verdicts)


def test_a_left_out_pair_the_plan_violates_needs_a_second_solve() -> None:
    """panda-self-collision: random plans around home, the slots packed along one plan and
    checked along a later one, as CollisionSlots.missed decides; the slots along the later
    plan are packed where it missed."""
    check, ctl = _check("panda-self-collision")
    tr, robot = ctl.transcription, ctl.robot
    col, p = tr.collision, ctl._p
    assert check.predicts
    answers = []
    for _ in range(30):
        Q = robot.home + 0.15 * RNG.normal(size=(tr.N + 1, robot.n_joints)).cumsum(axis=0)
        tr.pack_params(p, home=robot.home, predicted_clearances=check.clearances(_plan(ctl, Q)))
        packed = p[tr.params.collision].copy()
        later = _plan(ctl, Q + RNG.normal(0.0, 0.3, Q.shape))
        want = col.missed(packed, check.clearances(later))
        assert check.changed(later, Obstacles(np.zeros((0, 3))), None, False) is want
        if want:
            chosen = col.pack(np.zeros(col.size), check.clearances(later))
            np.testing.assert_array_equal(p[tr.params.collision], chosen)
        answers.append(want)
    assert any(answers) and not all(answers)


def test_nothing_slotted_and_no_pairs_needs_no_second_solve() -> None:
    """fixed-pose-obstacles' two points fit its slots: nothing to choose again."""
    check, ctl = _check("fixed-pose-obstacles")
    w = _plan(ctl, np.tile(ctl.robot.home, (ctl.problem.horizon + 1, 1)))
    assert check.clearances(w) is None and not check.predicts
    before = ctl._p.copy()
    obs = Obstacles.coerce(get_scenario("fixed-pose-obstacles").obstacles(0.0))
    assert not check.changed(w, obs, None, points_slotted=False)
    np.testing.assert_array_equal(ctl._p, before)  # nothing packed
