"""The guard's usual step in one C call (``control/guard_first.py``: the motion, the compiled
kinematics and the first check chained) decides as ``guard_velocity``'s Python steps do, for
static and moving points, with the same test points and margin to the bit; a controller with
it commands the same bits as without it; it is off where it does not apply."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cnmpc.control import clearance_guard as guard
from cnmpc.control import controller as controller_module
from cnmpc.control import kernels
from cnmpc.control.collision_guard import (
    checked_columns,
    collision_clearances,
    compiled_sphere_clearances,
)
from cnmpc.control.controller import Controller
from cnmpc.control.guard_first import Extra, guard_first
from cnmpc.control.guard_motion import brake_times
from cnmpc.control.step_guard import BRAKE_SAMPLES, GUARD_INSTANTS
from cnmpc.ocp import transcribe
from cnmpc.ocp.obstacles import Obstacles
from cnmpc.robot.point_map import PointMap
from cnmpc.robot.test_point import TestPoint
from cnmpc.scenarios import get_scenario
from cnmpc.servo import max_velocity_change
from cnmpc.servo.ramp import RampTimes
from cnmpc.solvers.codegen import CODEGEN_ENV, CodegenOptions
from cnmpc.toolchain import compiler_works

pytestmark = pytest.mark.skipif(
    not compiler_works("gcc") or kernels.library() is None, reason="needs a C compiler"
)


def _parts(pb, cache: Path, with_points: bool = True, with_extra: bool = False):
    """``pb``'s compiled test points (and sphere clearances), the guard's motion kernel and
    the chained first check."""
    opts = CodegenOptions(cache_dir=cache)
    fun, entry = controller_module._points_at(pb, opts)
    robot, Ts = pb.robot, pb.Ts
    dv = max_velocity_change(robot.a_max, robot.j_max, Ts)
    times = brake_times(Ts, GUARD_INSTANTS, BRAKE_SAMPLES)
    ramp = RampTimes.at(robot.j_max, Ts, times[0])
    motion = kernels.RampBrake(ramp, dv, robot.v_max, times, kernels.library())
    clamp = kernels.Clamp(robot.q_min, robot.q_max, robot.v_max, Ts, dv, kernels.library())
    d_min = np.array([tp.d_min for tp in pb.test_points])
    extra, clearances = None, None
    if with_extra:
        tr = transcribe(pb)
        spheres, spheres_entry = compiled_sphere_clearances(tr, opts)
        size = tr.collision.bodies.clearances_fun.nnz_out(0)
        extra = Extra(spheres_entry, size, checked_columns(tr))
        clearances = collision_clearances(tr, spheres)
    first = guard_first(motion.entry, entry if with_points else None, d_min, extra)
    assert first is not None
    return robot, dv, PointMap(fun), motion, clamp, first, clearances


@pytest.fixture(scope="module")
def parts(tmp_path_factory: pytest.TempPathFactory):
    """fixed-pose-obstacles' arm and test points."""
    pb = get_scenario("fixed-pose-obstacles").problem
    return _parts(pb, tmp_path_factory.mktemp("codegen"))


def _reference(positions, d_min, obstacles, extra, margin, q, tau, Q_1, expected):
    """``guard_velocity``'s usual step in Python: its batch and the NumPy checks' decision
    (every pair clear now and along the motion) and margin."""
    batch = guard._batch(positions, d_min, obstacles, extra, q, Q_1, expected)
    checks = guard._Checks(positions, d_min, obstacles, extra, margin, tau, batch)
    after, clear = checks.first
    ok = bool(clear.all()) and bool(after.min(initial=np.inf) >= -guard.TOLERANCE)
    return ok, bool(clear.all()), checks.margin, batch


def _decisions(parts, rng, cases: int, with_points: bool = True) -> dict[bool, int]:
    """Random cases, each decided by the chained check and by the Python steps: the same
    decision, margin, test points and extra clearances, to the bit; how many of each. Half
    the obstacle clouds move."""
    robot, dv, positions, motion, clamp, first, clearances = parts
    n = robot.n_joints
    outcomes = {True: 0, False: 0}
    for _ in range(cases):
        q = rng.uniform(np.maximum(robot.q_min, -2.5), np.minimum(robot.q_max, 2.5))
        last = np.clip(rng.normal(size=n) * robot.v_max * 0.3, -robot.v_max, robot.v_max)
        v = clamp(last + rng.uniform(-1, 1, n) * dv, q, last)
        expected = q + rng.normal(scale=1e-3, size=n) if rng.random() < 0.5 else None
        margin = float(rng.choice([0.0, 1e-4, 3e-3]))
        d_min, pts, vel = np.array(first._d_min), np.zeros((0, 3)), None
        if with_points:
            # Obstacle points about the test points, a few or a cloud; minimum distances
            # about the nearest one's distance now (some pairs just clear, some just
            # inside), or with room to spare along the whole motion.
            now = positions(q[None])[0]
            m = int(rng.integers(1, 13) if rng.random() < 0.75 else rng.integers(64, 300))
            pts = now[rng.integers(0, len(now), m)] + rng.normal(scale=0.1, size=(m, 3))
            nearest = np.linalg.norm(now[:, None] - pts[None], axis=-1).min(axis=1)
            spread, room = float(rng.choice([1e-3, 2e-2])), float(rng.choice([0.0, 0.0, 0.2]))
            d_min = nearest + rng.uniform(-spread, spread, len(now)) - margin - room
            d_min = np.maximum(d_min, 1e-3)
            first._d_min[:] = d_min  # the same check for other minimum distances
            if rng.random() < 0.5:  # people walking: up to ~1 m/s
                vel = rng.normal(scale=0.4, size=(m, 3))
        tau, Q_1 = motion.motion(q, last)(v)
        ok, clear_now, ref_margin, batch = _reference(
            positions, d_min, Obstacles(pts, vel), clearances, margin, q, tau, Q_1, expected
        )
        got = first(q, last, v, expected, pts, margin, vel)
        if with_points:
            np.testing.assert_array_equal(first.points, batch.P)
        np.testing.assert_array_equal(first.extra, batch.E)
        assert (got is not None) == ok
        if ok:
            assert got == ref_margin  # to the bit
        # Every pair clear now, whatever the motion does: the margin too, to the bit.
        assert (first.clear_now is not None) == clear_now
        if clear_now:
            assert first.clear_now == ref_margin
        # The search's form: the same decision, whichever configuration it tries first.
        assert (first(q, last, v, expected, pts, margin, vel, stop_early=True) is not None) == ok
        first._call.hint = int(rng.integers(-1, 40))
        assert (first(q, last, v, expected, pts, margin, vel, stop_early=True) is not None) == ok
        outcomes[ok] += 1
    return outcomes


def test_it_decides_as_the_guards_python_steps(parts) -> None:
    outcomes = _decisions(parts, np.random.default_rng(11), 400)
    assert min(outcomes.values()) >= 40  # both decisions, many times


@pytest.mark.parametrize("with_points", [True, False])
def test_it_decides_on_extra_pairs_as_the_guards_python_steps(
    collision_problem, tmp_path: Path, with_points: bool
) -> None:
    """A planar arm folding onto itself near the scene's primitives: its sphere pairs and
    spheres against primitives, with and without obstacle points."""
    arm = collision_problem().robot
    points = tuple(TestPoint(name, np.zeros(3), 0.05) for name in arm.link_names[1:])
    pb = collision_problem(mode="constraint", self_slots=2, test_points=points)
    parts = _parts(pb, tmp_path, with_points=with_points, with_extra=True)
    outcomes = _decisions(parts, np.random.default_rng(12), 200, with_points=with_points)
    assert min(outcomes.values()) >= 20


def _commands(
    monkeypatch: pytest.MonkeyPatch, name: str, chained: bool, steps: int = 40
) -> np.ndarray:
    """A scenario's closed loop (kinematic plant), with or without the chained check."""
    monkeypatch.setenv(CODEGEN_ENV, "1")
    sc = get_scenario(name)
    ctl = Controller(sc.problem, solver="rti")
    assert ctl._guard.first is not None
    ctl._usual = None  # the guard's own paths compared (the usual step: test_control_usual_step)
    if not chained:
        ctl._guard.first = None
    calls = []
    if chained:
        inner = ctl._guard.first

        class Counted:  # the usual step's calls counted; the bisection's go through
            def __call__(self, *args, **kwargs):
                out = inner(*args, **kwargs)
                if not kwargs:
                    calls.append(out is not None)
                return out

            @property
            def clear_now(self):
                return inner.clear_now

        ctl._guard.first = Counted()
    q, out = sc.q0.copy(), []
    obstacles = sc.obstacles or (lambda t: None)
    ctl.warm_up(q, 0.0, obstacles(0.0))
    for k in range(steps):
        t = k * sc.problem.Ts
        cmd = ctl.step(q, t, obstacles(t))
        out.append(np.concatenate([cmd.v, [ctl._guard.track_margin]]))
        q = cmd.q_next
    if chained:
        assert sum(calls) >= steps // 2  # it decided most steps
    return np.array(out)


@pytest.mark.parametrize(
    "name", ["fixed-pose-obstacles", "panda-self-collision", "mobile-panda-trajectory"]
)
def test_a_controller_commands_the_same_bits_with_it(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, name: str
) -> None:
    """Points (fixed-pose-obstacles), the robot's sphere pairs and spheres against a table
    (panda-self-collision), a moving point (mobile-panda-trajectory)."""
    monkeypatch.setenv("CNMPC_CACHE_DIR", str(tmp_path))
    np.testing.assert_array_equal(
        _commands(monkeypatch, name, chained=True), _commands(monkeypatch, name, chained=False)
    )


def test_it_is_off_where_it_does_not_apply(monkeypatch: pytest.MonkeyPatch) -> None:
    d_min = np.array([0.1])
    assert guard_first(None, None, d_min) is None  # no compiler
    monkeypatch.setenv(CODEGEN_ENV, "0")  # the kinematics interpreted
    assert Controller(get_scenario("fixed-pose-obstacles").problem, "rti")._guard.first is None
    monkeypatch.setenv(CODEGEN_ENV, "1")
    # The cost mode has no guard on points.
    assert Controller(get_scenario("mobile-trajectory-cost").problem, "rti")._guard.first is None
