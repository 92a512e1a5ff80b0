"""Link collision geometry against Pinocchio's own placement of the URDF collision objects."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from cnmpc import robots
from cnmpc.collision.shapes import surface


def _pin_q(chain, q: np.ndarray) -> np.ndarray:
    """Pinocchio configuration with our chain joints set by name, the others neutral."""
    qp = pin.neutral(chain.model)
    for j, qi in zip(chain.joints, q, strict=True):
        qp[chain.model.idx_qs[chain.model.getJointId(j.name)]] = qi
    return qp


@pytest.mark.parametrize(
    ("arm", "preset"), [("panda_arm", robots.panda), ("xarm_arm", robots.xarm7)]
)
def test_link_geometry_moves_with_our_frames_as_pinocchio_moves_the_urdf_objects(
    arm: str, preset, request: pytest.FixtureRequest
) -> None:
    chain, geometry = request.getfixturevalue(arm)
    robot = preset()
    geom = pin.buildGeomFromUrdf(
        chain.model, str(chain.path), pin.GeometryType.COLLISION, package_dirs=list(chain.dirs)
    )
    gdata = geom.createData()
    data = chain.model.createData()
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(robot.q_min, robot.q_max)
        pin.updateGeometryPlacements(chain.model, data, geom, gdata, _pin_q(chain, q))
        frames = robot.frames(q)
        for g in geometry:
            T = frames[robot.link_index(g.link)]
            ours = g.vertices @ T[:3, :3].T + T[:3, 3]
            objs = [
                i
                for i, o in enumerate(geom.geometryObjects)
                if chain.model.frames[o.parentFrame].name == g.source
            ]
            theirs = []
            for i in objs:
                M = gdata.oMg[i]
                theirs.append(
                    surface(geom.geometryObjects[i].geometry).vertices @ M.rotation.T
                    + M.translation
                )
            np.testing.assert_allclose(ours, np.vstack(theirs), atol=1e-9)


def test_merged_and_off_chain_links_ride_on_the_last_panda_link(panda_arm) -> None:
    links = {g.source: g.link for g in panda_arm.geometry}
    assert links["panda_hand"] == links["panda_leftfinger"] == "panda_link7"
    assert links["panda_link0"] == "base"
    assert len(panda_arm.geometry) == 11  # link0..7, hand, two fingers
