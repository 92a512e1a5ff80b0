"""Collision spheres from plain data: checked, named errors, replaced or added."""

from __future__ import annotations

import numpy as np
import pytest

from cnmpc import robots
from cnmpc.collision.data import add_spheres, replace_spheres, spheres_from_data
from cnmpc.errors import InputError, RobotModelError


def test_rows_become_spheres() -> None:
    rows = [{"link": "link7", "centre": [0, 0, 0.1], "radius": 0.05}]
    (s,) = spheres_from_data(robots.lwr4(), rows)
    assert s.link == "link7" and s.radius == 0.05
    np.testing.assert_array_equal(s.centre, [0, 0, 0.1])


@pytest.mark.parametrize(
    ("rows", "error", "match"),
    [
        (
            [{"link": "link7", "centre": [0, 0, 0], "radius": -0.1}],
            InputError,
            r"spheres\[0\]\.radius.*≥ 0",
        ),
        (
            [{"link": "hand", "centre": [0, 0, 0], "radius": 0.1}],
            RobotModelError,
            r"no link 'hand'.*link7",
        ),
        ([{"link": "link7", "centre": [0, 0], "radius": 0.1}], InputError, r"centre.*shape \(3,\)"),
        ([{"link": "link7", "centre": [0, 0, 0]}], InputError, r"missing \['radius'\]"),
        (
            [{"link": "link7", "centre": [0, 0, 0], "radius": 0.1, "r": 1}],
            InputError,
            r"unknown \['r'\]",
        ),
        ("link7", InputError, "must be a list"),
        ([3], InputError, r"spheres\[0\] must be a table"),
    ],
)
def test_bad_rows_are_errors_naming_the_value(rows, error, match) -> None:
    with pytest.raises(error, match=match):
        spheres_from_data(robots.lwr4(), rows)


def test_replacing_and_adding_spheres() -> None:
    robot = robots.lwr4()
    tool = spheres_from_data(robot, [{"link": "tool", "centre": [0, 0, 0.1], "radius": 0.04}])
    only = replace_spheres(robot, tool)
    assert only.spheres == tool and only.pairs == ()
    more = add_spheres(robot, tool)
    n = len(robot.collision.spheres)
    assert more.spheres[:n] == robot.collision.spheres and more.spheres[n:] == tool
    assert more.pairs[: len(robot.collision.pairs)] == robot.collision.pairs
    partners = {more.spheres[i].link for i, j in more.pairs if j == n}
    assert "base" in partners  # the tool can swing down to the base column
    assert not partners & {"link6", "link7", "tool"}  # on or next to the tool's link
