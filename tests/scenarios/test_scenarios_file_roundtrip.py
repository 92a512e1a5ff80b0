"""Every shipped scenario file: load → objects → dump → load builds the same problem, and the
paper's eight build the same problems as ``cnmpc.scenarios.paper``."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from cnmpc.errors import InputError
from cnmpc.ocp import ObstacleMode, Obstacles, ObstacleSettings
from cnmpc.robot import RobotModel
from cnmpc.robot.urdf import bundled_urdf
from cnmpc.scenarios import paper
from cnmpc.scenarios.files import (
    builtin_names,
    builtin_path,
    dump_scenario,
    load_scenario,
    loads_scenario,
    scenario_document,
)
from cnmpc.scenarios.files.builtin import PAPER
from cnmpc.tasks import Pose, PoseTarget

#: A small problem (3 joints, one test point, one slot) for the check's own test.
SMALL = """
[robot]
dh = { rows = [[0.0, 1.5708, 0.3, 0.0], [0.4, 0.0, 0.0, 0.0], [0.3, 0.0, 0.0, 0.0]] }
a_max = 5.0
j_max = [1000.0, 2000.0, 3000.0]
q0 = [0.1, 0.5, -0.5]
[task]
kind = "pose"
pose = { position = [0.3, 0.2, 0.4], quat_wxyz = [1.0, 0.0, 0.0, 0.0] }
[obstacles]
mode = "both"
slots = 1
points = [{ position = [0.4, 0.0, 0.3] }]
test_points = [{ link = "link2", offset = [0.2, 0.0, 0.0], d_min = 0.1 }]
[controller]
Np = 4
[run]
duration = 1.0
"""


@pytest.mark.parametrize("name", builtin_names())
def test_round_trip_builds_the_same_problem(name: str, same_scenario: Callable[..., None]) -> None:
    path = builtin_path(name)
    a = load_scenario(path)
    text = dump_scenario(a, base_dir=path.parent)
    b = loads_scenario(text, source=f"{name}-dumped.toml")
    # The paper's scenarios also build what paper.py builds (its pose lists, weights, ...).
    ref = [getattr(paper, name.replace("-", "_"))()] if name in PAPER else []
    same_scenario(a.scenario(), b.scenario(), *ref, seed=len(name))
    assert scenario_document(b) == scenario_document(a)
    assert b.name == a.name == name  # each file names itself as its file does
    # Dumped with every default written out, it reads as TOML with all six sections.
    assert set(tomllib.loads(text)) >= {
        "robot",
        "task",
        "obstacles",
        "weights",
        "controller",
        "run",
    }


def test_round_trip_keeps_a_relative_urdf_usable(
    tmp_path: Path, same_scenario: Callable[..., None]
) -> None:
    (tmp_path / "arm.urdf").write_bytes(bundled_urdf("lwr4").read_bytes())
    text = builtin_path("panda-pose-obstacles").read_text()
    text = text.replace(
        'preset = "panda"',
        'urdf = { path = "arm.urdf", tip_link = "link7" }\na_max = 7.5\nj_max = 3750.0',
    )
    text = text.replace("panda_link", "link")  # test points on the LWR's links
    text = text.replace(
        "q0 = [0.0, -0.7853981633974483, 0.0, -2.356194490192345,", "q0 = [0.0, 0.5, 0.0, -1.0,"
    )
    (tmp_path / "s.toml").write_text(text)
    a = load_scenario(tmp_path / "s.toml")
    elsewhere = tmp_path / "other"
    elsewhere.mkdir()
    (elsewhere / "s.toml").write_text(dump_scenario(a, base_dir=tmp_path))
    same_scenario(a.scenario(), load_scenario(elsewhere / "s.toml").scenario())


def test_the_comparison_sees_a_changed_weight_point_or_pose(
    same_scenario: Callable[..., None],
) -> None:
    """The round trip's check can fail: each change below is caught."""
    a = loads_scenario(SMALL)
    target = a.task.reference(0.0)
    changed = [
        dataclasses.replace(a, weights=dataclasses.replace(a.weights, Qe=1001.0)),
        dataclasses.replace(
            a, obstacles=Obstacles(a.obstacles.points + np.array([0.0, 0.0, 1e-4]))
        ),
        dataclasses.replace(
            a, task=PoseTarget(Pose(target.p + np.array([1e-4, 0.0, 0.0]), target.R))
        ),
        dataclasses.replace(a, q0=np.asarray(a.q0) + 1e-4),
    ]
    for b in changed:
        with pytest.raises(AssertionError):
            same_scenario(a.scenario(), b.scenario())


def test_a_dh_or_urdf_robot_is_dumped_with_its_acceleration_and_jerk_limits(
    tmp_path: Path, same_scenario: Callable[..., None]
) -> None:
    """The limits are written from the robot object (a DH table or URDF has none), one per
    joint, so a robot changed in Python keeps them, and a file that gave one for all reads
    back the same."""
    a = loads_scenario(SMALL)
    doc = tomllib.loads(dump_scenario(a))["robot"]
    assert (doc["a_max"], doc["j_max"]) == ([5.0] * 3, [1000.0, 2000.0, 3000.0])
    same_scenario(a.scenario(), loads_scenario(dump_scenario(a)).scenario())
    # A robot given in Python, with a [robot] table without the limits.
    urdf = tmp_path / "arm.urdf"
    urdf.write_bytes(bundled_urdf("lwr4").read_bytes())
    panda = load_scenario(builtin_path("panda-pose-obstacles"))
    a_max = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]
    robot = RobotModel.from_urdf(urdf, "link7", a_max=a_max, j_max=500.0)
    b = dataclasses.replace(
        panda,
        robot=robot,
        robot_doc={"urdf": {"path": str(urdf), "tip_link": "link7"}},
        q0=np.array([0.0, 0.5, 0.0, -1.0, 0.0, 1.0, 0.0]),
        obstacle_settings=ObstacleSettings(mode=ObstacleMode.NONE),
        obstacles=Obstacles(np.zeros((0, 3))),
    )
    c = loads_scenario(dump_scenario(b))
    np.testing.assert_array_equal(c.robot.a_max, a_max)
    np.testing.assert_array_equal(c.robot.j_max, np.full(7, 500.0))
    # A preset's limits stay the preset's: nothing is written.
    assert "a_max" not in tomllib.loads(dump_scenario(panda))["robot"]


def test_a_time_budget_is_loaded_dumped_and_given_to_the_controller() -> None:
    """``[controller] max_solve_time`` [ms] reaches the Controller through the file, the dump
    and run_scenario (which an argument overrides); without it, or with ``inf``, there is
    none."""
    from cnmpc.experiment import run_scenario

    loaded = loads_scenario(SMALL.replace("Np = 4", "Np = 4\nmax_solve_time = 25.0"))
    assert loaded.controller.max_solve_time == 25.0
    assert loaded.build_controller().max_solve_time == 25.0
    again = loads_scenario(dump_scenario(loaded))
    assert again.controller.max_solve_time == 25.0
    sc = again.scenario()
    assert run_scenario(sc, steps=1).controller.max_solve_time == 25.0
    assert run_scenario(sc, steps=1, max_solve_time=40.0).controller.max_solve_time == 40.0
    plain = loads_scenario(SMALL)
    assert plain.scenario().max_solve_time is None
    assert plain.build_controller().max_solve_time is None
    assert run_scenario(plain.scenario(), steps=1).controller.max_solve_time is None
    unbudgeted = loads_scenario(SMALL.replace("Np = 4", "Np = 4\nmax_solve_time = inf"))
    assert unbudgeted.build_controller().max_solve_time is None
    assert loads_scenario(dump_scenario(unbudgeted)).controller.max_solve_time == math.inf
    assert run_scenario(sc, steps=1, max_solve_time=math.inf).controller.max_solve_time is None


def test_a_tracking_margin_is_loaded_dumped_and_given_to_the_controller() -> None:
    """``[controller] tracking_margin`` [m] reaches the Controller through the file, the dump
    and run_scenario, over the plant's own (which an argument overrides in turn); without it
    run_scenario takes the plant's, and a controller built from the file none."""
    from cnmpc.experiment import run_scenario

    loaded = loads_scenario(SMALL.replace("Np = 4", "Np = 4\ntracking_margin = 0.002"))
    assert loaded.controller.tracking_margin == 0.002
    assert loaded.build_controller().tracking_margin == 0.002
    sc = loads_scenario(dump_scenario(loaded)).scenario()
    assert sc.tracking_margin == 0.002
    assert run_scenario(sc, steps=1).metrics["tracking_margin_m"] == 0.002
    assert run_scenario(sc, steps=1, tracking_margin=0.0).controller.tracking_margin == 0.0
    plain = loads_scenario(SMALL)
    assert plain.scenario().tracking_margin is None
    assert "tracking_margin" not in tomllib.loads(dump_scenario(plain))["controller"]
    assert plain.build_controller().tracking_margin == 0.0
    assert run_scenario(plain.scenario(), steps=1).controller.tracking_margin == 0.0


def test_a_tracking_margin_beyond_a_metre_is_refused_with_its_place() -> None:
    where = r"\[controller\] key 'tracking_margin' \(line \d+\)"
    with pytest.raises(InputError, match=where + r": expected a finite number in \[0, 1\] m"):
        loads_scenario(SMALL.replace("Np = 4", "Np = 4\ntracking_margin = 5.0"))
