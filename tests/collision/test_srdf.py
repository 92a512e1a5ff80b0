"""SRDF disable_collisions: read, mapped to the robot's links, unknown links rejected."""

from __future__ import annotations

from pathlib import Path

import pytest

from cnmpc import robots
from cnmpc.collision.srdf import disabled_pairs, read_srdf
from cnmpc.errors import RobotModelError
from cnmpc.robot.example_data import example_robot_urdf
from cnmpc.robot.link_owner import urdf_link_names
from cnmpc.robot.urdf import load_urdf


def test_frankas_srdf_is_read_in_full() -> None:
    pairs = read_srdf(example_robot_urdf(robots.PANDA_SRDF))
    text = example_robot_urdf(robots.PANDA_SRDF).read_text()
    assert len(pairs) == text.count("<disable_collisions")
    assert ("panda_hand", "panda_link5", "Default") in pairs
    assert {p.reason for p in pairs} == {"Adjacent", "Never", "Default"}


def test_urdf_links_map_to_the_link_frames_they_ride_on(panda_arm) -> None:
    chain = panda_arm.chain
    names = urdf_link_names(chain.model, chain.link_frames, chain.link_names)
    assert names["panda_link0"] == "base"
    assert names["panda_link8"] == names["panda_hand"] == names["panda_hand_tcp"] == "panda_link7"
    assert names["panda_leftfinger"] == "panda_link7"
    assert names["panda_link3"] == "panda_link3"


def test_only_links_the_robot_models_keep_their_pairs(panda_arm) -> None:
    chain = panda_arm.chain
    modelled = urdf_link_names(chain.model, chain.link_frames, chain.link_names)
    pairs = read_srdf(example_robot_urdf(robots.PANDA_SRDF))
    every = disabled_pairs(pairs, modelled)
    assert len(every) == len(pairs)
    short = {k: v for k, v in modelled.items() if k != "panda_link0"}
    fewer = disabled_pairs(pairs, short, known=["panda_link0"])
    assert all("panda_link0" not in p for p in fewer) and len(fewer) == len(pairs) - 4


def test_an_srdf_naming_a_link_the_robot_lacks_is_an_error(tmp_path: Path) -> None:
    srdf = tmp_path / "bad.srdf"
    srdf.write_text(
        '<robot name="panda"><disable_collisions link1="panda_link1" link2="gripper_pad" '
        'reason="Never"/></robot>'
    )
    with pytest.raises(RobotModelError, match=r"'gripper_pad'.*panda_link1"):
        load_urdf(example_robot_urdf(robots.PANDA_URDF), tip_link="panda_hand_tcp", srdf=srdf)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("<robot><disable_collisions link1='a'/></robot>", "needs link1 and link2"),
        ("<robot><disable_collisions", "not a valid SRDF"),
    ],
)
def test_bad_srdf_files_are_errors(tmp_path: Path, text: str, match: str) -> None:
    srdf = tmp_path / "x.srdf"
    srdf.write_text(text)
    with pytest.raises(RobotModelError, match=match):
        read_srdf(srdf)
    with pytest.raises(RobotModelError, match="does not exist"):
        read_srdf(tmp_path / "missing.srdf")
