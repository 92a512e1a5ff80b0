"""A MuJoCo model of a :class:`RobotModel`: one body per joint, capsule links, velocity servos.

The chain ``T = base · Π (placement_i · motion_i(q_i) · post_i) · tool`` maps onto MuJoCo's
bodies as follows: body i is the frame *after* joint i's motion, so its pose in body i−1 is
``post_{i−1} · placement_i`` (``base · placement_1`` for the first), and joint i sits at its
origin with the joint's axis. Link frame i is the site ``post_i`` in body i, the tool the site
``post_n · tool`` in body n and frame 0 the site ``base`` in the world body; so MuJoCo's sites
reproduce :meth:`RobotModel.frames` exactly (to rounding).

Every joint is driven by a velocity servo of limited bandwidth, the way a real robot's velocity
interface works: a PI loop on the velocity error plus gravity compensation and, for a stream,
the drives' dynamics model of the set points' motion,
``τ = clip(k_v (v_cmd − q̇) + k_p ∫(v_cmd − q̇) dt + g(q) + M(q)·a_cmd + c(q, q̇) + d·v_cmd,
±τ_max)``. The P part is MuJoCo's
``velocity`` actuator (integrated implicitly), the I part a ``motor`` actuator whose integral
the plant keeps, with anti-windup (:class:`~cnmpc.sim.mujoco_plant.MujocoPlant`), and g(q) is
MuJoCo's gravity compensation routed through the actuators (``actuatorgravcomp``); the joint's
``actuatorfrcrange`` clamps the total to the effort limit.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np

from cnmpc._validate import nonneg, positive
from cnmpc.errors import BackendUnavailableError, InputError
from cnmpc.robot import Joint, JointKind, RobotModel

#: Names of the MuJoCo elements, by joint name / link name.
SITE_PREFIX = "frame:"
VEL_ACT = "vel:"  # velocity actuators (the P part)
INT_ACT = "int:"  # motor actuators (the I part, integrated by the plant with anti-windup)
PLATFORM_LINK = "platform"


def import_mujoco() -> ModuleType:
    """The ``mujoco`` module, or an error naming the extra that installs it."""
    try:
        import mujoco
    except ImportError:
        raise BackendUnavailableError(
            "the mujoco plant needs MuJoCo, which is not installed: pip install cnmpc[sim]"
        ) from None
    return mujoco


@dataclass(frozen=True)
class BodySettings:
    """Geometry and mass of the simulated robot (not given by a kinematic model).

    Attributes:
        link_radius: radius of the capsule along each link, and of the sphere at a joint
            without a link segment [m].
        density: density of the link capsules [kg/m³]. With 0.06 m and 800 kg/m³ the
            LWR IV weighs 15.7 kg (the real one ~16 kg).
        platform_size: the platform box (x, y, z) [m], its frame on the floor at the centre.
        platform_mass: the platform box's mass [kg] (OmniRob ~250 kg).
        carriage_mass: mass of each of the two virtual carriages of the platform's x and y
            joints [kg] (MuJoCo needs mass on every moving body).
    """

    link_radius: float = 0.06
    density: float = 800.0
    platform_size: tuple[float, float, float] = (1.2, 0.7, 0.7)
    platform_mass: float = 250.0
    carriage_mass: float = 1.0

    def __post_init__(self) -> None:
        for name in ("link_radius", "density", "platform_mass", "carriage_mass"):
            positive(f"BodySettings.{name}", getattr(self, name))
        if len(self.platform_size) != 3:
            raise InputError(f"platform_size must be (x, y, z) [m], got {self.platform_size}")
        for s in self.platform_size:
            positive("BodySettings.platform_size", s)


@dataclass(frozen=True)
class ServoSettings:
    """The joint-velocity servo of every joint.

    Gains per joint from its mean effective inertia ``m̄_i`` (diagonal of the mass matrix,
    averaged over seeded random configurations): ``k_v = m̄_i·2π·bandwidth``,
    ``k_p = k_v·2π·bandwidth·integral_ratio``. Alone, ``k_v`` gives a first-order velocity
    response of ``bandwidth`` Hz; the integral removes the steady-state error (under load or
    model error) and makes the servo hold position at zero command.

    Attributes:
        bandwidth_hz: velocity-loop bandwidth at the mean inertia [Hz] (10–30 Hz is typical).
        integral_ratio: integral corner as a fraction of the bandwidth.
        accel_time: the effort limit lets a joint of mean inertia reach its velocity limit in
            this time, on top of the largest gravity load: ``τ_max = g_max + m̄·v_max/accel_time``
            [s]. Used when ``effort`` is None.
        platform_accel_time: the same for the platform's joints [s] (0.4 s: 2 m/s² for a
            heavy omnidirectional base at 0.8 m/s).
        effort: explicit effort limits per joint [N·m or N], or None.
        armature: reflected rotor inertia added to every revolute joint [kg·m²]; the default
            is a harmonic-drive joint's (rotor ~4·10⁻⁶ kg·m², ratio 160).
        damping: viscous joint friction [N·m·s/rad or N·s/m], which the servo must overcome.
        feedforward: add the drives' dynamics model for a stream's set points, as drives
            with one do: ``M(q)·a + c(q, q̇) + d·v`` (inertia, Coriolis and centrifugal forces,
            viscous friction) for set-point acceleration ``a`` and velocity ``v``. Without it
            the 20 Hz PI loop lags a stream that starts at the acceleration limit by up to
            19 mrad per 0.1 s sample (Panda, measured), where the plan assumes the stream is
            followed; with it the joints run ahead of the stream by half a servo period of
            motion (each set point is the velocity at its period's end) and stop where it does.
    """

    bandwidth_hz: float = 20.0
    integral_ratio: float = 0.2
    accel_time: float = 0.05
    platform_accel_time: float = 0.4
    effort: tuple[float, ...] | None = None
    armature: float = 0.1
    damping: float = 0.5
    feedforward: bool = True

    def __post_init__(self) -> None:
        positive("ServoSettings.bandwidth_hz", self.bandwidth_hz)
        positive("ServoSettings.integral_ratio", self.integral_ratio)
        positive("ServoSettings.accel_time", self.accel_time)
        positive("ServoSettings.platform_accel_time", self.platform_accel_time)
        nonneg("ServoSettings.armature", self.armature)
        nonneg("ServoSettings.damping", self.damping)
        if not isinstance(self.feedforward, bool):
            raise InputError(
                f"ServoSettings.feedforward must be True or False, got {self.feedforward!r}"
            )
        if self.effort is not None:
            for e in self.effort:
                positive("ServoSettings.effort", e)


@dataclass(frozen=True, eq=False)
class BuiltModel:
    """A compiled MuJoCo model of a robot and the servo numbers that went into it.

    Attributes:
        model: the ``mujoco.MjModel``.
        xml: its MJCF text (to inspect it or open it in MuJoCo's viewer).
        inertia: mean effective inertia per joint [kg·m² or kg].
        kv, kp: servo gains per joint [N·m·s/rad, N·m/rad or N·s/m, N/m].
        effort: effort limits per joint [N·m or N].
        site_names: MuJoCo site of each frame of :meth:`RobotModel.frames`.
        qpos_adr, dof_adr: address of each joint in ``qpos`` and ``qvel``.
    """

    model: Any
    xml: str
    inertia: np.ndarray
    kv: np.ndarray
    kp: np.ndarray
    effort: np.ndarray
    site_names: tuple[str, ...]
    qpos_adr: np.ndarray
    dof_adr: np.ndarray


def _pos_quat(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    mujoco = import_mujoco()
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(T[:3, :3]).ravel())
    return T[:3, 3].copy(), quat


def _set_pose(element: object, T: np.ndarray) -> None:
    element.pos, element.quat = _pos_quat(T)


def _spec(robot: RobotModel, body: BodySettings, servo: ServoSettings, timestep: float) -> Any:
    """The MjSpec of ``robot`` with servos of unit gains (scaled after the inertia is known)."""
    mujoco = import_mujoco()
    spec = mujoco.MjSpec()
    spec.modelname = robot.name
    spec.compiler.degree = False  # joint ranges in radians, as in RobotModel
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.gravity = [0.0, 0.0, -9.81]
    # Obstacles are virtual points; contacts (and self-collision) are not simulated.
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    site = spec.worldbody.add_site(name=SITE_PREFIX + "base")
    _set_pose(site, robot.base)
    parent, before = spec.worldbody, robot.base  # pose of the next body in ``parent``
    joints = robot.joints
    for i, j in enumerate(joints):
        b = parent.add_body(name=j.link)
        _set_pose(b, before @ j.placement)
        b.gravcomp = 1.0
        _add_joint(b, j, servo)
        last = i == len(joints) - 1
        post = j.post @ (robot.tool if last else joints[i + 1].placement)
        if i < robot.n_platform:
            _platform_geometry(b, i, robot.n_platform, body)
        else:
            _link_geometry(b, post[:3, 3], body)
        _set_pose(b.add_site(name=SITE_PREFIX + j.link), j.post)
        if last:
            _set_pose(b.add_site(name=SITE_PREFIX + "tool"), j.post @ robot.tool)
        _add_servo(spec, j)
        parent, before = b, j.post
    return spec


def _add_joint(b: Any, j: Joint, servo: ServoSettings) -> None:
    """Joint ``j`` at the origin of body ``b``, with its limits, friction and armature."""
    mujoco = import_mujoco()
    revolute = j.kind is JointKind.REVOLUTE
    kind = mujoco.mjtJoint.mjJNT_HINGE if revolute else mujoco.mjtJoint.mjJNT_SLIDE
    jt = b.add_joint(name=j.name, type=kind, axis=j.axis)
    if np.isfinite(j.lower) and np.isfinite(j.upper):
        jt.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        jt.range = [j.lower, j.upper]
    jt.actgravcomp = True  # gravity compensation is the servo's, within its effort limit
    jt.damping = [servo.damping, 0.0, 0.0]  # MuJoCo 4: polynomial in q̇, linear here
    if revolute:
        jt.armature = servo.armature


def _add_servo(spec: Any, j: Joint) -> None:
    """The P (``velocity``) and I (``motor``) actuators of joint ``j``, gains set later."""
    mujoco = import_mujoco()
    vel = spec.add_actuator(name=VEL_ACT + j.name, target=j.name)
    vel.trntype = mujoco.mjtTrn.mjTRN_JOINT
    vel.set_to_velocity(kv=1.0)  # its k_v(v − q̇) is integrated implicitly: stable at 1 kHz
    vel.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    vel.ctrlrange = [-j.velocity, j.velocity]
    integral = spec.add_actuator(name=INT_ACT + j.name, target=j.name)
    integral.trntype = mujoco.mjtTrn.mjTRN_JOINT
    integral.set_to_motor()  # torque k_p·∫(v − q̇)dt, integrated by the plant


def _link_geometry(b: object, end: np.ndarray, body: BodySettings) -> None:
    """A capsule from the body's origin to the next joint (a sphere where they coincide)."""
    mujoco = import_mujoco()
    r = body.link_radius
    if np.linalg.norm(end) > 1e-6:
        b.add_geom(
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=[0.0, 0.0, 0.0, *end],
            size=[r, 0.0, 0.0],
            density=body.density,
        )
    else:
        b.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[r, 0.0, 0.0], density=body.density)


def _platform_geometry(b: object, i: int, n_platform: int, body: BodySettings) -> None:
    """The platform box on its last (yaw) body, light carriages on the x and y bodies."""
    mujoco = import_mujoco()
    if i < n_platform - 1:
        b.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.05, 0, 0], mass=body.carriage_mass)
        return
    half = np.asarray(body.platform_size) / 2
    b.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX, pos=[0.0, 0.0, half[2]], size=half, mass=body.platform_mass
    )


def _inertia_and_gravity(
    model: Any, robot: RobotModel, qpos_adr: np.ndarray, dof_adr: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Mean diagonal of the mass matrix and largest gravity load per joint, over 64 seeded
    configurations within the limits (the platform's unlimited joints within ±π)."""
    mujoco = import_mujoco()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    lo = np.where(np.isfinite(robot.q_min), robot.q_min, -np.pi)
    hi = np.where(np.isfinite(robot.q_max), robot.q_max, np.pi)
    diag, grav = [], []
    for _ in range(64):
        data.qpos[qpos_adr] = rng.uniform(lo, hi)
        mujoco.mj_forward(model, data)
        diag.append(mass_diagonal(model, data)[dof_adr])
        grav.append(np.abs(data.qfrc_gravcomp[dof_adr]))
    return np.mean(diag, axis=0), np.max(grav, axis=0)


def mass_diagonal(model: object, data: object) -> np.ndarray:
    """Diagonal of the joint-space mass matrix (nv,) at ``data`` (after ``mj_forward``)."""
    mujoco = import_mujoco()
    e, out, res = np.zeros(model.nv), np.zeros(model.nv), np.zeros(model.nv)
    for i in range(model.nv):  # M·e_i, without relying on the sparse layout of M
        e[i] = 1.0
        mujoco.mj_mulM(model, data, res, e)
        out[i], e[i] = res[i], 0.0
    return out


def build_model(
    robot: RobotModel,
    body: BodySettings | None = None,
    servo: ServoSettings | None = None,
    timestep: float = 1e-3,
) -> BuiltModel:
    """Compile the MuJoCo model of ``robot``.

    Args:
        robot: the kinematic model; its limits become MuJoCo's joint and control ranges.
        body: link geometry and masses.
        servo: the velocity servos.
        timestep: MuJoCo's integration step [s].
    """
    if not isinstance(robot, RobotModel):
        raise InputError(f"robot must be a cnmpc.RobotModel, got {type(robot).__name__}")
    body = body or BodySettings()
    servo = servo or ServoSettings()
    timestep = positive("timestep", timestep)
    if servo.effort is not None and len(servo.effort) != robot.n_joints:
        raise InputError(
            f"ServoSettings.effort must have {robot.n_joints} entries (one per joint), "
            f"got {len(servo.effort)}"
        )
    spec = _spec(robot, body, servo, timestep)
    model = spec.compile()
    mujoco = import_mujoco()
    jid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j.name) for j in robot.joints]
    qpos_adr = model.jnt_qposadr[jid].copy()
    dof_adr = model.jnt_dofadr[jid].copy()
    inertia, gravity = _inertia_and_gravity(model, robot, qpos_adr, dof_adr)
    w = 2 * np.pi * servo.bandwidth_hz
    kv = inertia * w
    kp = kv * w * servo.integral_ratio
    if servo.effort is None:
        t_acc = np.where(
            np.arange(robot.n_joints) < robot.n_platform,
            servo.platform_accel_time,
            servo.accel_time,
        )
        effort = gravity + inertia * robot.v_max / t_acc
    else:
        effort = np.asarray(servo.effort, dtype=float)
    for i, j in enumerate(robot.joints):
        jt = spec.joint(j.name)
        jt.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
        jt.actfrcrange = [-effort[i], effort[i]]
        spec.actuator(VEL_ACT + j.name).set_to_velocity(kv=float(kv[i]))
    model = spec.compile()
    sites = tuple(SITE_PREFIX + name for name in robot.link_names)
    return BuiltModel(model, spec.to_xml(), inertia, kv, kp, effort, sites, qpos_adr, dof_adr)
