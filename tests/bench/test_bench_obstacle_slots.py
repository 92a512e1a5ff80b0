"""Soundness of the K-nearest obstacle slots (``ocp.obstacles.nearest_slots``) against a brute
force over stages, with static and moving points, and its behaviour in closed loop with a
dense cloud."""

from __future__ import annotations

import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from cnmpc.bench import with_cloud
from cnmpc.bench.slots_timing import kdtree_slots
from cnmpc.experiment import run_scenario
from cnmpc.ocp.obstacles import Obstacles, nearest_slots
from cnmpc.scenarios import get_scenario
from cnmpc.sim.metrics import COLLISION_TOL

#: [m²] rounding of ‖a‖² + ‖b‖² − 2a·b against the direct norm: absolute in the squared
#: distance (a few ulps of ‖a‖² ≤ 100 m² here, ~1e-14 m²), so at contact it is ~1e-7 m of
#: distance (hypothesis found two points 3 and 5 nm from a test point, both at d² = 0).
TOL2 = 1e-12

coords = st.floats(-3.0, 3.0, allow_nan=False, allow_infinity=False)


@st.composite
def slot_problems(draw):
    h = draw(st.integers(1, 6))
    n_r = draw(st.integers(1, 4))
    m = draw(st.integers(2, 40))
    k = draw(st.integers(1, m - 1))  # more points than slots: a real choice
    robot = draw(arrays(float, (h, n_r, 3), elements=coords))
    points = draw(arrays(float, (m, 3), elements=coords))
    moving = draw(st.booleans())
    vel = draw(arrays(float, (m, 3), elements=st.floats(-1, 1))) if moving else None
    dt = draw(st.sampled_from([0.0, 0.1, 0.25])) if moving else 0.0
    return robot, Obstacles(points, vel), k, dt


def _stage_distances(robot, points, vel, dt):
    """‖p_i(s) − o_j(s)‖ (h, nR, m) by direct norms, points moved by s·dt·v."""
    h = robot.shape[0]
    obs = np.stack([points + s * dt * vel for s in range(h)])  # (h, m, 3)
    return np.linalg.norm(robot[:, :, None, :] - obs[:, None, :, :], axis=-1)


# Hypothesis's find: two points 3 and 5 nm from a test point, both at d² = 0 after rounding.
_NANOMETRES = (
    np.array([[[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]]),
    Obstacles(np.array([[2.7e-9, 2.7e-9, 2.7e-9], [0.0, 0.0, 2.7e-9]])),
    1,
    0.0,
)


@settings(max_examples=150, deadline=None)
@given(slot_problems())
@example(_NANOMETRES)
def test_slots_hold_every_point_within_the_kth_distance(problem):
    robot, obstacles, k, dt = problem
    pos, vel, active = nearest_slots(robot, obstacles, k, dt=dt)
    np.testing.assert_array_equal(active, 1.0)
    v_all = (
        np.zeros_like(obstacles.points) if obstacles.velocities is None else obstacles.velocities
    )
    dist = _stage_distances(robot, obstacles.points, v_all, dt)  # (h, nR, m)
    closest = dist.min(axis=0)  # (nR, m)
    for i in range(robot.shape[1]):
        # The slots' own distances, from the positions and velocities they hold.
        kth = _stage_distances(robot[:, i : i + 1], pos[i], vel[i], dt).min(axis=0).max()
        slots = {(*p, *v) for p, v in zip(pos[i], vel[i], strict=True)}
        pairs = [(*p, *v) for p, v in zip(obstacles.points, v_all, strict=True)]
        # Every slot is one of the points, with its own velocity.
        assert slots <= set(pairs)
        # Every point strictly within the k-th distance is in the slots...
        assert all(pairs[j] in slots for j in np.flatnonzero(closest[i] ** 2 < kth**2 - TOL2))
        # ...so a point left out is, at every stage, no nearer than the k-th at its closest.
        left_out = [j for j in range(len(pairs)) if pairs[j] not in slots]
        if left_out:
            assert dist[:, i, left_out].min() ** 2 >= kth**2 - TOL2
        # And the k-th is the k-th smallest over all points: these are the k nearest.
        assert kth**2 <= np.sort(closest[i])[k - 1] ** 2 + TOL2


def test_moving_points_are_compared_where_they_will_be():
    # A test point at rest at the origin; A is nearer now, B drives through it at stage 2.
    robot = np.zeros((3, 1, 3))
    a, b = [0.5, 0.0, 0.0], [2.0, 0.0, 0.0]
    obs = Obstacles(np.array([a, b]), np.array([[0.0, 0.0, 0.0], [-10.0, 0.0, 0.0]]))
    pos, _, _ = nearest_slots(robot, obs, 1, dt=0.1)
    np.testing.assert_array_equal(pos[0, 0], b)
    pos, _, _ = nearest_slots(robot, obs, 1)  # dt = 0: positions now
    np.testing.assert_array_equal(pos[0, 0], a)


def test_thousands_of_points_match_the_brute_force():
    rng = np.random.default_rng(3)
    robot = rng.normal(size=(81, 10, 3))
    obstacles = Obstacles(rng.normal(size=(3000, 3)) * 2.0)
    pos, _, _ = nearest_slots(robot, obstacles, 6)  # chunks over stages: 10 × 3000 × 81 > 2²¹
    d = _stage_distances(robot, obstacles.points, 0.0 * obstacles.points, 0.0).min(axis=0)
    for i in range(10):
        expect = {tuple(obstacles.points[j]) for j in np.argsort(d[i])[:6]}
        assert {tuple(p) for p in pos[i]} == expect


# -- closed loop ---------------------------------------------------------------------------------
def _dense_run(radius: float):
    scenario = with_cloud(get_scenario("fixed-pose-obstacles"), 400, radius=radius)
    assert scenario.problem.obstacles.slots < len(scenario.obstacles(0.0)) == 402
    return run_scenario(scenario, steps=25).metrics


def test_dense_cloud_closed_loop_has_no_collision():
    """400 points on 4 cm spheres around the two obstacle points, 6 slots per test point: the
    arm passes within 10 cm of the minimum distance and never inside it."""
    m = _dense_run(0.04)
    assert m["collision_steps"] == 0
    # The cloud was close enough to matter: the arm slides along an active constraint, met to
    # the solver's tolerance (collision_steps counts below −COLLISION_TOL).
    assert -COLLISION_TOL <= m["min_clearance_m"] < 0.1
    assert m["solver_failures"] == 0


def test_dense_cloud_cold_start_has_no_collision():
    """3 cm spheres: on the cold start the arm standing still gives all the tool's slots to the
    nearer sphere; the controller re-chooses them along the solved plan and solves again."""
    m = _dense_run(0.03)
    assert m["collision_steps"] == 0


def test_kdtree_reference_agrees_with_nearest_slots():
    """The benchmark's k-d tree method is an independent implementation of the same choice."""
    rng = np.random.default_rng(11)
    robot = rng.normal(size=(12, 5, 3))
    pts = rng.normal(size=(500, 3))
    pos, _, _ = nearest_slots(robot, Obstacles(pts), 4)
    idx = kdtree_slots(robot, pts, 4)
    for i in range(5):
        assert {tuple(p) for p in pos[i]} == {tuple(pts[j]) for j in idx[i]}


def test_a_second_solve_only_when_a_new_slot_is_in_the_plans_way(monkeypatch):
    """With a dense cloud the nearest few points of a cluster change nearly every step. The
    controller solves again only when the new slots hold a point the solved plan does not keep
    clear of (the cold start's sweep), and otherwise keeps the first solve."""
    from cnmpc.control.controller import Controller
    from cnmpc.control.slot_check import SlotCheck

    solves, verdicts = [], []
    solve, clear = Controller._solve, SlotCheck.clear_of

    def counted_solve(self, *args):
        solves.append(len(verdicts))
        return solve(self, *args)

    def recorded(self, plan_points):
        verdicts.append(clear(self, plan_points))
        return verdicts[-1]

    monkeypatch.setattr(Controller, "_solve", counted_solve)
    monkeypatch.setattr(SlotCheck, "clear_of", recorded)
    scenario = with_cloud(get_scenario("mobile-trajectory-constrained"), 400)
    m = run_scenario(scenario, "rti", steps=240).metrics
    assert m["collision_steps"] == 0
    assert verdicts.count(True) >= 10 and verdicts.count(False) >= 10  # both, often
    # One solve per step (and the warm-up), plus one per slot change in the plan's way.
    assert len(solves) == 241 + verdicts.count(False)
