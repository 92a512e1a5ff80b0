"""Link pairs an SRDF excludes from self-collision checks (``<disable_collisions>``).

MoveIt's SRDF names URDF links; our spheres sit on RobotModel link frames, several URDF links
riding on one (fixed joints, :mod:`cnmpc.robot.link_owner`). Pairs stay in URDF link names:
each sphere remembers the URDF link it was fitted to, so the Panda's fingers (on
``panda_link7`` with the hand) keep the pairs the SRDF gives them. An SRDF link the URDF does
not have is an error (a wrong file); a URDF link the robot does not model (above its base
link) drops its pairs, as it has no spheres.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Collection
from pathlib import Path
from typing import NamedTuple

from cnmpc.errors import RobotModelError


class DisabledPair(NamedTuple):
    """One ``<disable_collisions link1 link2 reason>`` entry (URDF link names)."""

    link1: str
    link2: str
    reason: str


def read_srdf(path: str | os.PathLike[str]) -> tuple[DisabledPair, ...]:
    """The ``<disable_collisions>`` entries of an SRDF file, in file order.

    Raises:
        RobotModelError: the file is missing or not XML, or an entry lacks ``link1``/``link2``.
    """
    p = Path(path)
    if not p.is_file():
        raise RobotModelError(f"SRDF file {str(p)!r} does not exist or is not a file")
    try:
        root = ET.parse(p).getroot()
    except ET.ParseError as e:
        raise RobotModelError(f"{str(p)!r} is not a valid SRDF (XML) file: {e}") from None
    pairs = []
    for el in root.iter("disable_collisions"):
        a, b = el.get("link1"), el.get("link2")
        if not a or not b:
            raise RobotModelError(
                f"SRDF {str(p)!r}: <disable_collisions> needs link1 and link2, got {el.attrib}"
            )
        pairs.append(DisabledPair(a, b, el.get("reason", "")))
    return tuple(pairs)


def disabled_pairs(
    pairs: tuple[DisabledPair, ...],
    modelled: Collection[str],
    known: Collection[str] = (),
    robot: str = "robot",
) -> frozenset[frozenset[str]]:
    """The disabled pairs between links the robot models, each a set of two URDF link names.

    Args:
        pairs: from :func:`read_srdf`.
        modelled: the URDF links the robot models (with our link they ride on, see
            :func:`cnmpc.robot.link_owner.urdf_link_names`).
        known: further URDF links that exist but are not modelled: their pairs are dropped.
        robot: the robot's name, for messages.

    Raises:
        RobotModelError: an SRDF link is neither modelled nor known.
    """
    modelled, known = set(modelled), set(known)
    result = set()
    for pair in pairs:
        for link in (pair.link1, pair.link2):
            if link not in modelled and link not in known:
                shown = ", ".join(sorted(modelled))
                raise RobotModelError(
                    f"SRDF link {link!r} (disable_collisions {pair.link1!r}, {pair.link2!r}) "
                    f"is not a link of robot {robot!r}; its links are: {shown}"
                )
        if pair.link1 in modelled and pair.link2 in modelled:
            result.add(frozenset((pair.link1, pair.link2)))
    return frozenset(result)
