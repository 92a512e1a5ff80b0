"""The physics plant: the robot simulated by MuJoCo behind joint-velocity servos at 1 kHz."""

from __future__ import annotations

import numpy as np

from cnmpc._validate import positive
from cnmpc.errors import InputError
from cnmpc.robot import RobotModel
from cnmpc.servo import ServoSegment
from cnmpc.sim.mjcf import (
    INT_ACT,
    VEL_ACT,
    BodySettings,
    BuiltModel,
    ServoSettings,
    build_model,
    import_mujoco,
)

#: The servo's integral term is updated every 5 MuJoCo steps (200 Hz, 50× its corner frequency),
#: so that stepping runs in MuJoCo's C loop; the P term and the physics run at 1 kHz.
INTEGRAL_STEPS = 5
#: How much nearer than the servo stream the simulated arm may end up [m]: the controller plans
#: and guards with every minimum distance larger by this (``Controller(tracking_margin=…)``).
#: Braking hard after a fast start, the Panda ended 0.30 mm nearer an obstacle than the stream
#: took it, before the guard had measured any shortfall (panda-pose-obstacles, fatrop; one
#: such run went 0.011 mm inside d_min). 1 mm is three times that (docs/physics.md).
TRACKING_MARGIN = 1e-3


class MujocoPlant:
    """A :class:`~cnmpc.sim.plant.Plant` simulated with rigid-body dynamics and gravity.

    The velocity command is the servos' set point (clipped to the velocity limits, as a robot's
    interface does): held for the whole ``dt`` of :meth:`apply`, over ``dt/timestep`` MuJoCo
    steps, or a new one every servo period from a stream (:meth:`apply_stream`). :meth:`read` returns the true joint positions; measurement noise and command
    delay are added by :func:`cnmpc.sim.plants.make_plant` for every plant alike.

    Args:
        robot: the kinematic model to simulate.
        body: link geometry and masses.
        servo: the velocity servos.
        timestep: MuJoCo's step [s] (1 kHz by default).

    Attributes:
        built: the model and its servo numbers (:class:`~cnmpc.sim.mjcf.BuiltModel`).
        peak_effort: largest servo effort per joint since :meth:`reset` [N·m or N].
        saturated_steps: MuJoCo steps with some servo at its effort limit (sampled every
            ``INTEGRAL_STEPS``); ``steps``: all MuJoCo steps since :meth:`reset`.
        tracking_margin: :data:`TRACKING_MARGIN` [m], for the controller.
    """

    def __init__(
        self,
        robot: RobotModel,
        *,
        body: BodySettings | None = None,
        servo: ServoSettings | None = None,
        timestep: float = 1e-3,
    ) -> None:
        self._mj = import_mujoco()
        self.robot = robot
        self.built: BuiltModel = build_model(robot, body, servo, timestep)
        self._feedforward = (servo or ServoSettings()).feedforward
        self.model = self.built.model
        self.data = self._mj.MjData(self.model)
        mj = self._mj

        def actuators(prefix: str) -> np.ndarray:
            obj = mj.mjtObj.mjOBJ_ACTUATOR
            return np.array([mj.mj_name2id(self.model, obj, prefix + j.name) for j in robot.joints])

        self._vel_act, self._int_act = actuators(VEL_ACT), actuators(INT_ACT)
        self._integral = np.zeros(robot.n_joints)  # ∫(v − q̇)dt of each servo [rad or m]
        self.peak_effort = np.zeros(robot.n_joints)
        self.saturated_steps = 0
        self.steps = 0
        self.reset(robot.home)

    label = "mujoco"  # the plant's name in metrics.json
    tracking_margin = TRACKING_MARGIN  # [m]

    @property
    def timestep(self) -> float:
        """MuJoCo's integration step [s]."""
        return float(self.model.opt.timestep)

    def reset(self, q0: np.ndarray) -> None:
        """At rest at ``q0``, the servos' integrals and the statistics cleared."""
        q0 = self.robot.check_q(q0, "q0")
        mj = self._mj
        mj.mj_resetData(self.model, self.data)
        self.data.qpos[self.built.qpos_adr] = q0
        self._integral[:] = 0.0
        self._last_setpoint = np.zeros(self.robot.n_joints)
        mj.mj_forward(self.model, self.data)
        self.peak_effort[:] = 0.0
        self.saturated_steps = 0
        self.steps = 0

    def read(self) -> np.ndarray:
        """True joint positions (n,) [rad or m]."""
        return self.data.qpos[self.built.qpos_adr].copy()

    def velocity(self) -> np.ndarray:
        """True joint velocities (n,) [rad/s or m/s]."""
        return self.data.qvel[self.built.dof_adr].copy()

    def apply(self, v: np.ndarray, dt: float) -> None:
        """Servo to joint velocities ``v`` [rad/s or m/s] for ``dt`` [s], a multiple of the
        time step."""
        v = self.robot.check_q(v, "v")
        dt = positive("dt", dt)
        n_sub = self._steps_in(dt, "dt")
        setpoints = np.broadcast_to(v, (n_sub, len(v)))
        accel = None
        if self._feedforward:  # a step at the first MuJoCo step, then held
            accel = np.zeros_like(setpoints)
            accel[0] = (
                np.clip(v, -self.robot.v_max, self.robot.v_max) - self._last_setpoint
            ) / self.timestep
        self._track(setpoints, accel)

    def apply_stream(self, segment: ServoSegment) -> None:
        """Servo to the stream's set points: each servo sample ``segment.v[i]`` is the set
        point of the servo period that ends at ``segment.t[i]`` (the command sent for the
        coming period, as a robot's 1 kHz interface takes it), over whole MuJoCo steps."""
        period = float(segment.t[0])
        per = self._steps_in(period, "the servo period")
        v = np.asarray(segment.v, dtype=float)
        if v.ndim != 2 or v.shape[1] != self.robot.n_joints:
            raise InputError(f"segment.v must have shape (m, {self.robot.n_joints}), got {v.shape}")
        setpoints = np.repeat(v, per, axis=0)
        accel = None
        if self._feedforward:
            # Each period's set point is reached at its end: its mean acceleration from the one
            # before (the stream is jerk-limited, so this is within a_max).
            before = np.vstack([self._last_setpoint, v[:-1]])
            accel = np.repeat((v - before) / period, per, axis=0)
        self._track(setpoints, accel)

    def _model_effort(self, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """``M(q)·a + c(q, q̇) + d·v`` [N·m or N]: the effort the drives' dynamics model gives
        for set-point velocity ``v`` and acceleration ``a`` (mass matrix of MuJoCo's last step,
        armature included; Coriolis and centrifugal forces; viscous friction ``d``; gravity is
        compensated apart)."""
        full = np.zeros(self.model.nv)
        full[self.built.dof_adr] = a
        out = np.zeros(self.model.nv)
        self._mj.mj_mulM(self.model, self.data, out, full)
        out += self.data.qfrc_bias - self.data.qfrc_gravcomp
        dof = self.built.dof_adr
        return out[dof] + self.model.dof_damping[dof] * v

    def _steps_in(self, dt: float, name: str) -> int:
        n_sub = round(dt / self.timestep)
        if n_sub < 1 or abs(n_sub * self.timestep - dt) > 1e-9:
            raise InputError(
                f"{name} must be a whole multiple of the MuJoCo time step {self.timestep} s, "
                f"got {dt}"
            )
        return n_sub

    def _track(self, setpoints: np.ndarray, accel: np.ndarray | None = None) -> None:
        """One MuJoCo step per row of ``setpoints`` (N, n) [rad/s or m/s], with the set points'
        accelerations ``accel`` (N, n) [rad/s² or m/s²] fed forward through the mass matrix."""
        setpoints = np.clip(setpoints, -self.robot.v_max, self.robot.v_max)
        self._last_setpoint = setpoints[-1].copy()
        n_sub = len(setpoints)
        data, dof, effort, kp = self.data, self.built.dof_adr, self.built.effort, self.built.kp
        qadr = self.built.qpos_adr
        done = 0
        while done < n_sub:
            chunk = min(INTEGRAL_STEPS, n_sub - done)
            sp = setpoints[done : done + chunk]
            tau = data.qfrc_actuator[dof]  # total servo effort now
            saturated = np.abs(tau) >= effort * (1 - 1e-9)
            # Anti-windup: a saturated servo stops integrating an error that pushes it further.
            grow = ~saturated | (np.sign(sp[0] - data.qvel[dof]) != np.sign(tau))
            data.ctrl[self._int_act] = kp * self._integral
            q_before = data.qpos[qadr].copy()
            ff = None if accel is None else accel[done : done + chunk]
            if ff is None and np.all(sp == sp[0]):
                # A held set point: the whole chunk in MuJoCo's C loop.
                data.ctrl[self._vel_act] = sp[0]
                self._mj.mj_step(self.model, data, chunk)
            else:
                for i, row in enumerate(sp):
                    data.ctrl[self._vel_act] = row
                    if ff is not None:
                        data.ctrl[self._int_act] = kp * self._integral + self._model_effort(
                            row, ff[i]
                        )
                    self._mj.mj_step(self.model, data)
            # ∫(v − q̇)dt over the chunk, exactly: Σ v·Δt − Δq.
            self._integral += np.where(
                grow, sp.sum(axis=0) * self.timestep - (data.qpos[qadr] - q_before), 0.0
            )
            tau = np.abs(data.qfrc_actuator[dof])
            self.peak_effort = np.maximum(self.peak_effort, tau)
            self.saturated_steps += chunk * bool(np.any(tau >= effort * (1 - 1e-9)))
            done += chunk
        self.steps += n_sub
