"""RobotModel: a serial chain of revolute and prismatic joints with numeric and symbolic kinematics."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path

import casadi as cs
import numpy as np

from cnmpc import limits
from cnmpc._validate import as_array, as_vector, in_range
from cnmpc.collision.sphere import CollisionModel, CollisionSphere
from cnmpc.errors import RobotModelError
from cnmpc.robot import transforms as tf
from cnmpc.robot.frame_names import BASE_LINK, TOOL_LINK
from cnmpc.robot.joint import Joint, JointKind
from cnmpc.robot.test_point import TestPoint
from cnmpc.robot.visual import Visual


@dataclass(frozen=True, eq=False)
class RobotModel:
    """A kinematic chain ``T(q) = base · Π_i (placement_i · motion_i(q_i) · post_i) · tool``.

    Attributes:
        name: a short name, e.g. ``"lwr4"``.
        joints: the joints from base to tip.
        base: 4×4 transform from the world to the chain's base frame.
        tool: 4×4 transform from the last link frame to the tool (end-effector) frame.
        home: home configuration ``q_h`` [rad or m], pulled towards by the ``Qq`` term.
        test_points: default test points for obstacle avoidance.
        n_platform: number of leading omnidirectional-platform joints (0, or 3 for x, y, yaw).
        visuals: the links' meshes and shapes for the viewer (from a URDF), or none.
        collision: spheres on the links and the pairs checked for self-collision
            (:mod:`cnmpc.collision`), or None.

    Link frames are named: ``"base"`` (frame 0), each joint's ``link`` (frame i), and
    ``"tool"`` (the end effector).
    """

    name: str
    joints: tuple[Joint, ...]
    base: np.ndarray = field(default_factory=lambda: np.eye(4))
    tool: np.ndarray = field(default_factory=lambda: np.eye(4))
    home: np.ndarray | None = None
    test_points: tuple[TestPoint, ...] = ()
    n_platform: int = 0
    visuals: tuple[Visual, ...] = ()
    collision: CollisionModel | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str):
            raise RobotModelError(f"robot name must be a string, got {self.name!r}")
        object.__setattr__(self, "joints", tuple(self.joints))
        if not self.joints:
            raise RobotModelError("a robot needs at least one joint")
        for j in self.joints:
            if not isinstance(j, Joint):
                raise RobotModelError(f"joints must be cnmpc.Joint, got {type(j).__name__}")
        for name in ("base", "tool"):
            if not tf.is_transform(getattr(self, name)):
                raise RobotModelError(f"RobotModel.{name} must be a 4×4 rigid transform")
        for j in self.joints:
            if not j.lower <= j.upper:
                raise RobotModelError(
                    f"joint {j.name!r}: lower limit {j.lower} must be ≤ upper limit {j.upper}"
                )
            if not (np.isfinite(j.velocity) and j.velocity > 0):
                raise RobotModelError(
                    f"joint {j.name!r}: velocity limit must be finite and > 0, got {j.velocity}"
                )
        names = [BASE_LINK, *(j.link for j in self.joints)]
        if len(set(names)) != len(names) or TOOL_LINK in names:
            raise RobotModelError(f"link names must be unique and not {TOOL_LINK!r}, got {names}")
        home = (
            np.zeros(self.n_joints)
            if self.home is None
            else as_vector("home", self.home, self.n_joints)
        )
        home = np.clip(home, self.q_min, self.q_max)
        object.__setattr__(self, "home", home)
        object.__setattr__(self, "test_points", tuple(self.test_points))
        for p in self.test_points:
            if not isinstance(p, TestPoint):
                raise RobotModelError(
                    f"test_points must be cnmpc.TestPoint, got {type(p).__name__}"
                )
            self.link_index(p.link)
        object.__setattr__(self, "visuals", tuple(self.visuals))
        for v in self.visuals:
            if not isinstance(v, Visual):
                raise RobotModelError(f"visuals must be cnmpc Visual, got {type(v).__name__}")
            self.link_index(v.link)
        if self.collision is not None:
            if not isinstance(self.collision, CollisionModel):
                raise RobotModelError(
                    f"collision must be a cnmpc CollisionModel or None, got "
                    f"{type(self.collision).__name__}"
                )
            for sphere in self.collision.spheres:
                self.link_index(sphere.link)

    # -- construction ---------------------------------------------------------------------------
    @classmethod
    def from_dh(
        cls,
        rows: Sequence[Sequence[float]],
        *,
        kinds: Sequence[str] | None = None,
        q_min: Sequence[float] | None = None,
        q_max: Sequence[float] | None = None,
        v_max: Sequence[float] | float = 1.0,
        a_max: Sequence[float] | float | None = None,
        j_max: Sequence[float] | float | None = None,
        base: np.ndarray | None = None,
        tool: np.ndarray | None = None,
        home: Sequence[float] | None = None,
        name: str = "dh-robot",
        test_points: Sequence[TestPoint] = (),
    ) -> RobotModel:
        """Build a robot from standard DH rows ``(a [m], alpha [rad], d [m], theta [rad])``.

        ``kinds`` gives ``"revolute"`` (default) or ``"prismatic"`` per row. Limits in rad or m,
        velocity limits in rad/s or m/s, acceleration limits ``a_max`` in rad/s² or m/s² and
        jerk limits ``j_max`` in rad/s³ or m/s³ (a scalar or one per joint; a controller needs
        both).
        """
        from cnmpc.robot.dh import dh_joints

        joints = dh_joints(rows, kinds=kinds, q_min=q_min, q_max=q_max, v_max=v_max)
        joints = _with_joint_limits(joints, a_max, j_max)
        return cls(
            name=name,
            joints=joints,
            base=np.eye(4) if base is None else as_array("base", base, (4, 4)),
            tool=np.eye(4) if tool is None else as_array("tool", tool, (4, 4)),
            home=None if home is None else np.asarray(home, dtype=float),
            test_points=tuple(test_points),
        )

    @classmethod
    def from_urdf(
        cls,
        path: str | Path,
        tip_link: str,
        base_link: str | None = None,
        *,
        a_max: Sequence[float] | float | None = None,
        j_max: Sequence[float] | float | None = None,
        name: str | None = None,
        home: Sequence[float] | np.ndarray | None = None,
        test_points: Sequence[TestPoint] = (),
        v_max_default: float = 1.0,
        package_dirs: Sequence[str | os.PathLike[str]] = (),
        visuals: bool = True,
        collision: bool = True,
        collision_tolerance: float = 0.01,
        srdf: str | os.PathLike[str] | None = None,
    ) -> RobotModel:
        """Read the chain from ``base_link`` (default: the URDF root) to ``tip_link`` of a URDF
        (how it maps onto a RobotModel: :mod:`cnmpc.robot.urdf`).

        Args:
            path: the URDF file.
            tip_link: the link whose frame is the end effector (``"tool"``).
            base_link: the link whose frame is the robot's world frame; default the URDF root.
            a_max, j_max: acceleration [rad/s² or m/s²] and jerk limits [rad/s³ or m/s³], a
                scalar or one per moving joint. A URDF carries none; a controller needs both.
            name: the robot's name; default the URDF ``<robot name>``.
            home: home configuration [rad or m], one entry per moving joint of the chain.
            test_points: test points on the chain's links (``"base"``, the child links,
                ``"tool"``).
            v_max_default: velocity limit [rad/s or m/s] for joints whose URDF gives none.
            package_dirs: folders holding the packages of ``package://NAME/...`` mesh names,
                searched before the URDF's folder and its ancestors.
            visuals: read the visual geometry (Pinocchio loads every mesh, once per file).
            collision: fit collision spheres to the ``<collision>`` geometry
                (:mod:`cnmpc.collision`; cached on disk); none if the URDF has no such geometry.
            collision_tolerance: the spheres' excess tolerance [m] (:mod:`cnmpc.collision.fit`).
            srdf: an SRDF file whose ``disable_collisions`` choose the self-collision pairs;
                without one they are sampled (:mod:`cnmpc.collision.pairs`).

        Raises:
            RobotModelError: the file is missing, unreadable or not a URDF; a link is unknown;
                ``base_link`` is not an ancestor of ``tip_link``; the chain has an unsupported
                joint (floating, planar, spherical, mimic, ...) or no moving joint; the SRDF is
                invalid or names a link the URDF lacks.
        """
        # Lower layers only: the reader and the collision package build on this class without
        # importing it at run time.
        from cnmpc.collision.build import urdf_collision_or_warn
        from cnmpc.robot.urdf_read import read_chain

        tolerance = in_range("collision_tolerance", collision_tolerance, limits.TOLERANCE)
        chain = read_chain(path, tip_link, base_link, v_max_default, package_dirs)
        robot = cls(
            name=name or chain.model.name or Path(path).stem,
            joints=chain.joints,
            tool=chain.tool,
            home=None if home is None else np.asarray(home, dtype=float),
            test_points=tuple(test_points),
            visuals=chain.visuals() if visuals else (),
        ).with_limits(a_max=a_max, j_max=j_max)
        if not collision:
            return robot
        model = urdf_collision_or_warn(robot, chain, tolerance=tolerance, srdf=srdf)
        return robot if model is None else replace(robot, collision=model)

    def with_limits(
        self,
        *,
        a_max: Sequence[float] | float | None = None,
        j_max: Sequence[float] | float | None = None,
    ) -> RobotModel:
        """This robot with acceleration limits ``a_max`` [rad/s² or m/s²] and jerk limits
        ``j_max`` [rad/s³ or m/s³] (a scalar or one per joint); ``None`` keeps the current
        ones."""
        return replace(self, joints=_with_joint_limits(self.joints, a_max, j_max))

    def with_omni_base(
        self,
        mount: np.ndarray | None = None,
        *,
        v_xy: float = 0.8,
        v_yaw: float = 1.0,
        a_xy: float | None = None,
        a_yaw: float | None = None,
        j_xy: float | None = None,
        j_yaw: float | None = None,
        platform_points: Sequence[TestPoint] = (),
        platform_spheres: Sequence[CollisionSphere] = (),
        name: str | None = None,
    ) -> RobotModel:
        """This arm on an omnidirectional platform: prismatic x, prismatic y, revolute yaw.

        Args:
            mount: 4×4 transform from the platform frame to the arm's base frame.
            v_xy: platform translation speed limit per axis [m/s].
            v_yaw: platform yaw rate limit [rad/s].
            a_xy, a_yaw: platform acceleration limits [m/s², rad/s²]; ``None``: not given.
            j_xy, j_yaw: platform jerk limits [m/s³, rad/s³]; ``None``: not given.
            platform_points: test points on the platform, in link ``"platform"``.
            platform_spheres: collision spheres of the platform, in link ``"platform"``; they
                are checked against every arm link but the first (:mod:`cnmpc.collision.mobile`).
        """
        if self.n_platform:
            raise RobotModelError(f"robot {self.name!r} already has an omnidirectional base")
        mount = np.eye(4) if mount is None else as_array("mount", mount, (4, 4))
        if not tf.is_transform(mount):
            raise RobotModelError("mount must be a 4×4 rigid transform")
        ex, ey, ez = np.eye(3)
        platform = (
            Joint(
                "base_x",
                JointKind.PRISMATIC,
                ex,
                velocity=v_xy,
                link="platform_x",
                acceleration=a_xy,
                jerk=j_xy,
            ),
            Joint(
                "base_y",
                JointKind.PRISMATIC,
                ey,
                velocity=v_xy,
                link="platform_y",
                acceleration=a_xy,
                jerk=j_xy,
            ),
            Joint(
                "base_yaw",
                JointKind.REVOLUTE,
                ez,
                velocity=v_yaw,
                link="platform",
                acceleration=a_yaw,
                jerk=j_yaw,
            ),
        )
        first = replace(self.joints[0], placement=mount @ self.base @ self.joints[0].placement)
        # Points on the arm's fixed base now ride on the platform.
        arm_base = mount @ self.base
        arm_points = tuple(
            replace(p, link="platform", offset=arm_base[:3, :3] @ p.offset + arm_base[:3, 3])
            if p.link == BASE_LINK
            else p
            for p in self.test_points
        )
        home = np.concatenate([np.zeros(3), self.home])
        visuals = tuple(
            replace(v, link="platform", origin=arm_base @ v.origin) if v.link == BASE_LINK else v
            for v in self.visuals
        )
        from cnmpc.collision.mobile import on_platform

        collision = on_platform(self.collision, arm_base, platform_spheres, self.joints[0].link)
        return RobotModel(
            name=name or f"mobile-{self.name}",
            joints=(*platform, first, *self.joints[1:]),
            tool=self.tool,
            home=home,
            test_points=(*platform_points, *arm_points),
            n_platform=3,
            visuals=visuals,
            collision=collision,
        )

    # -- sizes and limits -----------------------------------------------------------------------
    @property
    def n_joints(self) -> int:
        """Number of joints n."""
        return len(self.joints)

    @cached_property
    def q_min(self) -> np.ndarray:
        """Lower position limits [rad or m], shape (n,)."""
        return np.array([j.lower for j in self.joints])

    @cached_property
    def q_max(self) -> np.ndarray:
        """Upper position limits [rad or m], shape (n,)."""
        return np.array([j.upper for j in self.joints])

    @cached_property
    def v_max(self) -> np.ndarray:
        """Velocity limits [rad/s or m/s], shape (n,)."""
        return np.array([j.velocity for j in self.joints])

    @property
    def has_dynamic_limits(self) -> bool:
        """True when every joint has an acceleration and a jerk limit."""
        return all(j.acceleration is not None and j.jerk is not None for j in self.joints)

    def check_dynamic_limits(self) -> RobotModel:
        """This robot, or a :class:`RobotModelError` naming the joints without an acceleration
        or jerk limit."""
        _ = self.a_max, self.j_max
        return self

    @cached_property
    def a_max(self) -> np.ndarray:
        """Acceleration limits [rad/s² or m/s²], shape (n,); an error if a joint has none."""
        return self._dynamic_limit("acceleration", "a_max", "rad/s² or m/s²")

    @cached_property
    def j_max(self) -> np.ndarray:
        """Jerk limits [rad/s³ or m/s³], shape (n,); an error if a joint has none."""
        return self._dynamic_limit("jerk", "j_max", "rad/s³ or m/s³")

    def _dynamic_limit(self, attr: str, key: str, unit: str) -> np.ndarray:
        missing = [j.name for j in self.joints if getattr(j, attr) is None]
        if missing:
            raise RobotModelError(
                f"robot {self.name!r} has no {attr} limit ({key} [{unit}]) for joints "
                f"{missing}; give {key} (a scalar or one per joint) to RobotModel.from_urdf/"
                f"from_dh/with_limits, or [robot] {key} in a scenario file"
            )
        return np.array([getattr(j, attr) for j in self.joints])

    @cached_property
    def link_names(self) -> tuple[str, ...]:
        """Names of the link frames 0..n, then ``"tool"``."""
        return (BASE_LINK, *(j.link for j in self.joints), TOOL_LINK)

    def link_index(self, link: str | int) -> int:
        """Index of a link frame (0 = base, n = last link, n+1 = tool)."""
        if isinstance(link, int | np.integer) and not isinstance(link, bool):
            if 0 <= link <= self.n_joints + 1:
                return int(link)
            raise RobotModelError(f"link index {link} out of range 0..{self.n_joints + 1}")
        try:
            return self.link_names.index(link)
        except ValueError:
            raise RobotModelError(
                f"robot {self.name!r} has no link {link!r}; links are {list(self.link_names)}"
            ) from None

    def check_q(self, q: object, name: str = "q") -> np.ndarray:
        """``q`` as a finite vector of length n (a copy), or an :class:`InputError` naming it."""
        if type(q) is np.ndarray and q.dtype == np.float64 and q.shape == (self.n_joints,):
            # A control step's usual input, at half as_array's cost (1.5 against 2.8 µs): a
            # finite q·q means every entry is finite; else (or if it overflows, which NumPy
            # warns of, as in all_finite) as_array says.
            copy = q.copy()
            if math.isfinite(copy @ copy):
                return copy
        return as_array(name, q, (self.n_joints,))

    # -- kinematics -----------------------------------------------------------------------------
    def link_frames_sym(self, q: cs.SX) -> list[cs.SX]:
        """Symbolic 4×4 world poses of the frames 0..n and the tool, for symbolic ``q`` (n×1)."""
        T: tf.Matrix = cs.SX(self.base)
        frames = [T]
        for i, j in enumerate(self.joints):
            T = tf.compose(
                tf.compose(tf.compose(T, cs.SX(j.placement)), j.motion(q[i])), cs.SX(j.post)
            )
            frames.append(T)
        frames.append(tf.compose(T, cs.SX(self.tool)))
        return frames

    def frame_sym(self, q: cs.SX, link: str | int = TOOL_LINK) -> cs.SX:
        """Symbolic 4×4 world pose of one link frame."""
        return self.link_frames_sym(q)[self.link_index(link)]

    def point_sym(self, q: cs.SX, link: str | int, offset: np.ndarray) -> cs.SX:
        """Symbolic world position (3×1) of a point fixed at ``offset`` [m] in a link frame (33)."""
        T = self.frame_sym(q, link)
        return T[:3, :3] @ cs.DM(np.asarray(offset, dtype=float)) + T[:3, 3]

    @cached_property
    def _q_sym(self) -> cs.SX:
        return cs.SX.sym("q", self.n_joints)

    @cached_property
    def _fk_fun(self) -> cs.Function:
        q = self._q_sym
        return cs.Function("fk", [q], self.link_frames_sym(q))

    def fk(self, q: object, link: str | int = TOOL_LINK) -> np.ndarray:
        """World pose (4×4) of a link frame, by default the end effector, at ``q``."""
        q = self.check_q(q)
        return np.array(self._fk_fun(q)[self.link_index(link)])

    def frames(self, q: object) -> list[np.ndarray]:
        """World poses (4×4) of every frame 0..n and the tool at ``q``."""
        return [np.array(T) for T in self._fk_fun(self.check_q(q))]

    def test_point_positions(
        self, q: object, points: Sequence[TestPoint] | None = None
    ) -> np.ndarray:
        """World positions (m, 3) of test points at ``q`` [m]."""
        pts = self.test_points if points is None else points
        frames = self.frames(q)
        return np.array(
            [
                frames[self.link_index(p.link)][:3, :3] @ p.offset
                + frames[self.link_index(p.link)][:3, 3]
                for p in pts
            ]
        ).reshape(-1, 3)

    def platform_command(self, q: np.ndarray, v: np.ndarray) -> np.ndarray | None:
        """Platform velocity (v_x, v_y, v_yaw) in the platform frame, eq. (38); None if fixed."""
        if not self.n_platform:
            return None
        # On floats: NumPy's scalar arithmetic costs ~1 µs an operation here, every step.
        yaw, vx, vy = float(q[2]), float(v[0]), float(v[1])
        c, s = math.cos(yaw), math.sin(yaw)
        return np.array([c * vx + s * vy, -s * vx + c * vy, float(v[2])])


def _with_joint_limits(
    joints: Sequence[Joint],
    a_max: Sequence[float] | float | None,
    j_max: Sequence[float] | float | None,
) -> tuple[Joint, ...]:
    """``joints`` with acceleration and jerk limits set (``None`` keeps each joint's own)."""
    n = len(joints)
    acc = None if a_max is None else _positive_limits("a_max", a_max, n, "rad/s² or m/s²")
    jerk = None if j_max is None else _positive_limits("j_max", j_max, n, "rad/s³ or m/s³")
    return tuple(
        replace(
            j,
            acceleration=j.acceleration if acc is None else float(acc[i]),
            jerk=j.jerk if jerk is None else float(jerk[i]),
        )
        for i, j in enumerate(joints)
    )


def _positive_limits(name: str, value: object, n: int, unit: str) -> np.ndarray:
    """A limit vector of length n, every entry finite and > 0."""
    arr = as_vector(name, value, n)
    if np.any(arr <= 0):
        raise RobotModelError(f"{name} must be > 0 [{unit}] for every joint, got {arr}")
    return arr
