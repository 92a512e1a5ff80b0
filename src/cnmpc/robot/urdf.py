"""Serial chains read from URDF files, parsed by Pinocchio.

:func:`load_urdf` takes the chain of joints from a base link to a tip link of a URDF and turns
it into a :class:`~cnmpc.robot.model.RobotModel`:

* the base link's frame is the robot's world frame (``RobotModel.base`` is the identity) and
  its frame 0, named ``"base"``;
* each revolute, continuous or prismatic joint becomes a :class:`~cnmpc.robot.joint.Joint`
  whose ``placement`` is the URDF joint origin (for the first joint: relative to the base link,
  including any fixed joints in between), whose ``axis`` is the unit URDF axis in the joint
  frame and whose ``link`` is the name of its child link;
* fixed joints are folded into the next placement (or into ``tool``);
* ``RobotModel.tool`` is the fixed transform from the last moving joint's child link to the tip
  link, whose frame is the robot's ``"tool"`` frame;
* ``RobotModel.visuals`` are the links' ``<visual>`` meshes and shapes
  (:mod:`cnmpc.robot.visual`), mesh files found via ``package_dirs``, the URDF's folder and the
  folders above it.

Units are the URDF's: metres, radians, m/s and rad/s.

A continuous joint becomes a revolute joint with limits ±inf. A revolute or prismatic joint
whose ``<limit>`` has ``lower == upper`` (urdfdom reports 0, 0 when the attributes are absent)
is read as unlimited. A velocity limit that is 0, missing or infinite becomes ``v_max_default``.

Link names must be unique and differ from RobotModel's reserved frame names ``"base"`` and
``"tool"``: a chain link of the URDF named ``"base"`` or ``"tool"`` is renamed ``"urdf_base"``
or ``"urdf_tool"`` (with more ``"urdf_"`` prefixes if that name is taken too). Test points
must use the renamed link names.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from importlib.resources import files
from pathlib import Path

import numpy as np

from cnmpc.errors import RobotModelError
from cnmpc.robot.model import RobotModel
from cnmpc.robot.test_point import TestPoint


def bundled_urdf(name: str) -> Path:
    """Path of a URDF shipped with cnmpc in ``cnmpc/data``, e.g. ``bundled_urdf("lwr4")``."""
    path = Path(str(files("cnmpc") / "data" / f"{name}.urdf"))
    if not path.is_file():
        raise RobotModelError(f"cnmpc ships no URDF named {name!r} (looked for {str(path)!r})")
    return path


def load_urdf(
    path: str | os.PathLike[str],
    *,
    tip_link: str,
    base_link: str | None = None,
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
    """Read the serial chain from ``base_link`` to ``tip_link`` of a URDF file: the same as
    :meth:`RobotModel.from_urdf <cnmpc.robot.model.RobotModel.from_urdf>`, whose docstring
    lists the arguments."""
    return RobotModel.from_urdf(
        path,
        tip_link,
        base_link,
        a_max=a_max,
        j_max=j_max,
        name=name,
        home=home,
        test_points=test_points,
        v_max_default=v_max_default,
        package_dirs=package_dirs,
        visuals=visuals,
        collision=collision,
        collision_tolerance=collision_tolerance,
        srdf=srdf,
    )
