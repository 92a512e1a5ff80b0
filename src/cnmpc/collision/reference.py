"""Reference self distances on the URDF's own collision meshes, with Pinocchio and coal.

This is the independent check of the sphere model: it uses the meshes and primitives
themselves, never the spheres. :class:`MeshDistances` checks the pairs of URDF links an SRDF
leaves enabled (as MoveIt would); without an SRDF, every pair of URDF links on different,
non-adjacent link frames. Pairs of links riding on one link frame never move relative to each
other and are left out.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from cnmpc.collision.geometry import collision_model
from cnmpc.collision.srdf import disabled_pairs, read_srdf
from cnmpc.robot.link_owner import urdf_link_names
from cnmpc.robot.urdf_read import UrdfChain, read_chain


class LinkDistance(NamedTuple):
    """The distance between the collision geometry of two URDF links.

    Attributes:
        distance: the smallest distance [m]; ≤ 0 when they touch or overlap.
        link1: one URDF link.
        link2: the other.
    """

    distance: float
    link1: str
    link2: str


class MeshDistances:
    """Distances between the URDF collision geometry of a chain's link pairs (module doc).

    Args:
        chain: the URDF chain.
        srdf: an SRDF file whose ``disable_collisions`` pairs are not checked.
        skip: leading entries of our ``q`` that are not URDF joints (3 for an arm on an
            omnidirectional platform, which moves the arm as a whole).

    Attributes:
        pairs: the checked URDF link pairs, one per pair of geometry objects.
    """

    def __init__(
        self, chain: UrdfChain, srdf: str | os.PathLike[str] | None = None, skip: int = 0
    ) -> None:
        self.chain = chain
        self.skip = skip
        self.geom = collision_model(chain)
        owner = urdf_link_names(chain.model, chain.link_frames, chain.link_names)
        frame_link = {
            i: chain.model.frames[o.parentFrame].name
            for i, o in enumerate(self.geom.geometryObjects)
        }
        objs = {i: link for i, link in frame_link.items() if link in owner}
        disabled = (
            None
            if srdf is None
            else disabled_pairs(read_srdf(srdf), owner, [f.name for f in chain.model.frames])
        )
        index = {name: i for i, name in enumerate(chain.link_names)}
        self.pairs: list[tuple[str, str]] = []
        for (i, a), (j, b) in itertools.combinations(objs.items(), 2):
            ia, ib = index[owner[a]], index[owner[b]]
            if ia == ib or (disabled is None and abs(ia - ib) == 1):
                continue
            if disabled is not None and frozenset((a, b)) in disabled:
                continue
            self.geom.addCollisionPair(pin.CollisionPair(i, j))
            self.pairs.append((a, b))
        self._data = chain.model.createData()
        self._gdata = self.geom.createData()

    @classmethod
    def from_urdf(
        cls,
        path: str | os.PathLike[str],
        tip_link: str,
        base_link: str | None = None,
        *,
        srdf: str | os.PathLike[str] | None = None,
        package_dirs: Sequence[str | os.PathLike[str]] = (),
        skip: int = 0,
    ) -> MeshDistances:
        """The reference for the chain from ``base_link`` to ``tip_link`` of a URDF."""
        chain = read_chain(path, tip_link, base_link, package_dirs=package_dirs)
        return cls(chain, srdf, skip)

    def pin_q(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio's configuration for our ``q``: chain joints set by name, others neutral."""
        model = self.chain.model
        qp = pin.neutral(model)
        arm_q = np.asarray(q, dtype=float)[self.skip :]
        for joint, qi in zip(self.chain.joints, arm_q, strict=True):
            jid = model.getJointId(joint.name)
            k = model.idx_qs[jid]
            if model.nqs[jid] == 2:  # continuous joint: (cos, sin)
                qp[k : k + 2] = np.cos(qi), np.sin(qi)
            else:
                qp[k] = qi
        return qp

    def distances(self, q: np.ndarray) -> tuple[LinkDistance, ...]:
        """The distance of each checked URDF link pair at ``q`` (one per geometry-object
        pair; a link with several objects appears in several)."""
        pin.computeDistances(self.chain.model, self._data, self.geom, self._gdata, self.pin_q(q))
        pin.computeCollisions(self.geom, self._gdata, False)
        out = []
        for k, (a, b) in enumerate(self.pairs):
            d = float(self._gdata.distanceResults[k].min_distance)
            if self._gdata.collisionResults[k].isCollision():
                d = min(d, 0.0)  # coal may report 0 or a penetration depth; never > 0
            out.append(LinkDistance(d, a, b))
        return tuple(out)

    def min_distance(self, q: np.ndarray) -> LinkDistance:
        """The smallest distance over the checked pairs at ``q``."""
        return min(self.distances(q))

    def min_along(self, Q: np.ndarray) -> tuple[LinkDistance, int]:
        """The smallest distance along a run of configurations ``Q`` (k, n), and its step."""
        dists = [self.min_distance(q) for q in np.atleast_2d(np.asarray(Q, dtype=float))]
        k = int(np.argmin([d.distance for d in dists]))
        return dists[k], k
