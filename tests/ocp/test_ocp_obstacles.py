"""Tests of cnmpc.ocp.obstacles: Obstacles, nearest_slots, and how pack_params uses them."""

from __future__ import annotations

import numpy as np
import pytest

from cnmpc import ObstacleMode, Obstacles, ObstacleSettings, PoseTarget, Problem
from cnmpc.errors import InputError
from cnmpc.ocp.obstacles import nearest_slots, slot_clearances, write_slots
from cnmpc.ocp.transcription import FAR_AWAY, transcribe
from cnmpc.robots import lwr4
from cnmpc.tasks import Pose


# -- Obstacles -----------------------------------------------------------------------------------
def test_obstacles_accepts_points_and_velocities():
    rng = np.random.default_rng(0)
    pts, vel = rng.normal(size=(5, 3)), rng.normal(size=(5, 3))
    obs = Obstacles(pts.tolist(), vel.tolist())
    assert len(obs) == 5
    np.testing.assert_array_equal(obs.points, pts)
    np.testing.assert_array_equal(obs.velocities, vel)
    np.testing.assert_allclose(obs.at(0.3), pts + 0.3 * vel)
    static = Obstacles(pts)
    assert static.velocities is None
    np.testing.assert_array_equal(static.at(2.0), pts)


@pytest.mark.parametrize("empty", [[], np.zeros((0, 3)), np.zeros(0), ()])
def test_obstacles_empty_is_ok(empty):
    obs = Obstacles(empty)
    assert len(obs) == 0
    assert obs.points.shape == (0, 3)


def test_obstacles_coerce():
    assert len(Obstacles.coerce(None)) == 0
    obs = Obstacles(np.ones((2, 3)))
    assert Obstacles.coerce(obs) is obs
    np.testing.assert_array_equal(Obstacles.coerce([[1, 2, 3]]).points, [[1.0, 2.0, 3.0]])
    with pytest.raises(InputError, match="obstacles"):
        Obstacles.coerce([[1, 2]])


@pytest.mark.parametrize(
    "points",
    [
        [[0.0, np.nan, 0.0]],
        [[np.inf, 0.0, 0.0], [0.0, 0.0, 0.0]],
        np.zeros((3, 2)),
        np.zeros(3),
        np.zeros((2, 3, 1)),
        "points",
        [[1.0, "a", 2.0]],
    ],
)
def test_obstacles_invalid_points_raise(points):
    with pytest.raises(InputError, match="obstacles"):
        Obstacles(points)


def test_obstacles_invalid_velocities_raise():
    pts = np.zeros((3, 3))
    with pytest.raises(InputError, match="one row per point"):
        Obstacles(pts, np.zeros((2, 3)))
    with pytest.raises(InputError, match="obstacle velocities"):
        Obstacles(pts, np.zeros((3, 2)))
    with pytest.raises(InputError, match="obstacle velocities must be finite"):
        Obstacles(pts, np.full((3, 3), np.nan))


# -- nearest_slots -------------------------------------------------------------------------------
def _brute_force(robot_points, points, k):
    """For each test point, the indices of its k nearest obstacles by min over the horizon."""
    h, n_r, _ = robot_points.shape
    out = []
    for i in range(n_r):
        d = [min(np.linalg.norm(robot_points[t, i] - o) for t in range(h)) for o in points]
        out.append(np.argsort(d)[:k])
    return out


@pytest.mark.parametrize(("h", "n_r", "m", "k"), [(1, 4, 20, 3), (6, 3, 15, 5), (11, 10, 40, 6)])
def test_nearest_slots_picks_k_nearest(h, n_r, m, k):
    rng = np.random.default_rng(h + m)
    robot_points = rng.normal(size=(h, n_r, 3))
    points, vel = rng.normal(size=(m, 3)) * 2, rng.normal(size=(m, 3))
    pos, v, active = nearest_slots(robot_points, Obstacles(points, vel), k)
    assert pos.shape == v.shape == (n_r, k, 3)
    assert active.shape == (n_r, k)
    np.testing.assert_array_equal(active, 1.0)
    for i, idx in enumerate(_brute_force(robot_points, points, k)):
        # Same set of points (slot order is free), each with its own velocity.
        chosen = {tuple(p) for p in pos[i]}
        assert chosen == {tuple(points[j]) for j in idx}
        for slot in range(k):
            j = int(np.flatnonzero((points == pos[i, slot]).all(axis=1))[0])
            np.testing.assert_array_equal(v[i, slot], vel[j])


def test_nearest_slots_uses_min_over_horizon():
    # One test point that moves from the origin to x = 10 over the horizon. Obstacle B is near
    # its end position only: it must win over A, which is moderately near the start.
    robot_points = np.array([[[0.0, 0, 0]], [[5.0, 0, 0]], [[10.0, 0, 0]]])
    a, b, c = [0.0, 2.0, 0], [10.0, 0.5, 0], [0.0, 3.0, 0]
    pos, _, _ = nearest_slots(robot_points, Obstacles(np.array([a, c, b])), 2)
    assert {tuple(p) for p in pos[0]} == {tuple(a), tuple(b)}
    # Only the final instant: b is the nearest.
    pos, _, _ = nearest_slots(robot_points[-1:], Obstacles(np.array([a, c, b])), 1)
    np.testing.assert_array_equal(pos[0, 0], b)


def test_nearest_slots_fewer_obstacles_than_slots():
    rng = np.random.default_rng(5)
    robot_points = rng.normal(size=(4, 3, 3))
    points, vel = rng.normal(size=(2, 3)), rng.normal(size=(2, 3))
    pos, v, active = nearest_slots(robot_points, Obstacles(points, vel), 5)
    np.testing.assert_array_equal(active, np.tile([1.0, 1, 0, 0, 0], (3, 1)))
    for i in range(3):
        assert {tuple(p) for p in pos[i, :2]} == {tuple(p) for p in points}
        for slot in range(2):
            j = int(np.flatnonzero((points == pos[i, slot]).all(axis=1))[0])
            np.testing.assert_array_equal(v[i, slot], vel[j])
    # Static obstacles: zero velocity.
    _, v, _ = nearest_slots(robot_points, Obstacles(points), 5)
    np.testing.assert_array_equal(v, 0.0)
    # No obstacles: nothing active.
    _, _, active = nearest_slots(robot_points, Obstacles(np.zeros((0, 3))), 5)
    np.testing.assert_array_equal(active, 0.0)


def test_nearest_slots_exactly_k_obstacles():
    rng = np.random.default_rng(6)
    robot_points = rng.normal(size=(2, 2, 3))
    points = rng.normal(size=(4, 3))
    pos, _, active = nearest_slots(robot_points, Obstacles(points), 4)
    np.testing.assert_array_equal(active, 1.0)
    for i in range(2):
        assert {tuple(p) for p in pos[i]} == {tuple(p) for p in points}


@pytest.mark.parametrize("m", [0, 2, 4, 25])
@pytest.mark.parametrize("moving", [False, True])
def test_write_slots_fills_every_field_in_place(m: int, moving: bool) -> None:
    """Every field written (the block starts as NaN): the k nearest points over the horizon
    (all of them when m ≤ k, in order), their velocities, 1.0; unused slots parked at
    ``far``, static and inactive."""
    rng = np.random.default_rng(m + moving)
    k, robot_points = 4, rng.normal(size=(3, 5, 3))
    points, vel = rng.normal(size=(m, 3)) * 2, rng.normal(size=(m, 3))
    block = np.full((5, k, 7), np.nan)
    write_slots(block, robot_points, Obstacles(points, vel if moving else None), far=FAR_AWAY)
    used = min(m, k)
    np.testing.assert_array_equal(block[:, :used, 6], 1.0)
    np.testing.assert_array_equal(block[:, used:, 6], 0.0)
    np.testing.assert_array_equal(block[:, used:, 0:3], FAR_AWAY)
    np.testing.assert_array_equal(block[:, used:, 3:6], 0.0)
    nearest = _brute_force(robot_points, points, k) if m > k else [np.arange(m)] * 5
    for i, idx in enumerate(nearest):
        assert {tuple(p) for p in block[i, :used, :3]} == {tuple(points[j]) for j in idx}
        order = [int(np.flatnonzero((points == p).all(axis=1))[0]) for p in block[i, :used, :3]]
        np.testing.assert_array_equal(block[i, :used, 3:6], vel[order] if moving else 0.0)


# -- pack_params ---------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def small_transcription():
    robot = lwr4()
    pb = Problem(
        robot,
        PoseTarget(Pose(np.array([0.4, 0.0, 0.6]), np.eye(3))),
        horizon=2,
        obstacles=ObstacleSettings(mode=ObstacleMode.COST, slots=3),
    )
    return transcribe(pb)


def test_pack_params_parks_inactive_slots_far_away(small_transcription):
    tr = small_transcription
    lay = tr.params
    n_r, K = lay.n_points, lay.slots
    assert (n_r, K) == (8, 3)
    pts = np.array([[0.5, 0.1, 0.4], [-0.2, 0.3, 0.9]])
    vel = np.array([[0.1, 0.0, 0.0], [0.0, -0.2, 0.05]])
    out = np.full(lay.size, np.nan)
    robot = tr.problem.robot
    refs = [Pose(np.array([0.4, 0.0, 0.6]), np.eye(3))] * tr.N
    tr.pack_params(
        out,
        home=robot.home,
        refs=refs,
        obstacles=Obstacles(pts, vel),
        predicted_points=np.zeros((tr.N + 1, n_r, 3)),
    )
    assert np.all(np.isfinite(out))
    np.testing.assert_array_equal(out[lay.home], robot.home)
    block = out[lay.obstacles].reshape(n_r, K, 7)
    for i in range(n_r):
        assert {tuple(p) for p in block[i, :2, :3]} == {tuple(p) for p in pts}
        for slot in range(2):
            j = int(np.flatnonzero((pts == block[i, slot, :3]).all(axis=1))[0])
            np.testing.assert_array_equal(block[i, slot, 3:6], vel[j])
        np.testing.assert_array_equal(block[i, :2, 6], 1.0)
        # The unused slot: inactive, parked far from anything, static.
        np.testing.assert_array_equal(block[i, 2, :3], FAR_AWAY)
        np.testing.assert_array_equal(block[i, 2, 3:6], 0.0)
        assert block[i, 2, 6] == 0.0
        assert np.linalg.norm(block[i, 2, :3]) > 100.0
    # With no obstacles every slot is parked.
    tr.pack_params(
        out,
        home=robot.home,
        refs=refs,
        obstacles=None,
        predicted_points=np.zeros((tr.N + 1, n_r, 3)),
    )
    block = out[lay.obstacles].reshape(n_r, K, 7)
    np.testing.assert_array_equal(block[..., :3], FAR_AWAY)
    np.testing.assert_array_equal(block[..., 6], 0.0)


def test_obstacles_empty_points_with_empty_velocities():
    obs = Obstacles([], [])
    assert len(obs) == 0
    assert obs.velocities.shape == (0, 3)


def test_no_point_slots_give_no_point_rows_and_refuse_points() -> None:
    """``slots = 0``: a controller for primitives or self-collision alone has no obstacle-point
    rows (54 per stage on the Panda otherwise), and a step given points is an error, not a
    silent ignore."""
    from cnmpc import Controller

    robot = lwr4()
    target = PoseTarget(Pose(np.array([0.4, 0.0, 0.6]), np.eye(3)))

    def problem(slots: int) -> Problem:
        settings = ObstacleSettings(mode=ObstacleMode.CONSTRAINT, slots=slots)
        return Problem(robot=robot, task=target, horizon=3, obstacles=settings)

    with_points, without = transcribe(problem(2)), transcribe(problem(0))
    n_r = len(problem(2).test_points)
    assert with_points.params.n_points == n_r and without.params.n_points == 0
    assert with_points.ng[1] - without.ng[1] == n_r * 2  # the sphere-pair rows remain
    ctl = Controller(problem(0), solver="rti")
    assert ctl.step(np.zeros(7), obstacles=None).ok
    with pytest.raises(
        InputError, match=r"takes no obstacle points \(obstacles.slots = 0\), got 1"
    ):
        ctl.step(np.zeros(7), obstacles=[[0.3, 0.3, 0.3]])
    with pytest.raises(InputError, match=r"obstacles.slots.*\[0, 1000\].*-1"):
        ObstacleSettings(slots=-1)


# -- slot_clearances -----------------------------------------------------------------------------
def test_slot_clearances_are_the_ocps_point_rows() -> None:
    """Along a random plan, ``slot_clearances`` gives the distances that the OCP's rows (37),
    ``‖p − o‖² − d_min² ≥ 0`` with the slack at 0, hold at stages 1..N, moving points
    included."""
    import casadi as cs

    robot = lwr4()
    settings = ObstacleSettings(mode=ObstacleMode.CONSTRAINT, slots=3, self_collision=False)
    target = PoseTarget(Pose(np.array([0.4, 0.0, 0.6]), np.eye(3)))
    pb = Problem(robot=robot, task=target, horizon=4, obstacles=settings)
    tr = transcribe(pb)
    rng = np.random.default_rng(4)
    w = rng.normal(size=tr.n_w) * 0.5
    w[[tr.x_idx[k][tr.stage.slack] for k in range(tr.N + 1)]] = 0.0
    Q = np.stack([w[tr.x_idx[k][tr.stage.q]] for k in range(tr.N + 1)])
    plan = np.stack([robot.test_point_positions(q, pb.test_points) for q in Q])
    obs = Obstacles(rng.normal(size=(12, 3)), rng.normal(size=(12, 3)) * 0.3)
    p = tr.pack_params(
        np.zeros(tr.params.size),
        home=robot.home,
        refs=[pb.task.reference(0.0)] * tr.N,
        obstacles=obs,
        predicted_points=plan,
    )
    slots = p[tr.params.obstacles].reshape(tr.params.n_points, tr.params.slots, 7)
    d_min = np.array([tp.d_min for tp in pb.test_points])
    got = slot_clearances(plan, slots, d_min, pb.Ts)
    assert got.shape == (tr.N + 1, len(d_min), 3)
    g = np.asarray(cs.Function("g", [tr.w, tr.p], [tr.g])(w, p)).ravel()
    for k in range(1, tr.N + 1):
        rows = g[tr.path_rows[k]].reshape(len(d_min), 3)  # (i, slot), as transcribed
        np.testing.assert_allclose(
            got[k], np.sqrt(rows + d_min[:, None] ** 2) - d_min[:, None], rtol=0, atol=1e-12
        )
