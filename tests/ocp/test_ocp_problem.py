"""The problem's own transformations (``ocp/problem.py``)."""

from __future__ import annotations

import pytest

from cnmpc.ocp.problem import with_room
from cnmpc.scenarios import get_scenario


def test_room_widens_every_minimum_distance_and_nothing_else() -> None:
    pb = get_scenario("panda-table").problem
    wide = with_room(pb, 2e-3)
    assert [tp.d_min for tp in wide.test_points] == pytest.approx(
        [tp.d_min + 2e-3 for tp in pb.test_points]
    )
    assert [tp.offset.tolist() for tp in wide.test_points] == [
        tp.offset.tolist() for tp in pb.test_points
    ]
    assert wide.obstacles.scene_d_min == pytest.approx(pb.obstacles.scene_d_min + 2e-3)
    assert wide.obstacles.self_margin == pytest.approx(pb.obstacles.self_margin + 2e-3)
    assert wide.obstacles.mode == pb.obstacles.mode and wide.obstacles.slots == pb.obstacles.slots
    assert wide.robot is pb.robot and wide.task is pb.task and wide.scene is pb.scene
    assert (wide.Ts, wide.horizon) == (pb.Ts, pb.horizon)


def test_no_room_is_the_problem_itself() -> None:
    pb = get_scenario("fixed-pose-obstacles").problem
    assert with_room(pb, 0.0) is pb
