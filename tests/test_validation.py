"""Every public entry rejects bad input with a cnmpc error that names the value and the rule."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

import cnmpc
from cnmpc import robots
from cnmpc.errors import CnmpcError, InputError, RobotModelError
from cnmpc.sim import simulate

Z = np.array([0.0, 0.0, 1.0])
DH1 = [[0.0, 0.0, 0.1, 0.0]]


def _pose() -> cnmpc.Pose:
    return cnmpc.Pose(np.array([0.5, 0.0, 0.5]), np.eye(3))


def _problem(**kw: object) -> cnmpc.Problem:
    return cnmpc.Problem(robots.lwr4(), cnmpc.PoseTarget(_pose()), **kw)


@pytest.fixture(scope="module")
def ctrl() -> cnmpc.Controller:
    return cnmpc.Controller(_problem(horizon=1), solver_options={"sb": "yes"})


def _joint(**kw: object) -> cnmpc.Joint:
    return cnmpc.Joint(**{"name": "j", "kind": cnmpc.JointKind.REVOLUTE, "axis": Z, **kw})


def _robot(**kw: object) -> cnmpc.RobotModel:
    return cnmpc.RobotModel("r", (_joint(**kw),))


# (id, call, exception type, message fragment)
CASES: list[tuple[str, Callable[[], object], type[Exception], str]] = [
    # Joint and RobotModel
    ("joint-axis-nan", lambda: _joint(axis=[np.nan, 0, 0]), InputError, "axis must be finite"),
    ("joint-axis-zero", lambda: _joint(axis=[0, 0, 0]), RobotModelError, "axis must be non-zero"),
    ("joint-kind", lambda: _joint(kind="ball"), RobotModelError, "kind must be one of"),
    ("joint-name", lambda: _joint(name=3), RobotModelError, "joint name must be a string"),
    ("joint-placement", lambda: _joint(placement=np.ones((4, 4))), RobotModelError, "placement"),
    ("joint-vel-neg", lambda: _robot(velocity=-1.0), RobotModelError, "velocity limit"),
    ("joint-vel-inf", lambda: _robot(velocity=np.inf), RobotModelError, "finite and > 0"),
    ("joint-min>max", lambda: _robot(lower=1.0, upper=0.0), RobotModelError, "must be ≤ upper"),
    ("robot-no-joints", lambda: cnmpc.RobotModel("r", ()), RobotModelError, "at least one"),
    ("robot-name", lambda: cnmpc.RobotModel(1, (_joint(),)), RobotModelError, "robot name"),
    ("robot-joints", lambda: cnmpc.RobotModel("r", (1,)), RobotModelError, "cnmpc.Joint"),
    # RobotModel.from_dh
    ("dh-shape", lambda: cnmpc.RobotModel.from_dh([[0, 0, 0.1]]), InputError, "shape (n, 4)"),
    ("dh-nan", lambda: cnmpc.RobotModel.from_dh([[0, 0, np.nan, 0]]), InputError, "finite"),
    ("dh-empty", lambda: cnmpc.RobotModel.from_dh(np.zeros((0, 4))), RobotModelError, "one row"),
    (
        "dh-kind",
        lambda: cnmpc.RobotModel.from_dh(DH1, kinds=["ball"]),
        RobotModelError,
        "joint kind must be one of",
    ),
    (
        "dh-min>max",
        lambda: cnmpc.RobotModel.from_dh(DH1, q_min=[1.0], q_max=[0.0]),
        RobotModelError,
        "lower limit 1.0 must be ≤ upper limit 0.0",
    ),
    (
        "dh-qmin-text",
        lambda: cnmpc.RobotModel.from_dh(DH1, q_min=["a"]),
        RobotModelError,
        "q_min must be numbers",
    ),
    ("dh-vmax-0", lambda: cnmpc.RobotModel.from_dh(DH1, v_max=0.0), RobotModelError, "(0, 1000]"),
    ("dh-vmax-big", lambda: cnmpc.RobotModel.from_dh(DH1, v_max=1e9), RobotModelError, "v_max"),
    ("dh-home", lambda: cnmpc.RobotModel.from_dh(DH1, home=[1, 2]), InputError, "home"),
    (
        "dh-base",
        lambda: cnmpc.RobotModel.from_dh(DH1, base=np.ones((4, 4))),
        RobotModelError,
        "rigid transform",
    ),
    (
        "dh-test-point-type",
        lambda: cnmpc.RobotModel.from_dh(DH1, test_points=[1]),
        RobotModelError,
        "test_points must be cnmpc.TestPoint",
    ),
    (
        "dh-test-point-link",
        lambda: cnmpc.RobotModel.from_dh(DH1, test_points=[cnmpc.TestPoint("x", [0, 0, 0], 0.1)]),
        RobotModelError,
        "has no link 'x'",
    ),
    # from_urdf, with_omni_base
    (
        "urdf-missing",
        lambda: cnmpc.RobotModel.from_urdf("/nonexistent.urdf", "tool0"),
        RobotModelError,
        "does not exist",
    ),
    ("omni-vxy", lambda: robots.lwr4().with_omni_base(v_xy=0.0), RobotModelError, "> 0"),
    (
        "omni-mount",
        lambda: robots.lwr4().with_omni_base(np.ones((4, 4))),
        RobotModelError,
        "mount must be a 4×4 rigid transform",
    ),
    (
        "omni-twice",
        lambda: robots.mobile_lwr4().with_omni_base(),
        RobotModelError,
        "already has",
    ),
    # TestPoint
    ("tp-dmin", lambda: cnmpc.TestPoint("link1", [0, 0, 0], 0.0), InputError, "d_min must be"),
    ("tp-c", lambda: cnmpc.TestPoint("link1", [0, 0, 0], 0.1, -1.0), InputError, "TestPoint.c"),
    ("tp-offset", lambda: cnmpc.TestPoint("link1", [0, 0], 0.1), InputError, "shape (3,)"),
    ("tp-link", lambda: cnmpc.TestPoint(None, [0, 0, 0], 0.1), InputError, "TestPoint.link"),
    # Pose
    ("pose-nan", lambda: cnmpc.Pose([np.nan, 0, 0], np.eye(3)), InputError, "finite"),
    ("pose-rot", lambda: cnmpc.Pose([0, 0, 0], 2 * np.eye(3)), InputError, "proper rotation"),
    ("pose-quat", lambda: cnmpc.Pose.from_quat([0, 0, 0], [0, 0, 0, 0]), InputError, "non-zero"),
    ("pose-rpy", lambda: cnmpc.Pose.from_rpy([0, 0, 0], [1, 2]), InputError, "roll-pitch-yaw"),
    ("pose-matrix", lambda: cnmpc.Pose.from_matrix(np.eye(3)), InputError, "shape (4, 4)"),
    # Tasks
    ("target-type", lambda: cnmpc.PoseTarget(np.eye(4)), InputError, "cnmpc.Pose"),
    (
        "traj-decreasing",
        lambda: cnmpc.Trajectory.from_poses([1.0, 0.0], [_pose(), _pose()]),
        InputError,
        "strictly increasing",
    ),
    (
        "traj-count",
        lambda: cnmpc.Trajectory.from_poses([0.0, 1.0], [_pose()]),
        InputError,
        "one pose per time stamp",
    ),
    (
        "traj-not-poses",
        lambda: cnmpc.Trajectory.from_poses([0.0, 1.0], [1, 2]),
        InputError,
        "must be a cnmpc.Pose",
    ),
    (
        "traj-t-end",
        lambda: cnmpc.Trajectory.from_callable(lambda t: _pose(), "later"),
        InputError,
        "t_end must be a finite number in [-1e+10, 1e+10] s",
    ),
    (
        "pose-huge",
        lambda: cnmpc.Pose.from_rpy([0.0, 1e308, 0.0], [0.0, 0.0, 0.0]),
        InputError,
        "pose position must lie in [-10000, 10000] m or rad, got 1e+308",
    ),
    (
        "tp-dmin-huge",
        lambda: cnmpc.TestPoint("tool", [0.0, 0.0, 0.0], d_min=1e308),
        InputError,
        "TestPoint.d_min must be a finite number in [0.0001, 100] m",
    ),
    ("w-huge", lambda: cnmpc.Weights(Qe=1e300), InputError, "weights.Qe must lie in [0, 1e+12]"),
    ("traj-fn", lambda: cnmpc.Trajectory.from_callable(3, 1.0), InputError, "callable"),
    ("path-one", lambda: cnmpc.Path.from_poses([_pose()]), InputError, "at least 2 poses"),
    ("path-same", lambda: cnmpc.Path.from_poses([_pose(), _pose()]), InputError, "must differ"),
    (
        "path-theta",
        lambda: cnmpc.Path.from_callable(lambda th: (th, th), np.nan),
        InputError,
        "theta_max must be a finite number",
    ),
    # Weights, ObstacleSettings, Obstacles
    ("w-neg", lambda: cnmpc.Weights(Qv=-1.0), InputError, "weights.Qv must be ≥ 0"),
    ("w-nan", lambda: cnmpc.Weights(Qe=np.nan), InputError, "weights.Qe must be finite"),
    ("w-matrix", lambda: cnmpc.Weights(Qq=np.eye(7)), InputError, "1-D diagonal"),
    ("w-scalar", lambda: cnmpc.Weights(r_O=-1.0), InputError, "weights.r_O"),
    ("w-len", lambda: _problem(weights=cnmpc.Weights(Qv=[1, 2])), InputError, "shape (7,)"),
    ("obs-mode", lambda: cnmpc.ObstacleSettings(mode="wall"), InputError, "obstacle mode"),
    ("obs-slots", lambda: cnmpc.ObstacleSettings(slots=-1), InputError, "slots must be"),
    (
        "obs-tp",
        lambda: cnmpc.ObstacleSettings(test_points=[1]),
        InputError,
        "must hold cnmpc.TestPoint",
    ),
    ("obs-margin", lambda: cnmpc.ObstacleSettings(barrier_margin=0), InputError, "margin"),
    ("obstacles-shape", lambda: cnmpc.Obstacles(np.ones((2, 2))), InputError, "shape (n, 3)"),
    ("obstacles-inf", lambda: cnmpc.Obstacles([[0, 0, np.inf]]), InputError, "finite"),
    (
        "obstacles-vel",
        lambda: cnmpc.Obstacles(np.ones((2, 3)), np.ones((1, 3))),
        InputError,
        "one row per point",
    ),
    # Problem
    (
        "pb-Ts-0",
        lambda: _problem(Ts=0.0),
        InputError,
        "Ts must be a finite number in [0.0001, 10] s",
    ),
    (
        "pb-Ts-big",
        lambda: _problem(Ts=1e3),
        InputError,
        "Ts must be a finite number in [0.0001, 10]",
    ),
    (
        "pb-Np-big",
        lambda: _problem(horizon=10**6),
        InputError,
        "horizon must be an integer in [1, 1000]",
    ),
    ("pb-Ts-nan", lambda: _problem(Ts=np.nan), InputError, "Ts must be"),
    ("pb-Np-0", lambda: _problem(horizon=0), InputError, "horizon must be an integer in [1, 1000]"),
    ("pb-Np-float", lambda: _problem(horizon=2.5), InputError, "horizon must be an integer"),
    ("pb-robot", lambda: cnmpc.Problem("lwr", cnmpc.PoseTarget(_pose())), InputError, "robot"),
    ("pb-task", lambda: cnmpc.Problem(robots.lwr4(), _pose()), InputError, "task must be"),
    (
        "pb-vtheta",
        lambda: _problem(v_theta_min=1.0, v_theta_max=0.5),
        InputError,
        "v_theta_min (1.0) must be ≤ v_theta_max (0.5)",
    ),
    (
        "pb-tp-link",
        lambda: _problem(
            obstacles=cnmpc.ObstacleSettings(
                mode="cost", test_points=(cnmpc.TestPoint("wing", [0, 0, 0], 0.1),)
            )
        ),
        RobotModelError,
        "has no link 'wing'",
    ),
    # Controller
    ("ctrl-problem", lambda: cnmpc.Controller("p"), InputError, "cnmpc.Problem"),
    ("ctrl-solver", lambda: cnmpc.Controller(_problem(), solver="x"), InputError, "unknown"),
    (
        "ctrl-budget",
        lambda: cnmpc.Controller(_problem(horizon=1), max_solve_time=-1.0),
        InputError,
        "max_solve_time must be a number in (0, 1e+06] ms, or inf, got -1",
    ),
    (
        "ctrl-options-type",
        lambda: cnmpc.Controller(_problem(horizon=1), solver_options=3),
        InputError,
        "solver_options must be a mapping",
    ),
    (
        "ctrl-options-unknown",
        lambda: cnmpc.Controller(_problem(horizon=1), solver_options={"no_such_option": 1}),
        InputError,
        "rejected solver_options",
    ),
]

STEP_CASES: list[tuple[str, Callable[[cnmpc.Controller], object], type[Exception], str]] = [
    ("step-q-short", lambda c: c.step(np.zeros(6)), InputError, "q must have shape (7,)"),
    ("step-q-nan", lambda c: c.step(np.full(7, np.nan)), InputError, "q must be finite"),
    ("step-q-text", lambda c: c.step("home"), InputError, "q must be numeric"),
    ("step-t", lambda c: c.step(np.zeros(7), np.inf), InputError, "t must be a finite time"),
    (
        "step-obstacles",
        lambda c: c.step(np.zeros(7), 0.0, [[0, 0]]),
        InputError,
        "obstacles must have shape (n, 3)",
    ),
    (
        "step-v-sent",
        lambda c: c.step(np.zeros(7), 0.0, None, v_sent=[1.0, 2.0]),
        InputError,
        "v_sent must have shape (7,)",
    ),
    ("reset-v0", lambda c: c.reset(v0=[np.nan] * 7), InputError, "v0 must be finite"),
    ("sim-steps", lambda c: simulate(c, np.zeros(7), 0), InputError, "steps must be an integer"),
    ("sim-q0", lambda c: simulate(c, np.zeros(3), 2), InputError, "q0 must have shape (7,)"),
    ("sim-ctrl", lambda c: simulate("c", np.zeros(7), 2), InputError, "cnmpc.Controller"),
    (
        "sim-obstacles",
        lambda c: simulate(c, np.zeros(7), 2, obstacles=np.ones((1, 3))),
        InputError,
        "f(t) -> Obstacles",
    ),
    ("sim-t0", lambda c: simulate(c, np.zeros(7), 2, t0=np.nan), InputError, "t0 must be"),
]


@pytest.mark.parametrize(
    ("call", "exc", "fragment"), [c[1:] for c in CASES], ids=[c[0] for c in CASES]
)
def test_bad_input_is_rejected(call: Callable[[], object], exc: type, fragment: str) -> None:
    with pytest.raises(exc) as info:
        call()
    assert isinstance(info.value, CnmpcError)
    assert fragment in str(info.value)


@pytest.mark.parametrize(
    ("call", "exc", "fragment"), [c[1:] for c in STEP_CASES], ids=[c[0] for c in STEP_CASES]
)
def test_bad_step_and_simulate_input_is_rejected(
    ctrl: cnmpc.Controller, call: Callable[[cnmpc.Controller], object], exc: type, fragment: str
) -> None:
    with pytest.raises(exc, match=None) as info:
        call(ctrl)
    assert isinstance(info.value, CnmpcError)
    assert fragment in str(info.value)


def test_input_errors_are_value_errors() -> None:
    # Callers that catch ValueError keep working.
    assert issubclass(InputError, ValueError) and issubclass(RobotModelError, InputError)


def test_good_input_still_passes() -> None:
    # The checks above must not reject what the presets and paper scenarios use.
    j = _joint(axis=[0, 0, 2.0])  # normalised, not rejected
    np.testing.assert_allclose(j.axis, Z)
    assert cnmpc.Weights(Qq=np.r_[0.0, 0.0, 0.0, np.full(7, 0.01)]).check(10)
    assert cnmpc.TestPoint(3, [0, 0, 0], 0.1).link == 3
    robots.mobile_lwr4()
