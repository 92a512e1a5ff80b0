"""Scenario-file validation: each bad input gets exit code 2 and one line naming the key."""

from __future__ import annotations

import copy
import shutil
import tomllib
from pathlib import Path

import pytest
import tomli_w
from hypothesis import given, settings
from hypothesis import strategies as st

from cnmpc.cli import main
from cnmpc.errors import InputError, ScenarioError
from cnmpc.robot.urdf import bundled_urdf
from cnmpc.scenarios.files import load_scenario, loads_scenario

#: A valid file that every case below breaks in one place.
BASE = """\
name = "base"

[robot]
preset = "lwr4"
q0 = [0.0, 0.5236, 0.0, -1.0472, 0.0, 1.0472, 0.0]

[task]
kind = "trajectory"

[[task.poses]]
t = 0.0
position = [0.5, 0.0, 0.5]
rpy_deg = [180.0, 0.0, 0.0]

[[task.poses]]
t = 2.0
position = [0.5, 0.2, 0.5]
quat_wxyz = [0.0, 1.0, 0.0, 0.0]

[obstacles]
mode = "cost"

[[obstacles.points]]
position = [0.3, 0.3, 0.3]
velocity = [0.0, 0.1, 0.0]

[weights]
Qq = 0.01

[controller]
Ts = 0.1
Np = 10

[run]
duration = 3.0
"""
Q0 = "q0 = [0.0, 0.5236, 0.0, -1.0472, 0.0, 1.0472, 0.0]"
#: A 7-joint DH robot: no test points and, unlike a preset, no acceleration or jerk limits.
DH = (
    "dh = { rows = [[0.0, 1.5708, 0.3, 0.0], [0.4, 0.0, 0.0, 0.0], [0.4, 0.0, 0.0, 0.0],"
    " [0.0, 1.5708, 0.0, 0.0], [0.0, -1.5708, 0.3, 0.0], [0.0, 1.5708, 0.0, 0.0],"
    " [0.0, 0.0, 0.1, 0.0]] }"
)

CASES = {
    "unknown key": (
        ('preset = "lwr4"', 'preset = "lwr4"\npresett = 1'),
        "base.toml: [robot] key 'presett' (line 5): unknown key (did you mean 'preset'?); "
        "allowed keys here: preset, dh, urdf, name, omni_base, a_max, j_max, q0, home",
    ),
    "unknown section": (
        ("[run]", "[runn]\nx = 1\n[run]"),
        "key 'runn' (line 34): unknown key (did you mean 'run'?)",
    ),
    "unknown nested key": (
        ("position = [0.3, 0.3, 0.3]", "position = [0.3, 0.3, 0.3]\nspeed = 1.0"),
        "[obstacles] key 'points[0].speed' (line 25): unknown key; allowed keys here: "
        "position, velocity",
    ),
    "no slots for the points": (
        ('mode = "cost"', 'mode = "cost"\nslots = 0'),
        "[obstacles] key 'slots' (line 22): 0 takes no obstacle points, but the file gives 1; "
        "set slots ≥ 1 or remove [[obstacles.points]]",
    ),
    "negative slots": (
        ('mode = "cost"', 'mode = "cost"\nslots = -1'),
        "[obstacles] key 'slots' (line 22): expected an integer in [0, 1000], got number -1",
    ),
    "wrong type": (
        ("Ts = 0.1", 'Ts = "fast"'),
        "[controller] key 'Ts' (line 31): expected a finite number in [0.0001, 10] s, got string 'fast'",
    ),
    "boolean for an integer": (
        ("Np = 10", "Np = true"),
        "[controller] key 'Np' (line 32): expected an integer in [1, 1000] steps, got boolean true",
    ),
    "out of range": (
        ("duration = 3.0", "duration = -1"),
        "[run] key 'duration' (line 35): expected a finite number in (0, 1e+06] s, got number -1",
    ),
    "wrong length of a pose": (
        ("rpy_deg = [180.0, 0.0, 0.0]", "rpy_deg = [180.0, 0.0]"),
        "base.toml: [task] key 'poses[0].rpy_deg' (line 13): expected 3 numbers, got 2",
    ),
    "wrong length of a velocity": (
        ("velocity = [0.0, 0.1, 0.0]", "velocity = [0.0, 0.1]"),
        "[obstacles] key 'points[0].velocity' (line 25): expected 3 numbers, got 2",
    ),
    "a string in a vector": (
        ("position = [0.5, 0.2, 0.5]", 'position = [0.5, "y", 0.5]'),
        "[task] key 'poses[1].position[1]': expected a finite number in [-10000, 10000] m or rad, got string 'y'",
    ),
    "wrong length of q0": (
        (Q0, "q0 = [0.0, 0.5]"),
        "[robot] key 'q0' (line 5): expected 7 numbers (one per joint: joint1, joint2, joint3, "
        "joint4, joint5, joint6, joint7), got 2",
    ),
    "start outside the joint limits": (
        (Q0, "q0 = [0.0, 2.5, 0.0, -1.0472, 0.0, 1.0472, 0.0]"),
        "[robot] key 'q0[1]' (line 5): 2.5 is outside the limits of joint 'joint2': "
        "[-2.0944, 2.0944] rad",
    ),
    "wrong length of a per-joint weight": (
        ("Qq = 0.01", "Qq = [0.01, 0.02]"),
        "[weights] key 'Qq' (line 28): expected a number or 7 numbers (one per joint), got 2",
    ),
    "wrong length of a pose weight": (
        ("Qq = 0.01", "Qe = [1.0, 2.0, 3.0]"),
        "[weights] key 'Qe' (line 28): expected a number or 6 numbers (one per pose axis",
    ),
    "negative weight": (
        ("Qq = 0.01", "Qv = -1.0"),
        "[weights] key 'Qv' (line 28): expected a number in [0, 1e+12] or one number in [0, 1e+12] per joint, "
        "got number -1.0",
    ),
    "absurd minimum distance": (
        ("Qq = 0.01", "Qq = 0.01\n[[obstacles.test_points]]\nlink = 'tool'\nd_min = 1e308"),
        "[obstacles] key 'test_points[0].d_min' (line 31): expected a finite number in [0.0001, 100] m, "
        "got number 1e+308",
    ),
    "absurd position": (
        ("position = [0.5, 0.2, 0.5]", "position = [0.5, 1e308, 0.5]"),
        "[task] key 'poses[1].position[1]': expected a finite number in [-10000, 10000] m or rad, "
        "got number 1e+308",
    ),
    "absurd weight": (
        ("Qq = 0.01", "Qq = 1e13"),
        "[weights] key 'Qq' (line 28): expected a number in [0, 1e+12] or one number in [0, 1e+12] "
        "per joint, got number 10000000000000.0",
    ),
    "missing section": (
        ("[run]\nduration = 3.0\n", ""),
        "base.toml: [run]: missing required table",
    ),
    "missing key": (
        ('kind = "trajectory"\n', ""),
        "[task] key 'kind': missing required key: one of 'pose', 'trajectory', 'path'",
    ),
    "bad choice": (
        ('mode = "cost"', 'mode = "sometimes"'),
        "[obstacles] key 'mode' (line 21): expected one of 'none', 'cost', 'constraint', "
        "'both', got string 'sometimes'",
    ),
    "two robot sources": (
        ('preset = "lwr4"', 'preset = "lwr4"\nurdf = { path = "x.urdf", tip_link = "t" }'),
        "base.toml: [robot]: give exactly one of 'preset', 'dh' or 'urdf', got 'preset' and 'urdf'",
    ),
    "unknown preset": (
        ('preset = "lwr4"', 'preset = "lwr5"'),
        "[robot] key 'preset' (line 4): expected one of 'lwr4', 'mobile-lwr4', 'panda'",
    ),
    "two orientations": (
        ("rpy_deg = [180.0, 0.0, 0.0]", "rpy_deg = [180.0, 0.0, 0.0]\nquat_wxyz = [1, 0, 0, 0]"),
        "[task] key 'poses[0]': give the orientation as exactly one of 'quat_wxyz' or "
        "'rpy_deg', got both",
    ),
    "zero quaternion": (
        ("quat_wxyz = [0.0, 1.0, 0.0, 0.0]", "quat_wxyz = [0.0, 0.0, 0.0, 0.0]"),
        "[task] key 'poses[1].quat_wxyz' (line 18): quaternion (w, x, y, z) must be non-zero",
    ),
    "times not increasing": (
        ("t = 2.0", "t = 0.0"),
        "[task] key 'poses[1].t': expected a time > 0 s (the previous pose's), got 0",
    ),
    "path pose with a time": (
        ('kind = "trajectory"', 'kind = "path"'),
        "[task] key 'poses[0].t': not allowed in a path (it has no timing); use kind = "
        "'trajectory'",
    ),
    "pose task without a pose": (
        ('kind = "trajectory"', 'kind = "pose"'),
        "[task] key 'pose': missing: kind = 'pose' needs 'pose'",
    ),
    "unknown test-point link": (
        ("[weights]", '[[obstacles.test_points]]\nlink = "link9"\nd_min = 0.2\n\n[weights]'),
        "[obstacles] key 'test_points[0].link' (line 28): robot 'lwr4' has no link 'link9'; "
        "links are ['base', 'link1'",
    ),
    "unknown solver": (
        ("Np = 10", 'Np = 10\nsolver = "magic"'),
        "[controller] key 'solver' (line 33): expected one of ",
    ),
    "solver option of a wrong type": (
        ("Np = 10", "Np = 10\nsolver_options = { tol = [1, 2] }"),
        "[controller] key 'solver_options.tol' (line 33): expected a string, number or "
        "boolean, got an array of 2",
    ),
    "obstacles without test points": (
        (
            'preset = "lwr4"',
            f"{DH}\na_max = 5.0\nj_max = 1000.0",
        ),
        "[obstacles] key 'mode' (line 23): mode 'cost' needs test points: robot 'dh-robot' has "
        "none; add [[obstacles.test_points]]",
    ),
    "servo rate not dividing Ts": (
        ("duration = 3.0", "duration = 3.0\nservo_rate = 7.0"),
        "base.toml: [run] key 'servo_rate' (line 36): Ts (0.1 s) must be a whole number ≥ 1 of "
        "servo periods (1/7 Hz = 0.142857 s)",
    ),
    "negative acceleration limit": (
        ('preset = "lwr4"', 'preset = "lwr4"\na_max = -1.0'),
        "[robot] key 'a_max' (line 5): expected a number in (0, 1e+06] rad/s² or m/s² or one "
        "number in (0, 1e+06] rad/s² or m/s² per joint, got number -1.0",
    ),
    "zero jerk limit": (
        ('preset = "lwr4"', 'preset = "lwr4"\nj_max = 0.0'),
        "[robot] key 'j_max' (line 5): expected a number in (0, 1e+09] rad/s³ or m/s³ or one "
        "number in (0, 1e+09] rad/s³ or m/s³ per joint, got number 0.0",
    ),
    "wrong length of an acceleration limit": (
        ('preset = "lwr4"', 'preset = "lwr4"\na_max = [1.0, 2.0]'),
        "[robot] key 'a_max' (line 5): expected 7 numbers (one per joint: joint1, joint2, "
        "joint3, joint4, joint5, joint6, joint7), got 2",
    ),
    "negative platform acceleration": (
        ('preset = "lwr4"', 'preset = "lwr4"\nomni_base = { a_xy = -1.0 }'),
        "[robot] key 'omni_base.a_xy' (line 5): expected a finite number in (0, 1e+06] rad/s² or "
        "m/s², got number -1.0",
    ),
    "malformed TOML": (
        ("Np = 10", "Np = = 10"),
        "base.toml: malformed TOML: Invalid value (at line 32, column 6)",
    ),
}


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "base.toml"
    path.write_text(text)
    return path


def broken(case: str) -> str:
    (old, new), _ = CASES[case]
    assert BASE.count(old) == 1, old
    return BASE.replace(old, new)


def test_the_base_file_is_valid() -> None:
    sc = loads_scenario(BASE, source="base.toml")
    assert sc.name == "base" and sc.robot.n_joints == 7


@pytest.mark.parametrize("case", list(CASES))
def test_each_error_names_the_key_in_one_line(
    case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = write(tmp_path, broken(case))
    message = CASES[case][1]
    with pytest.raises(ScenarioError) as excinfo:
        load_scenario(path)
    assert isinstance(excinfo.value, InputError)
    text = str(excinfo.value)
    assert message.replace("base.toml", str(path)) in text, text
    assert "\n" not in text
    # The command line: exit code 2 and exactly this line on stderr, no traceback.
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--steps", "1"]) == 2
    err = capsys.readouterr().err
    assert err == f"cnmpc: error: {text}\n"
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("given", "message"),
    [
        (
            "j_max = 1000.0",
            "base.toml: robot 'dh-robot' has no acceleration limit (a_max [rad/s² or m/s²]) for "
            "joints ['joint1', 'joint2', 'joint3', 'joint4', 'joint5', 'joint6', 'joint7']; give "
            "a_max (a scalar or one per joint) to RobotModel.from_urdf/from_dh/with_limits, or "
            "[robot] a_max in a scenario file",
        ),
        (
            "a_max = 5.0",
            "base.toml: robot 'dh-robot' has no jerk limit (j_max [rad/s³ or m/s³]) for joints",
        ),
    ],
)
def test_a_dh_robot_without_acceleration_or_jerk_limits_names_the_key(
    given: str, message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Unlike a preset, a DH table (or a URDF) carries no acceleration and jerk limits."""
    base = BASE.replace('mode = "cost"', 'mode = "none"')
    path = write(tmp_path, base.replace('preset = "lwr4"', f"{DH}\n{given}"))
    with pytest.raises(ScenarioError) as excinfo:
        load_scenario(path)
    text = str(excinfo.value)
    assert message.replace("base.toml", str(path)) in text, text
    assert "\n" not in text
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--steps", "1"]) == 2
    assert capsys.readouterr().err == f"cnmpc: error: {text}\n"
    # With both it loads, with the limits given.
    sc = loads_scenario(base.replace('preset = "lwr4"', f"{DH}\na_max = 5.0\nj_max = 1000.0"))
    assert list(sc.robot.a_max) == [5.0] * 7 and list(sc.robot.j_max) == [1000.0] * 7


def test_a_missing_tip_link_names_the_key_and_lists_the_links(tmp_path: Path) -> None:
    shutil.copy(bundled_urdf("lwr4"), tmp_path / "arm.urdf")
    text = BASE.replace('preset = "lwr4"', 'urdf = { path = "arm.urdf", tip_link = "hand" }')
    with pytest.raises(ScenarioError) as excinfo:
        load_scenario(write(tmp_path, text))
    msg = str(excinfo.value)
    assert (
        "[robot] key 'urdf.tip_link' (line 4): tip_link 'hand' is not a link of URDF robot" in msg
    )
    assert "link7" in msg and "\n" not in msg


def test_a_missing_urdf_file_names_the_path_key(tmp_path: Path) -> None:
    text = BASE.replace('preset = "lwr4"', 'urdf = { path = "nope.urdf", tip_link = "link7" }')
    with pytest.raises(
        ScenarioError,
        match=r"\[robot\] key 'urdf.path' \(line 4\): URDF file .*"
        r"nope.urdf' does not exist",
    ):
        load_scenario(write(tmp_path, text))


def test_a_missing_or_unreadable_file(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match=r"nope\.toml: no such scenario file"):
        load_scenario(tmp_path / "nope.toml")
    (tmp_path / "bin.toml").write_bytes(b"\xff\xfe\x00")
    with pytest.raises(ScenarioError, match=r"bin\.toml: cannot read the scenario file"):
        load_scenario(tmp_path / "bin.toml")


def test_a_missing_optional_package_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    from importlib.metadata import PackageNotFoundError

    import cnmpc.robot.example_data as ed

    def missing(name: str) -> None:
        raise PackageNotFoundError(name)

    monkeypatch.setattr(ed, "distribution", missing)
    text = BASE.replace('preset = "lwr4"', 'preset = "panda"').replace(
        Q0, "q0 = [0.0, -0.8, 0.0, -2.4, 0.0, 1.6, 0.8]"
    )
    with pytest.raises(ScenarioError) as excinfo:
        loads_scenario(text, source="p.toml")
    assert "p.toml: [robot] key 'preset' (line 4): " in str(excinfo.value)
    assert "pip install 'cnmpc[robots]'" in str(excinfo.value)


# -- never a traceback: random values at random keys give a ScenarioError or a scenario -----------
_values = st.one_of(
    st.booleans(),
    st.integers(-3, 12),
    st.floats(allow_nan=False, allow_infinity=True, width=32),
    st.text(max_size=6),
    st.lists(st.floats(-2, 2, width=32), max_size=8),
    st.lists(st.lists(st.integers(-1, 1), max_size=4), max_size=3),
    st.dictionaries(st.sampled_from(["position", "t", "link", "x"]), st.integers(0, 2), max_size=2),
)


def _paths(doc: dict, prefix: tuple = ()) -> list[tuple]:
    out = []
    for k, v in doc.items():
        out.append((*prefix, k))
        if isinstance(v, dict):
            out += _paths(v, (*prefix, k))
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            for i, item in enumerate(v):
                out += _paths(item, (*prefix, k, i))
    return out


BASE_DOC = tomllib.loads(BASE)
PATHS = [
    *_paths(BASE_DOC),
    ("robot", "extra"),
    ("robot", "a_max"),
    ("robot", "j_max"),
    ("weights", "Qa"),
    ("task", "poses", 0, "extra"),
]


@settings(max_examples=60, deadline=None)
@given(path=st.sampled_from(PATHS), value=_values)
def test_any_wrong_value_is_a_scenario_error(path: tuple, value: object) -> None:
    doc = copy.deepcopy(BASE_DOC)
    node = doc
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    try:
        loads_scenario(tomli_w.dumps(doc), source="fuzz.toml")
    except ScenarioError as exc:
        assert str(exc).startswith("fuzz.toml: ") and "\n" not in str(exc)
