"""URDF files of the optional ``example-robot-data`` package (``pip install 'cnmpc[robots]'``).

The package (a cmeel wheel, ~130 MB) ships no Python module: its files live under
``cmeel.prefix/share/example-robot-data/robots`` of its installed distribution. The kinematics
need only the URDF; the viewer also draws the ``package://`` meshes, which are found there.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, distribution
from pathlib import Path

from cnmpc.errors import CnmpcError, RobotModelError

DISTRIBUTION = "example-robot-data"
ROBOTS_DIR = "cmeel.prefix/share/example-robot-data/robots"
#: The prefix that names a file of the package in a scenario file's ``[robot.urdf] path``.
PREFIX = "example-robot-data:"


class MissingExtraError(CnmpcError, ImportError):
    """An optional dependency of cnmpc is not installed; the message names the extra."""


def robots_dir() -> Path:
    """The ``robots`` folder of the installed example-robot-data package."""
    try:
        dist = distribution(DISTRIBUTION)
    except PackageNotFoundError:
        raise MissingExtraError(
            "the example-robot-data URDFs (Panda, xArm 7) need the optional package "
            "example-robot-data: pip install 'cnmpc[robots]'"
        ) from None
    path = Path(str(dist.locate_file(ROBOTS_DIR)))
    if not path.is_dir():
        raise MissingExtraError(
            f"example-robot-data {dist.version} is installed but has no folder {ROBOTS_DIR!r}; "
            "reinstall it: pip install --force-reinstall 'cnmpc[robots]'"
        )
    return path


def example_robot_urdf(relative: str) -> Path:
    """The URDF file ``relative`` to the package's ``robots`` folder, e.g.
    ``"panda_description/urdf/panda.urdf"``."""
    path = robots_dir() / relative
    if not path.is_file():
        raise RobotModelError(
            f"example-robot-data has no file {relative!r}; URDFs are under {str(robots_dir())!r}"
        )
    return path
