"""Scenario files with collision spheres and scene primitives: load → dump → load, and clear
errors (exit 2 from the CLI) for bad collision input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cnmpc.cli import main
from cnmpc.errors import ScenarioError
from cnmpc.scenarios.files import dump_scenario, loads_scenario
from cnmpc.scene import Box, HalfSpace, SphereObstacle, signed_distance

TEXT = """
[robot]
dh = { rows = [[0.4, 0.0, 0.0, 0.0], [0.4, 0.0, 0.0, 0.0], [0.4, 0.0, 0.0, 0.0]] }
q0 = [0.3, 1.0, 1.0]
a_max = 15.0
j_max = 300.0
self_collision = false

[[robot.spheres]]
link = "base"
radius = 0.08

[[robot.spheres]]
link = "link2"
centre = [-0.2, 0.0, 0.0]
radius = 0.05

[[robot.spheres]]
link = "link3"
radius = 0.05

[task]
kind = "pose"
pose = { position = [0.5, 0.3, 0.0], quat_wxyz = [1.0, 0.0, 0.0, 0.0] }

[obstacles]
mode = "constraint"
self_slots = 2
scene_d_min = 0.02

[[scene.halfspaces]]
normal = [0.0, 0.0, 2.0]
offset = -0.6

[[scene.boxes]]
centre = [0.6, 0.5, 0.0]
half_extents = [0.1, 0.2, 0.3]
rpy_deg = [10.0, 20.0, 30.0]

[[scene.spheres]]
centre = [-0.5, 0.3, 0.0]
radius = 0.1

[controller]
Np = 3

[run]
duration = 0.3
"""


def test_spheres_scene_and_self_collision_load_and_round_trip() -> None:
    sc = loads_scenario(TEXT, source="scene.toml")
    model = sc.robot.collision
    assert [s.link for s in model.spheres] == ["base", "link2", "link3"]
    assert model.pairs == ((0, 1), (0, 2))  # frames 0–2 and 0–3; link2–link3 are adjacent
    assert not sc.obstacle_settings.self_collision
    assert sc.obstacle_settings.self_slots == 2 and sc.obstacle_settings.scene_d_min == 0.02
    kinds = [type(p) for p in sc.scene.primitives]
    assert kinds == [HalfSpace, Box, SphereObstacle]
    again = loads_scenario(dump_scenario(sc), source="again.toml")
    pts = np.random.default_rng(0).uniform(-1, 1, (50, 3))
    for a, b in zip(sc.scene.primitives, again.scene.primitives, strict=True):
        np.testing.assert_allclose(signed_distance(a, pts), signed_distance(b, pts), atol=1e-12)
    np.testing.assert_allclose(again.robot.collision.centres(), model.centres())
    assert again.robot.collision.pairs == model.pairs
    assert again.obstacle_settings.self_collision is False
    assert again.problem().scene is again.scene


CASES = {
    "negative radius": (
        ('link = "link3"\nradius = 0.05', 'link = "link3"\nradius = -0.05'),
        "[robot] key 'spheres[2].radius'",
    ),
    "unknown link": (
        ('link = "link3"', 'link = "elbow"'),
        "has no link 'elbow'",
    ),
    "flat box": (
        ("half_extents = [0.1, 0.2, 0.3]", "half_extents = [0.1, 0.0, 0.3]"),
        "[scene] key 'boxes[0]'",
    ),
    "zero normal": (("normal = [0.0, 0.0, 2.0]", "normal = [0.0, 0.0, 0.0]"), "HalfSpace.normal"),
    "negative ball": (("radius = 0.1", "radius = -0.1"), "[scene] key 'spheres[0].radius'"),
    "self_collision not a boolean": (
        ("self_collision = false", 'self_collision = "no"'),
        "expected true or false",
    ),
    "pair_gap without spheres": (
        ("self_collision = false", "pair_gap = 3"),
        None,
    ),
}


@pytest.mark.parametrize("case", list(CASES))
def test_bad_collision_input_is_one_line_and_exit_2(
    case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (old, new), message = CASES[case]
    assert TEXT.count(old) == 1, old
    text = TEXT.replace(old, new)
    if case == "pair_gap without spheres":  # drop the spheres: pair_gap alone is an error
        text = text.split("[[robot.spheres]]")[0] + "[task]" + text.split("[task]", 1)[1]
        message = "only with [[robot.spheres]]"
    path = tmp_path / "scene.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as excinfo:
        loads_scenario(text, source="scene.toml")
    assert message in str(excinfo.value) and "\n" not in str(excinfo.value)
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--steps", "1"]) == 2
    assert capsys.readouterr().err.startswith("cnmpc: error: ")
