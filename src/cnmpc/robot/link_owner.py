"""Which RobotModel link frame a URDF link's geometry moves with.

Our link frame ``i`` is the child link of chain joint ``i`` (frame 0 the base link). A URDF link
joined to it by fixed joints rides on it; a link hanging off the chain through joints outside it
(the Panda's fingers) rides on the nearest chain link above it, frozen at those joints' neutral
positions. Links above the base link belong to no link frame.
"""

from __future__ import annotations

from collections.abc import Sequence

import pinocchio as pin


def chain_joint_links(model: pin.Model, link_frames: Sequence[int]) -> dict[int, int]:
    """Pinocchio joint id → our link index, for the chain's moving joints (1..n) and the base
    link's parent joint (0; the universe joint, or a joint above the chain)."""
    owners = {model.frames[f].parentJoint: i for i, f in enumerate(link_frames) if i > 0}
    base_joint = model.frames[link_frames[0]].parentJoint
    return {base_joint: 0, **owners}


def owner_link(model: pin.Model, joint: int, links: dict[int, int]) -> int | None:
    """Our link index that geometry on Pinocchio joint ``joint`` moves with: the nearest chain
    joint at or above it (``links`` from :func:`chain_joint_links`); None above the base."""
    while True:
        if joint in links:
            return links[joint]
        if joint == 0:
            return None
        joint = model.parents[joint]


def urdf_link_names(
    model: pin.Model, link_frames: Sequence[int], link_names: Sequence[str]
) -> dict[str, str]:
    """URDF link name → the name of our link frame it rides on (see the module doc), for
    every URDF link at or below the base link; links above it are left out."""
    links = chain_joint_links(model, link_frames)
    result = {}
    for f in model.frames:
        if f.type != pin.FrameType.BODY:
            continue
        owner = owner_link(model, f.parentJoint, links)
        if owner is not None and _below(model, f, link_frames[0]):
            result[f.name] = link_names[owner]
    return result


def _below(model: pin.Model, frame: pin.Frame, base: int) -> bool:
    """Whether a body frame is the base link's frame or hangs below it (not above it on the
    base link's own Pinocchio joint, such as a world link fixed above the base)."""
    if frame.parentJoint != model.frames[base].parentJoint:
        return True
    fid = model.getFrameId(frame.name, pin.FrameType.BODY)
    while fid != base:
        if fid == 0 or model.frames[fid].parentJoint != frame.parentJoint:
            return False
        fid = model.frames[fid].parentFrame
    return True
