"""The closed loop: measure, step the controller, apply, record."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from cnmpc._validate import finite_time, positive_int
from cnmpc.control import Command, Controller
from cnmpc.errors import InputError
from cnmpc.ocp.obstacles import Obstacles
from cnmpc.robot import RobotModel
from cnmpc.servo import SERVO_RATE, ServoStream, robot_stream
from cnmpc.sim.clearance import clearance
from cnmpc.sim.log import RunLog
from cnmpc.sim.plant import KinematicPlant, Plant
from cnmpc.tasks import Path

ObstacleSource = Callable[[float], Obstacles]


def simulate(
    controller: Controller,
    q0: np.ndarray,
    steps: int,
    *,
    plant: Plant | None = None,
    obstacles: ObstacleSource | None = None,
    t0: float = 0.0,
    on_step: Callable[[int, Command], None] | None = None,
    scenario: str = "",
    servo_rate: float = SERVO_RATE,
    servo: ServoStream | None = None,
) -> RunLog:
    """Run ``steps`` control steps of ``controller`` from ``q0``.

    Args:
        controller: a built controller (it is warmed up first: :meth:`Controller.warm_up`).
        q0: start configuration [rad or m].
        steps: number of control steps (each ``Ts`` long).
        plant: what is driven; the kinematic model by default.
        obstacles: ``f(t) -> Obstacles`` giving the obstacle points at time t [s].
        t0: start time [s].
        on_step: called after every step with its index and command (progress bars).
        scenario: the scenario's name or file, stored in the log for ``cnmpc replay``.
        servo_rate: rate of the servo stream that carries each command to the plant [Hz];
            ``Ts`` must be a whole number of its periods.
        servo: the stream to use (its ``Ts`` the problem's); by default one with the robot's
            limits at ``servo_rate`` (:func:`cnmpc.servo.robot_stream`), or none for a robot
            without acceleration and jerk limits: then each command is held over its sample.
    """
    if not isinstance(controller, Controller):
        raise InputError(f"controller must be a cnmpc.Controller, got {type(controller).__name__}")
    steps = positive_int("steps", steps)
    if obstacles is not None and not callable(obstacles):
        raise InputError(
            f"obstacles must be a function f(t) -> Obstacles or None, got {type(obstacles).__name__}"
        )
    t0 = finite_time(t0, "t0")
    pb = controller.problem
    robot = pb.robot
    stream = _stream(servo, pb.Ts, robot, servo_rate)
    plant = plant or KinematicPlant()
    plant.reset(controller.robot.check_q(q0, "q0"))
    first = obstacles(t0) if obstacles is not None else None
    controller.warm_up(plant.read(), t0, first)  # the loop's first step is then a warm one
    servo_rec: dict[str, list] = {"t": [np.array([t0])], "v": [], "a": []}
    if stream is not None:
        stream.reset()  # the plant starts at rest
        servo_rec["v"].append(stream.velocity[None])
        servo_rec["a"].append(stream.acceleration[None])
    points = pb.test_points
    rec: dict[str, list] = {
        k: []
        for k in (
            "t",
            "q",
            "v",
            "ee",
            "ref",
            "ms",
            "it",
            "st",
            "sst",
            "qp",
            "th",
            "vth",
            "cl",
            "obs",
        )
    }
    for k in range(steps):
        t = t0 + k * pb.Ts
        q = plant.read()
        obs = obstacles(t) if obstacles is not None else Obstacles.coerce(None)
        cmd = controller.step(q, t, obs)
        if stream is None:
            plant.apply(cmd.v, pb.Ts)
        else:
            seg = stream.segment(cmd.v)
            plant.apply_stream(seg)
            servo_rec["t"].append(t + seg.t)
            servo_rec["v"].append(seg.v)
            servo_rec["a"].append(seg.a)
        ee = robot.fk(q)
        ref = pb.task.pose(cmd.theta) if isinstance(pb.task, Path) else pb.task.reference(t)
        rec["t"].append(t)
        rec["q"].append(q)
        rec["v"].append(cmd.v)
        rec["ee"].append(ee)
        rec["ref"].append(ref)
        rec["ms"].append(cmd.solve_time_ms)
        rec["it"].append(cmd.iterations)
        rec["st"].append(cmd.status.value)
        rec["sst"].append(cmd.solver_status)
        rec["qp"].append(cmd.q_pred)
        rec["th"].append(np.nan if cmd.theta is None else cmd.theta)
        rec["vth"].append(np.nan if cmd.v_theta is None else cmd.v_theta)
        rec["cl"].append(clearance(robot, q, points, obs.points))
        rec["obs"].append(obs.points)
        if on_step is not None:
            on_step(k, cmd)
    m_max = max((len(o) for o in rec["obs"]), default=0)
    obs_arr = np.full((steps, m_max, 3), np.nan)
    for k, o in enumerate(rec["obs"]):
        obs_arr[k, : len(o)] = o
    return RunLog(
        t=np.array(rec["t"]),
        q=np.array(rec["q"]),
        v=np.array(rec["v"]),
        ee_p=np.array([T[:3, 3] for T in rec["ee"]]),
        ee_R=np.array([T[:3, :3] for T in rec["ee"]]),
        ref_p=np.array([r.p for r in rec["ref"]]),
        ref_R=np.array([r.R for r in rec["ref"]]),
        solve_ms=np.array(rec["ms"]),
        iterations=np.array(rec["it"]),
        status=np.array(rec["st"]),
        solver_status=np.array(rec["sst"]),
        q_pred=np.array(rec["qp"]),
        theta=np.array(rec["th"]),
        v_theta=np.array(rec["vth"]),
        clearance=np.array(rec["cl"]),
        obstacles=obs_arr,
        scenario=str(scenario),
        **_servo_fields(servo_rec, stream, robot.n_joints),
        q_end=plant.read(),
    )


def _stream(
    servo: ServoStream | None, Ts: float, robot: RobotModel, rate: float
) -> ServoStream | None:
    if servo is None:
        return robot_stream(robot, Ts, rate)
    if not isinstance(servo, ServoStream):
        raise InputError(f"servo must be a cnmpc.servo.ServoStream, got {type(servo).__name__}")
    n = robot.n_joints
    if servo.n != n or abs(servo.Ts - Ts) > 1e-12:
        raise InputError(
            f"servo must have {n} joints and Ts {Ts:g} s like the problem, got {servo.n} joints "
            f"and Ts {servo.Ts:g} s"
        )
    return servo


def _servo_fields(rec: dict[str, list], stream: ServoStream | None, n: int) -> dict:
    """The stream's arrays of the log (empty without a stream)."""
    if stream is None:
        return {"v_servo": np.zeros((0, n)), "a_servo": np.zeros((0, n))}
    return {
        "t_servo": np.concatenate(rec["t"]),
        "v_servo": np.concatenate(rec["v"]),
        "a_servo": np.concatenate(rec["a"]),
        "a_max": stream.a_max.copy(),
        "j_max": stream.j_max.copy(),
    }
