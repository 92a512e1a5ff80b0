"""An arm's collision model once the arm stands on an omnidirectional platform."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from cnmpc.collision.sphere import CollisionModel, CollisionSphere
from cnmpc.errors import RobotModelError

PLATFORM_LINK = "platform"
_ARM_BASE = "base"


def on_platform(
    arm: CollisionModel | None,
    arm_base: np.ndarray,
    platform_spheres: Sequence[CollisionSphere],
    first_arm_link: str,
) -> CollisionModel | None:
    """The arm's model with its base spheres moved to the platform, then the platform's.

    Args:
        arm: the arm's collision model, or None.
        arm_base: 4×4 transform from the platform frame to the arm's base frame [m].
        platform_spheres: spheres in link ``"platform"``.
        first_arm_link: the arm's first moving link, adjacent to the platform.

    The arm's pairs are kept (same indices); each platform sphere is paired with every arm
    sphere not on the platform or on ``first_arm_link``.
    """
    platform = tuple(platform_spheres)
    for s in platform:
        if not isinstance(s, CollisionSphere) or s.link != PLATFORM_LINK:
            raise RobotModelError(
                f"platform_spheres must be CollisionSphere in link {PLATFORM_LINK!r}, got {s!r}"
            )
    if arm is None and not platform:
        return None
    R, p = arm_base[:3, :3], arm_base[:3, 3]
    spheres = tuple(
        replace(s, link=PLATFORM_LINK, centre=R @ s.centre + p) if s.link == _ARM_BASE else s
        for s in (arm.spheres if arm is not None else ())
    )
    n = len(spheres)
    cross = tuple(
        (i, n + k)
        for i, s in enumerate(spheres)
        if s.link not in (PLATFORM_LINK, first_arm_link)
        for k in range(len(platform))
    )
    pairs = (arm.pairs if arm is not None else ()) + cross
    return CollisionModel(spheres + platform, pairs)
