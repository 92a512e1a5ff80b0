"""Reading a serial chain from a URDF file with Pinocchio (what :mod:`cnmpc.robot.urdf` describes).

:func:`read_chain` returns the chain's joints, tool transform and Pinocchio model, not a
:class:`~cnmpc.robot.model.RobotModel`, so that ``RobotModel.from_urdf`` can build one from it
without an import cycle.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from cnmpc import limits
from cnmpc._validate import in_range
from cnmpc.errors import RobotModelError
from cnmpc.robot.frame_names import BASE_LINK, TOOL_LINK
from cnmpc.robot.joint import Joint, JointKind
from cnmpc.robot.visual import Visual, urdf_visuals
from cnmpc.robot.visual import package_dirs as visual_package_dirs

_BODY = pin.FrameType.BODY
_JOINT = pin.FrameType.JOINT
_ALLOWED = "revolute, continuous, prismatic and fixed"
#: Pinocchio joint model names (without ``JointModel``) → URDF-style names, for messages.
_UNSUPPORTED = {
    "FreeFlyer": "floating",
    "Planar": "planar",
    "Spherical": "spherical",
    "SphericalZYX": "spherical",
    "Mimic": "mimic",
    "Translation": "translation",
    "Helical": "helical",
    "Universal": "universal",
    "Composite": "composite",
}
_AXIS_TOL = 1e-12


class UrdfChain(NamedTuple):
    """The serial chain of a URDF from a base link to a tip link, with its Pinocchio model.

    Attributes:
        path: the URDF file.
        model: Pinocchio's model of the whole URDF.
        joints: the chain's moving joints, as in the RobotModel.
        tool: 4×4 transform from the last link frame to the tip link [m].
        link_frames: Pinocchio frame ids of our link frames 0..n (the base link, then each
            moving joint's child link).
        dirs: where mesh files are looked for (``package://`` names).
    """

    path: Path
    model: pin.Model
    joints: tuple[Joint, ...]
    tool: np.ndarray
    link_frames: tuple[int, ...]
    dirs: tuple[str, ...]

    @property
    def link_names(self) -> tuple[str, ...]:
        """Our names of the link frames 0..n (``"base"``, then each joint's link)."""
        return (BASE_LINK, *(j.link for j in self.joints))

    def visuals(self) -> tuple[Visual, ...]:
        """The links' ``<visual>`` meshes and shapes (Pinocchio loads every mesh)."""
        return urdf_visuals(
            self.model, self.path, self.link_frames, self.link_names, list(self.dirs)
        )


def read_chain(
    path: str | os.PathLike[str],
    tip_link: str,
    base_link: str | None = None,
    v_max_default: float = 1.0,
    package_dirs: Sequence[str | os.PathLike[str]] = (),
) -> UrdfChain:
    """The serial chain from ``base_link`` (default: the URDF root) to ``tip_link`` of a URDF
    file (see :func:`cnmpc.robot.urdf.load_urdf` for how it maps onto a RobotModel).

    Args:
        path: the URDF file.
        tip_link: the link whose frame is the end effector (``"tool"``).
        base_link: the link whose frame is the robot's world frame; default the URDF root.
        v_max_default: velocity limit [rad/s or m/s] for joints whose URDF gives none.
        package_dirs: folders holding the packages of ``package://NAME/...`` mesh names, searched
            before the URDF's folder and its ancestors.

    Raises:
        RobotModelError: the file is missing, unreadable or not a URDF; a link is unknown;
            ``base_link`` is not an ancestor of ``tip_link``; the chain has an unsupported
            joint (floating, planar, spherical, mimic, ...) or no moving joint.
    """
    v_default = in_range("v_max_default", v_max_default, limits.VELOCITY)
    model = _parse(path)
    tip = _body_frame(model, tip_link, "tip_link")
    ancestors = _ancestor_bodies(model, tip)
    base = ancestors[-1] if base_link is None else _body_frame(model, base_link, "base_link")
    if base not in ancestors:
        names = [model.frames[f].name for f in ancestors[1:]]
        raise RobotModelError(
            f"base_link {base_link!r} is not an ancestor of tip_link {tip_link!r}; "
            f"its ancestors are {names}"
        )
    chain = _frames_between(model, base, tip)
    joints, tool = _chain_joints(model, chain, v_default)
    joints = _rename_links(joints, _all_links(model))
    # Our link frames: the base link, then the child link after each joint frame.
    link_frames = [chain[0]]
    link_frames += [chain[k + 1] for k, f in enumerate(chain) if model.frames[f].type == _JOINT]
    dirs = visual_package_dirs(Path(path), package_dirs)
    return UrdfChain(Path(path), model, joints, tool, tuple(link_frames), tuple(dirs))


# -- parsing and frame lookup --------------------------------------------------------------------
def _parse(path: object) -> pin.Model:
    """Pinocchio model of a URDF file, mimic joints kept as mimic joints."""
    if not isinstance(path, str | os.PathLike):
        raise RobotModelError(f"URDF path must be a str or path, got {path!r}")
    p = Path(path)
    if not p.is_file():
        raise RobotModelError(f"URDF file {str(p)!r} does not exist or is not a file")
    try:
        p.open("rb").close()
    except OSError as e:
        raise RobotModelError(f"cannot read URDF file {str(p)!r}: {e.strerror}") from None
    try:
        return _build(str(p))
    except (ValueError, RuntimeError) as e:
        detail = " ".join(str(e).split())
        raise RobotModelError(f"{str(p)!r} is not a valid URDF file: {detail}") from None


def _build(path: str) -> pin.Model:
    """Pinocchio's URDF model; mimic joints are only detected where Pinocchio supports them."""
    try:
        return pin.buildModelFromUrdf(path, mimic=True)
    except TypeError:  # a Pinocchio without the ``mimic`` argument (Boost ArgumentError)
        return pin.buildModelFromUrdf(path)


def _all_links(model: pin.Model) -> list[str]:
    """Names of every URDF link (Pinocchio body frame)."""
    return [f.name for f in model.frames if f.type == _BODY]


def _body_frame(model: pin.Model, link: object, what: str) -> int:
    """Frame id of the link named ``link``."""
    if not isinstance(link, str) or not model.existFrame(link, _BODY):
        links = _all_links(model)
        shown = ", ".join(links[:20]) + (f", ... ({len(links)} in all)" if len(links) > 20 else "")
        raise RobotModelError(
            f"{what} {link!r} is not a link of URDF robot {model.name!r}; links are: {shown}"
        )
    return model.getFrameId(link, _BODY)


def _ancestor_bodies(model: pin.Model, frame: int) -> list[int]:
    """Body frames from ``frame`` (included) up to the URDF root link (last)."""
    bodies = []
    while frame != 0:
        if model.frames[frame].type == _BODY:
            bodies.append(frame)
        frame = model.frames[frame].parentFrame
    return bodies


def _frames_between(model: pin.Model, base: int, tip: int) -> list[int]:
    """Frame ids from ``base`` to ``tip`` (both included), root to leaf."""
    frames = [tip]
    while frames[-1] != base:
        frames.append(model.frames[frames[-1]].parentFrame)
    return frames[::-1]


# -- joints --------------------------------------------------------------------------------------
def _chain_joints(
    model: pin.Model, chain: list[int], v_default: float
) -> tuple[tuple[Joint, ...], np.ndarray]:
    """The moving joints along ``chain`` and the tool transform (4×4) after the last one."""
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    prev = model.frames[chain[0]].placement  # base link in its parent joint's frame
    joints = []
    for k, fid in enumerate(chain):
        frame = model.frames[fid]
        if frame.type != pin.FrameType.JOINT:
            continue
        child = model.frames[chain[k + 1]]
        jid = frame.parentJoint
        placement = prev.inverse() * model.jointPlacements[jid]
        joints.append(_joint(model, data, jid, placement.homogeneous, child, v_default))
        prev = child.placement
    base, tip = (model.frames[chain[i]].name for i in (0, -1))
    if not joints:
        raise RobotModelError(
            f"no moving joint between base_link {base!r} and tip_link {tip!r}; "
            "a robot needs at least one revolute, continuous or prismatic joint"
        )
    tool = prev.inverse() * model.frames[chain[-1]].placement
    return tuple(joints), np.array(tool.homogeneous)


def _joint(
    model: pin.Model,
    data: pin.Data,
    jid: int,
    placement: np.ndarray,
    child: pin.Frame,
    v_default: float,
) -> Joint:
    """One :class:`Joint` from Pinocchio joint ``jid``, whose child link frame is ``child``."""
    kind, axis, continuous = _kind_and_axis(model, data, jid)
    lower, upper = _limits(model, jid, continuous)
    velocity = float(model.velocityLimit[model.idx_vs[jid]])
    if not (np.isfinite(velocity) and velocity > 0):
        velocity = v_default
    return Joint(
        name=model.names[jid],
        kind=kind,
        axis=axis,
        placement=np.array(placement),
        post=np.array(child.placement.homogeneous),
        lower=lower,
        upper=upper,
        velocity=velocity,
        link=child.name,
    )


def _kind_and_axis(
    model: pin.Model, data: pin.Data, jid: int
) -> tuple[JointKind, np.ndarray, bool]:
    """Kind, unit axis in the joint frame and whether it is continuous, from the motion subspace."""
    short = model.joints[jid].shortname().removeprefix("JointModel")
    nq, nv = model.nqs[jid], model.nvs[jid]
    continuous = nq == 2 and ("Unbounded" in short or short.startswith("RUB"))
    if nv == 1 and (nq == 1 or continuous):
        S = np.asarray(data.joints[jid].S, dtype=float).reshape(6)
        lin, ang = S[:3], S[3:]
        if np.linalg.norm(ang) < _AXIS_TOL < np.linalg.norm(lin):
            return JointKind.PRISMATIC, lin / np.linalg.norm(lin), False
        if np.linalg.norm(lin) < _AXIS_TOL < np.linalg.norm(ang):
            return JointKind.REVOLUTE, ang / np.linalg.norm(ang), continuous
    label = next((v for k, v in _UNSUPPORTED.items() if short.startswith(k)), short)
    raise RobotModelError(
        f"joint {model.names[jid]!r} has unsupported type {label!r} (Pinocchio {short}); "
        f"allowed joint types are {_ALLOWED}"
    )


def _limits(model: pin.Model, jid: int, continuous: bool) -> tuple[float, float]:
    """Position limits [rad or m]; ±inf for continuous joints and for an empty range."""
    if continuous:
        return -np.inf, np.inf
    i = model.idx_qs[jid]
    lower, upper = float(model.lowerPositionLimit[i]), float(model.upperPositionLimit[i])
    if lower == upper:
        return -np.inf, np.inf
    return lower, upper


def _rename_links(joints: tuple[Joint, ...], urdf_links: list[str]) -> tuple[Joint, ...]:
    """Rename child links called ``"base"`` or ``"tool"`` to ``"urdf_base"``/``"urdf_tool"``."""
    taken = {*urdf_links, BASE_LINK, TOOL_LINK}
    renamed = []
    for j in joints:
        if j.link in (BASE_LINK, TOOL_LINK):
            new = f"urdf_{j.link}"
            while new in taken:
                new = f"urdf_{new}"
            taken.add(new)
            j = replace(j, link=new)
        renamed.append(j)
    return tuple(renamed)
