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

from importlib.resources import files
from pathlib import Path

from cnmpc.errors import RobotModelError
from cnmpc.robot.model import RobotModel


def bundled_urdf(name: str) -> Path:
    """Path of a URDF shipped with cnmpc in ``cnmpc/data``, e.g. ``bundled_urdf("lwr4")``."""
    path = Path(str(files("cnmpc") / "data" / f"{name}.urdf"))
    if not path.is_file():
        raise RobotModelError(f"cnmpc ships no URDF named {name!r} (looked for {str(path)!r})")
    return path


#: Read the serial chain from ``base_link`` to ``tip_link`` of a URDF file: the loader is
#: :meth:`RobotModel.from_urdf <cnmpc.robot.model.RobotModel.from_urdf>` (its docstring lists
#: the arguments), under the name the rest of this module's documentation uses.
load_urdf = RobotModel.from_urdf
