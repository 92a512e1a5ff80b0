"""Self-collision and scene rows of the OCP (ocp/collision_slots.py), checked against NumPy
distances from the robot's numeric forward kinematics and against brute-force pair choice."""

from __future__ import annotations

from dataclasses import replace

import casadi as cs
import numpy as np
import pytest

from cnmpc import Controller, Pose, PoseTarget, simulate
from cnmpc.ocp import transcribe
from cnmpc.ocp.collision_bodies import SphereClearances
from cnmpc.ocp.collision_slots import PARK
from cnmpc.scene import Scene, clearance_value, signed_distance

RNG = np.random.default_rng(3)


def test_rows_are_the_pair_and_primitive_clearances_of_the_chosen_slots(
    collision_problem, sphere_centres, collision_scene
) -> None:
    _problem, _centres, SCENE = collision_problem, sphere_centres, collision_scene
    pb = _problem(mode="constraint")
    tr = transcribe(pb)
    col = tr.collision
    robot, model = pb.robot, pb.robot.collision
    # A random plan; the slots are chosen along it.
    w = RNG.uniform(-2.0, 2.0, tr.n_w)
    w[np.stack(tr.x_idx)[:, -1]] = 0.0  # zero slack
    Q = w[np.stack(tr.x_idx)][:, : robot.n_joints]
    C = np.array([_centres(robot, q) for q in Q])  # (N+1, m, 3)
    p = np.zeros(tr.params.size)
    b = col.bodies
    predicted = SphereClearances(b.self_clearances(C), b.scene_clearances(C))  # NumPy, from C
    tr.pack_params(
        p,
        home=robot.home,
        refs=[Pose(np.zeros(3), np.eye(3))] * tr.N,
        predicted_clearances=predicted,
    )
    g = np.asarray(cs.Function("g", [tr.w, tr.p], [tr.g])(w, p)).ravel()
    radii = model.radii()
    pairs = np.array(model.pairs)
    R_pair = radii[pairs[:, 0]] + radii[pairs[:, 1]] + pb.obstacles.self_margin
    d_pair = np.linalg.norm(C[:, pairs[:, 0]] - C[:, pairs[:, 1]], axis=-1) - R_pair  # (N+1, P)
    chosen = np.argsort(d_pair.min(axis=0))[: col.n_self]  # brute-force nearest pairs
    n_pts = tr.params.n_points * tr.params.slots
    for j in range(1, tr.N + 1):
        rows = g[tr.path_rows[j]][n_pts:]
        want = np.sort(
            np.sum((C[j, pairs[chosen, 0]] - C[j, pairs[chosen, 1]]) ** 2, -1) - R_pair[chosen] ** 2
        )
        np.testing.assert_allclose(np.sort(rows[: col.n_self]), want, atol=1e-9)
        rest = rows[col.n_self :].reshape(len(SCENE), col.n_scene)
        for k, prim in enumerate(SCENE.primitives):
            R = radii + pb.obstacles.scene_d_min
            vals = np.array([clearance_value(prim, C[j, i][None], R[i])[0] for i in range(len(R))])
            # Spheres on the fixed base cannot move: they are not checked against primitives.
            moving = [i for i, s in enumerate(model.spheres) if s.link != "base"]
            worst = np.min(
                [[_signed(prim, C[s, i]) - R[i] for i in moving] for s in range(tr.N + 1)], axis=0
            )
            near = np.array(moving)[np.argsort(worst)[: col.n_scene]]
            np.testing.assert_allclose(np.sort(rest[k]), np.sort(vals[near]), atol=1e-9)


def _signed(prim: object, x: np.ndarray) -> float:
    return float(signed_distance(prim, x[None])[0])


def test_unused_slots_are_parked_and_rows_follow_the_stage_order(collision_problem) -> None:
    _problem = collision_problem
    pb = _problem(mode="constraint", self_slots=200, scene=Scene())
    tr = transcribe(pb)
    assert tr.collision.n_self == len(pb.robot.collision.pairs)  # fewer pairs than slots
    jac = cs.Function("J", [tr.w, tr.p], [cs.jacobian(tr.g, tr.w)])
    p = np.zeros(tr.params.size)
    tr.pack_params(p, home=pb.robot.home, refs=[Pose(np.zeros(3), np.eye(3))] * tr.N)
    J = np.asarray(jac(RNG.uniform(-1, 1, tr.n_w), p)) != 0
    for j in range(1, tr.N + 1):
        cols = np.nonzero(J[tr.path_rows[j]].any(axis=0))[0]
        assert set(cols) <= set(tr.x_idx[j])  # P_j depends on x_j only
    # Unused slots are parked: their rows are lifted far above any real clearance.
    g = np.asarray(cs.Function("g", [tr.w, tr.p], [tr.g])(tr.hold(pb.robot.home), p)).ravel()
    assert np.all(g[tr.path_rows[1]] < PARK / 2)  # every pair in use: none parked
    pb2 = _problem(mode="constraint", self_slots=2)
    tr2 = transcribe(pb2)
    # Without a prediction, the pairs nearest at the home configuration fill the slots.
    p2 = np.zeros(tr2.params.size)
    tr2.pack_params(p2, home=pb2.robot.home, refs=[Pose(np.zeros(3), np.eye(3))] * tr2.N)
    b = tr2.collision.bodies
    C = b.centres(pb2.robot.home)
    nearest = np.argsort(b.self_clearances(C))[:2]
    d2 = np.sum((C[b.pairs[nearest, 0]] - C[b.pairs[nearest, 1]]) ** 2, axis=-1)
    want = np.sort(d2 - b.pair_R[nearest] ** 2)
    g2 = np.asarray(cs.Function("g", [tr2.w, tr2.p], [tr2.g])(tr2.hold(pb2.robot.home), p2))
    np.testing.assert_allclose(np.sort(g2.ravel()[tr2.path_rows[1]][:2]), want, atol=1e-12)


def test_self_collision_off_and_mode_none_without_scene_give_no_rows(collision_problem) -> None:
    _problem = collision_problem
    assert transcribe(_problem(self_collision=False, scene=Scene())).collision is None
    tr = transcribe(_problem(mode="none"))  # the scene follows the obstacle mode
    assert tr.collision.n_scene == 0 and tr.collision.n_self == 4 and tr.has_slack


def _fold(_problem, _centres, self_collision: bool, solver: str) -> float:
    """The planar arm sent to a pose next to its own base (closed loop through the servo
    stream); the smallest pair clearance [m], from the numeric frames at every step."""
    pb = _problem(mode="none", scene=Scene(), self_collision=self_collision)
    pb = replace(pb, task=PoseTarget(Pose(np.array([0.12, 0.0, 0.0]), np.eye(3))), horizon=8)
    log = simulate(Controller(pb, solver=solver), np.array([0.3, 1.0, 1.0]), 60)
    model = pb.robot.collision
    pairs = np.array(model.pairs)
    radii = model.radii()
    R = radii[pairs[:, 0]] + radii[pairs[:, 1]] + pb.obstacles.self_margin
    worst = np.inf
    for q in log.q:
        C = _centres(pb.robot, q)
        d = np.linalg.norm(C[pairs[:, 0]] - C[pairs[:, 1]], axis=-1) - R
        worst = min(worst, float(d.min()))
    np.testing.assert_allclose(log.self_clearance.min(), worst, atol=1e-9)  # the log agrees
    return worst


@pytest.mark.parametrize("solver", ["ipopt", "rti"])
def test_self_collision_keeps_the_folding_arm_out_of_itself(
    solver: str, collision_problem, sphere_centres
) -> None:
    # The reference: without it the arm cuts into itself.
    assert _fold(collision_problem, sphere_centres, False, solver) < -0.02
    # Held at the boundary, the guard's depth tolerance (1e-6 m per step) lets a pair creep in
    # by a few µm per second under the acceleration limits: well below a tenth of a millimetre.
    assert _fold(collision_problem, sphere_centres, True, solver) > -1e-4


def test_compiled_clearances_match_the_numpy_ones(collision_problem, collision_scene) -> None:
    """``clearances_along`` (one mapped CasADi call) against the NumPy distances of the sphere
    centres, for every pair and every moving sphere against every primitive."""
    pb = collision_problem(mode="constraint")
    b = transcribe(pb).collision.bodies
    Q = RNG.uniform(-2.0, 2.0, (7, pb.robot.n_joints))
    C = b.centres_along(Q)
    got = b.clearances_along(Q)
    assert got.own.shape == (7, len(b.pairs))
    assert got.scene.shape == (7, len(collision_scene), len(b.scene_bodies))
    np.testing.assert_allclose(got.own, b.self_clearances(C), atol=1e-12)
    np.testing.assert_allclose(got.scene, b.scene_clearances(C), atol=1e-12)
    one = b.clearances_along(Q[2])  # one configuration, as the guard passes it
    np.testing.assert_allclose(one.own[0], got.own[2], atol=1e-12)
