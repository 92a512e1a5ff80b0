"""The scenario-file schema: a declarative table of allowed keys, their types, units and
defaults, per section, and the checker that reports the first bad key.

Each key is a :class:`Key` with a :class:`Kind` that checks and converts one TOML value. An
error names the file, the top-level section, the key's path inside it and what is allowed:
``scene.toml: [task] key 'poses[3].rpy_deg': expected 3 numbers, got 2``.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from cnmpc import limits
from cnmpc.errors import ScenarioError
from cnmpc.limits import Range
from cnmpc.servo import SERVO_RATE

REQUIRED = object()  # marker: the key has no default


@dataclass(frozen=True)
class Where:
    """Where a value sits: the file, its top-level section and the key path inside it.

    Attributes:
        source: the file name shown in messages.
        section: top-level table, ``""`` for top-level keys.
        path: key path inside the section, e.g. ``"poses[3].rpy_deg"``.
        text: the file's text, to find a key's line where it is unambiguous.
    """

    source: str
    section: str = ""
    path: str = ""
    text: str = field(default="", repr=False, compare=False)

    def key(self, name: str) -> Where:
        """The location of key ``name`` inside this one (a section at top level)."""
        if not self.section and not self.path and name in SECTIONS:
            return Where(self.source, name, "", self.text)
        path = f"{self.path}.{name}" if self.path else name
        return Where(self.source, self.section, path, self.text)

    def item(self, i: int) -> Where:
        """Entry ``i`` of the array at this location."""
        return Where(self.source, self.section, f"{self.path}[{i}]", self.text)

    def label(self) -> str:
        """``[section] key 'path'`` (or a part of it), with the line where it is unique."""
        head = f"[{self.section}]" if self.section else ""
        if self.path:
            head = f"{head} key {self.path!r}".strip()
        line = find_line(self.text, self.path.rsplit(".", 1)[-1].split("[")[0])
        return f"{head} (line {line})" if line else head

    def error(self, message: str) -> ScenarioError:
        """A :class:`ScenarioError`: ``source: [section] key 'path': message``."""
        label = self.label()
        return ScenarioError(
            f"{self.source}: {label}: {message}" if label else f"{self.source}: {message}"
        )


def find_line(text: str, key: str) -> int | None:
    """The 1-based line where ``key = …`` is assigned or ``[….key]`` opens, if exactly one
    line does."""
    if not key or not text:
        return None
    k = re.escape(key)
    pat = re.compile(rf'(^|[\s{{,])"?{k}"?\s*=|^\s*\[\[?\s*([\w"-]+\.)*"?{k}"?\s*\]')
    hits = [i for i, line in enumerate(text.splitlines(), 1) if pat.search(line.split("#")[0])]
    return hits[0] if len(hits) == 1 else None


def describe(value: object) -> str:
    """A short description of a TOML value for messages: its type and, if small, the value."""
    if isinstance(value, bool):
        return f"boolean {str(value).lower()}"
    if isinstance(value, int | float):
        return f"number {value}"
    if isinstance(value, str):
        return f"string {value!r}"
    if isinstance(value, list):
        return f"an array of {len(value)}"
    if isinstance(value, dict):
        return "a table"
    return type(value).__name__


# -- kinds: check and convert one value --------------------------------------------------------
class Kind:
    """A value type: ``check`` converts a TOML value or raises an error at ``where``."""

    allowed = "a value"

    def check(self, value: object, where: Where) -> Any:
        raise NotImplementedError

    def fail(self, value: object, where: Where) -> ScenarioError:
        return where.error(f"expected {self.allowed}, got {describe(value)}")


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


@dataclass(frozen=True)
class Number(Kind):
    """A finite number (TOML integer or float) in ``limit`` (:mod:`cnmpc.limits`)."""

    limit: Range

    @property
    def allowed(self) -> str:  # type: ignore[override]
        kind = "a number" if self.limit.infinite else "a finite number"
        return f"{kind} in {self.limit.text()}"

    def check(self, value: object, where: Where) -> float:
        if not _is_number(value) or not self.limit.contains(float(value)):
            raise self.fail(value, where)
        return float(value)


@dataclass(frozen=True)
class Integer(Kind):
    """An integer in ``limit``."""

    limit: Range

    @property
    def allowed(self) -> str:  # type: ignore[override]
        return f"an integer in {self.limit.text()}"

    def check(self, value: object, where: Where) -> int:
        if (
            not isinstance(value, int)
            or isinstance(value, bool)
            or not self.limit.contains(float(value))
        ):
            raise self.fail(value, where)
        return value


@dataclass(frozen=True)
class Boolean(Kind):
    """``true`` or ``false``."""

    allowed = "true or false"

    def check(self, value: object, where: Where) -> bool:
        if not isinstance(value, bool):
            raise self.fail(value, where)
        return value


@dataclass(frozen=True)
class String(Kind):
    """A string, optionally one of ``choices``."""

    choices: tuple[str, ...] = ()

    @property
    def allowed(self) -> str:  # type: ignore[override]
        return f"one of {', '.join(map(repr, self.choices))}" if self.choices else "a string"

    def check(self, value: object, where: Where) -> str:
        if not isinstance(value, str) or (self.choices and value not in self.choices):
            raise self.fail(value, where)
        return value


@dataclass(frozen=True)
class Vector(Kind):
    """An array of ``n`` finite numbers (any length ≥ 1 when ``n`` is None), each in ``limit``."""

    n: int | None = None
    limit: Range = limits.COORDINATE

    @property
    def allowed(self) -> str:  # type: ignore[override]
        what = f"{self.n} numbers" if self.n else "an array of numbers"
        return f"{what}, each in {self.limit.text()}"

    def check(self, value: object, where: Where) -> list[float]:
        if not isinstance(value, list):
            raise self.fail(value, where)
        if (self.n is not None and len(value) != self.n) or not value:
            what = f"{self.n} numbers" if self.n else "an array of numbers"
            raise where.error(f"expected {what}, got {len(value)}")
        item = Number(self.limit)
        for i, v in enumerate(value):
            item.check(v, where.item(i))
        return [float(v) for v in value]


@dataclass(frozen=True)
class ScalarOrVector(Kind):
    """A number, or an array of numbers (its length is checked once the robot is known)."""

    limit: Range
    per: str = "joint"

    @property
    def allowed(self) -> str:  # type: ignore[override]
        bound = f" in {self.limit.text()}"
        return f"a number{bound} or one number{bound} per {self.per}"

    def check(self, value: object, where: Where) -> float | list[float]:
        if isinstance(value, list):
            return Vector(None, self.limit).check(value, where)
        if not _is_number(value) or not self.limit.contains(float(value)):
            raise self.fail(value, where)
        return float(value)


@dataclass(frozen=True)
class Matrix(Kind):
    """An array of rows, each of ``cols`` numbers in ``limit``."""

    cols: int
    limit: Range = limits.COORDINATE

    @property
    def allowed(self) -> str:  # type: ignore[override]
        return f"an array of rows of {self.cols} numbers"

    def check(self, value: object, where: Where) -> list[list[float]]:
        if not isinstance(value, list) or not value:
            raise self.fail(value, where)
        return [
            Vector(self.cols, self.limit).check(row, where.item(i)) for i, row in enumerate(value)
        ]


@dataclass(frozen=True)
class StringList(Kind):
    """An array of strings, each one of ``choices``."""

    choices: tuple[str, ...] = ()

    @property
    def allowed(self) -> str:  # type: ignore[override]
        return f"an array of strings ({', '.join(map(repr, self.choices))})"

    def check(self, value: object, where: Where) -> list[str]:
        if not isinstance(value, list):
            raise self.fail(value, where)
        return [String(self.choices).check(v, where.item(i)) for i, v in enumerate(value)]


@dataclass(frozen=True)
class Options(Kind):
    """A table of solver options: any key, each value a string, number or boolean."""

    allowed = "a table of option = string, number or boolean"

    def check(self, value: object, where: Where) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(value, where)
        for k, v in value.items():
            if not isinstance(v, str | int | float | bool):
                raise where.key(k).error(f"expected a string, number or boolean, got {describe(v)}")
        return dict(value)


@dataclass(frozen=True)
class Table(Kind):
    """A table with the keys of ``keys``."""

    keys: Mapping[str, Key]

    allowed = "a table"

    def check(self, value: object, where: Where) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(value, where)
        return check_table(value, self.keys, where)


@dataclass(frozen=True)
class TableArray(Kind):
    """An array of tables, each with the keys of ``keys``."""

    keys: Mapping[str, Key]
    allowed = "an array of tables ([[...]])"

    def check(self, value: object, where: Where) -> list[dict[str, Any]]:
        if not isinstance(value, list):
            raise self.fail(value, where)
        out = []
        for i, v in enumerate(value):
            if not isinstance(v, dict):
                raise where.item(i).error(f"expected a table, got {describe(v)}")
            out.append(check_table(v, self.keys, where.item(i)))
        return out


@dataclass(frozen=True)
class Key:
    """One allowed key: its kind, default (or :data:`REQUIRED`), unit and meaning."""

    kind: Kind
    default: Any = None
    unit: str = ""
    doc: str = ""

    @property
    def required(self) -> bool:
        return self.default is REQUIRED


def check_table(value: Mapping[str, Any], keys: Mapping[str, Key], where: Where) -> dict[str, Any]:
    """Check every key of a table against ``keys``: unknown, missing and badly typed keys."""
    for name in value:
        if name not in keys:
            close = difflib.get_close_matches(name, list(keys), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise where.key(name).error(f"unknown key{hint}; allowed keys here: {', '.join(keys)}")
    out: dict[str, Any] = {}
    for name, key in keys.items():
        if name in value:
            out[name] = key.kind.check(value[name], where.key(name))
        elif key.required and isinstance(key.kind, Table):
            raise where.key(name).error("missing required table")
        elif key.required:
            raise where.key(name).error(f"missing required key: {key.kind.allowed}")
    return out


# -- the sections -------------------------------------------------------------------------------
JOINT_KINDS = ("revolute", "prismatic")
OBSTACLE_MODES = ("none", "cost", "constraint", "both")
TASK_KINDS = ("pose", "trajectory", "path")

POSE = {
    "position": Key(Vector(3), REQUIRED, "m", "position (x, y, z) in the world frame"),
    "quat_wxyz": Key(Vector(4), None, "", "orientation as a quaternion (w, x, y, z), normalised"),
    "rpy_deg": Key(
        Vector(3),
        None,
        "deg",
        "orientation as roll, pitch, yaw about the fixed x, y, z axes: R = Rz(yaw)·Ry(pitch)·Rx(roll)",
    ),
}
TIMED_POSE = {"t": Key(Number(limits.TIME), None, "s", "time stamp (trajectory only)"), **POSE}

DH = {
    "rows": Key(Matrix(4), REQUIRED, "m, rad, m, rad", "standard DH rows (a, alpha, d, theta)"),
    "kinds": Key(StringList(JOINT_KINDS), None, "", "joint kind per row; default all revolute"),
    "q_min": Key(Vector(), None, "rad or m", "lower position limits; default unlimited"),
    "q_max": Key(Vector(), None, "rad or m", "upper position limits; default unlimited"),
    "v_max": Key(ScalarOrVector(limits.VELOCITY), 1.0, "rad/s or m/s", "velocity limits"),
}
URDF = {
    "path": Key(
        String(),
        REQUIRED,
        "",
        "URDF file, relative to the scenario file; 'example-robot-data:REL' for a file of that package",
    ),
    "tip_link": Key(String(), REQUIRED, "", "link whose frame is the end effector"),
    "base_link": Key(String(), None, "", "link whose frame is the world frame; default the root"),
    "v_max_default": Key(
        Number(limits.VELOCITY), 1.0, "rad/s or m/s", "velocity limit where the URDF gives none"
    ),
}
OMNI_BASE = {
    "mount_xyz": Key(Vector(3), [0.0, 0.0, 0.0], "m", "arm base position on the platform"),
    "mount_rpy_deg": Key(
        Vector(3), [0.0, 0.0, 0.0], "deg", "arm base orientation on the platform (rpy)"
    ),
    "v_xy": Key(Number(limits.VELOCITY), 0.8, "m/s", "platform speed limit per axis"),
    "v_yaw": Key(Number(limits.VELOCITY), 1.0, "rad/s", "platform yaw rate limit"),
    "a_xy": Key(Number(limits.ACCELERATION), 1.0, "m/s²", "platform acceleration limit per axis"),
    "a_yaw": Key(Number(limits.ACCELERATION), 1.5, "rad/s²", "platform yaw acceleration limit"),
    "j_xy": Key(Number(limits.JERK), 20.0, "m/s³", "platform jerk limit per axis"),
    "j_yaw": Key(Number(limits.JERK), 30.0, "rad/s³", "platform yaw jerk limit"),
}
#: Radii, margins and half sizes of spheres and primitives [m].
LENGTH = limits.Range(0.0, 100.0, "m")

SPHERE = {
    "link": Key(String(), REQUIRED, "", "link frame the sphere is fixed in"),
    "centre": Key(Vector(3), [0.0, 0.0, 0.0], "m", "its centre in that link frame"),
    "radius": Key(Number(LENGTH), REQUIRED, "m", "its radius (≥ 0; 0 is a point)"),
}
ROBOT = {
    "preset": Key(String(), None, "", "a preset robot (see `cnmpc.robots.PRESETS`)"),
    "dh": Key(Table(DH), None, "", "a standard DH table"),
    "urdf": Key(Table(URDF), None, "", "a serial chain of a URDF file"),
    "name": Key(
        String(), None, "", "the robot's name; default the preset's, 'dh-robot' or the URDF's"
    ),
    "omni_base": Key(
        Table(OMNI_BASE), None, "", "put the arm on an omnidirectional base (x, y, yaw)"
    ),
    "a_max": Key(
        ScalarOrVector(limits.ACCELERATION),
        None,
        "rad/s² or m/s²",
        "acceleration limits, one per joint or one for all; a preset's own by default, "
        "required for 'dh' and 'urdf' robots (a URDF has none)",
    ),
    "j_max": Key(
        ScalarOrVector(limits.JERK),
        None,
        "rad/s³ or m/s³",
        "jerk limits, one per joint or one for all; like a_max",
    ),
    "q0": Key(Vector(), REQUIRED, "rad or m", "start configuration, one value per joint"),
    "home": Key(
        Vector(), None, "rad or m", "home configuration pulled towards by Qq; default q = 0"
    ),
    "self_collision": Key(
        Boolean(), True, "", "keep the robot's collision spheres apart (robots with a model)"
    ),
    "spheres": Key(
        TableArray(SPHERE),
        None,
        "",
        "collision spheres, replacing the robot's model; pairs: spheres pair_gap links apart",
    ),
    "pair_gap": Key(
        Integer(limits.SLOTS),
        2,
        "",
        "with 'spheres': pair two spheres when their links are at least this many frames apart",
    ),
}
TASK = {
    "kind": Key(String(TASK_KINDS), REQUIRED, "", "pose, trajectory or path"),
    "pose": Key(Table(POSE), None, "", "the target (kind = 'pose')"),
    "poses": Key(TableArray(TIMED_POSE), None, "", "poses with 't' (trajectory) or without (path)"),
    "rotation_length": Key(
        Number(limits.TOLERANCE),
        0.1,
        "m/rad",
        "path only: arc length counted per radian where the path only turns",
    ),
}
POINT = {
    "position": Key(Vector(3), REQUIRED, "m", "position at t = 0 in the world frame"),
    "velocity": Key(
        Vector(3, limits.VELOCITY_COMPONENT), None, "m/s", "constant velocity; default static"
    ),
}
TEST_POINT = {
    "link": Key(
        String(),
        REQUIRED,
        "",
        "link frame the point is fixed in ('base', a joint's link, 'tool', 'platform')",
    ),
    "offset": Key(Vector(3), [0.0, 0.0, 0.0], "m", "position in that link frame"),
    "d_min": Key(Number(limits.D_MIN), REQUIRED, "m", "minimum distance to any obstacle point"),
    "c": Key(Number(limits.POSITIVE_WEIGHT), 0.1, "m²", "barrier weight of c/(d² − d_min²)"),
}
OBSTACLES = {
    "mode": Key(String(OBSTACLE_MODES), "none", "", "how obstacles enter the problem"),
    "points": Key(TableArray(POINT), None, "", "obstacle points"),
    "test_points": Key(
        TableArray(TEST_POINT), None, "", "points on the robot; default the robot's"
    ),
    "slots": Key(
        Integer(limits.POINT_SLOTS),
        6,
        "",
        "obstacle points per test point passed to the solver (K); 0: no points",
    ),
    "barrier_margin": Key(
        Number(limits.BARRIER_MARGIN), 0.05, "", "barrier continued below barrier_margin·d_min²"
    ),
    "slack_weight": Key(
        Number(limits.POSITIVE_WEIGHT), 1e4, "1/m²", "exact-penalty weight of the constraint slack"
    ),
    "self_margin": Key(
        Number(LENGTH), 0.01, "m", "extra distance between a pair's sphere surfaces"
    ),
    "self_slots": Key(Integer(limits.SLOTS), 8, "", "sphere pairs per stage passed to the solver"),
    "scene_d_min": Key(
        Number(LENGTH), 0.05, "m", "minimum distance of a sphere's surface from a scene primitive"
    ),
    "scene_slots": Key(
        Integer(limits.SLOTS), 4, "", "robot spheres per primitive passed to the solver"
    ),
    "collision_c": Key(
        Number(limits.POSITIVE_WEIGHT),
        0.01,
        "m²",
        "barrier weight of scene primitives (cost modes)",
    ),
}
HALFSPACE = {
    "normal": Key(Vector(3), REQUIRED, "", "outward normal n: the solid is n·x ≤ offset"),
    "offset": Key(Number(limits.COORDINATE), 0.0, "m", "the plane n·x = offset (n normalised)"),
}
BOX = {
    "centre": Key(Vector(3), REQUIRED, "m", "its centre in the world frame"),
    "half_extents": Key(Vector(3, LENGTH), REQUIRED, "m", "half its side lengths, each > 0"),
    "rpy_deg": Key(Vector(3), [0.0, 0.0, 0.0], "deg", "its orientation (roll, pitch, yaw)"),
}
SPHERE_OBSTACLE = {
    "centre": Key(Vector(3), REQUIRED, "m", "its centre in the world frame"),
    "radius": Key(Number(LENGTH), REQUIRED, "m", "its radius (≥ 0)"),
}
SCENE = {
    "halfspaces": Key(TableArray(HALFSPACE), None, "", "half-spaces: floor, table top, walls"),
    "boxes": Key(TableArray(BOX), None, "", "boxes"),
    "spheres": Key(TableArray(SPHERE_OBSTACLE), None, "", "balls"),
}
WEIGHTS = {
    "Qv": Key(ScalarOrVector(limits.WEIGHT), 1.0, "1/(rad/s)²", "joint velocities, per joint"),
    "Qa": Key(
        ScalarOrVector(limits.WEIGHT),
        0.0,
        "1/(rad/s)²",
        "velocity changes v_k − v_{k−1} between stages, per joint",
    ),
    "Qq": Key(
        ScalarOrVector(limits.WEIGHT), 0.01, "1/rad²", "joint positions away from home, per joint"
    ),
    "Qe": Key(
        ScalarOrVector(limits.WEIGHT, "pose axis (x, y, z, rx, ry, rz)"),
        100.0,
        "1/m², 1/rad²",
        "pose error over the horizon",
    ),
    "Rq": Key(ScalarOrVector(limits.WEIGHT), 0.0, "1/rad²", "joint positions at the horizon's end"),
    "Re": Key(
        ScalarOrVector(limits.WEIGHT, "pose axis (x, y, z, rx, ry, rz)"),
        1000.0,
        "1/m², 1/rad²",
        "pose error at the horizon's end",
    ),
    "q_vtheta": Key(Number(limits.WEIGHT), 0.0, "s²/m²", "path speed v_θ² (q_vθ)"),
    "q_theta": Key(
        Number(limits.WEIGHT), 1.0, "1/m²", "path progress (θ − θ_max)² over the horizon (q_θ)"
    ),
    "r_theta": Key(Number(limits.WEIGHT), 10.0, "1/m²", "path progress at the horizon's end (r_θ)"),
    "r_O": Key(
        Number(limits.WEIGHT), 1.0, "", "obstacle cost at the horizon's end, times the stage cost"
    ),
}
CONTROLLER = {
    "Ts": Key(Number(limits.SAMPLE_TIME), 0.1, "s", "sample time"),
    "Np": Key(Integer(limits.HORIZON), 10, "", "prediction horizon in steps"),
    "solver": Key(String(), "ipopt", "", "solver backend (`cnmpc.solvers.available_backends()`)"),
    "solver_options": Key(Options(), None, "", "options passed to the backend"),
    "v_theta_min": Key(Number(limits.SPEED), 0.0, "m/s", "path only: least path speed"),
    "v_theta_max": Key(Number(limits.VELOCITY), 0.5, "m/s", "path only: greatest path speed"),
    "max_solve_time": Key(
        Number(limits.SOLVE_BUDGET),
        None,
        "ms",
        "time budget per step: the solver stops in time, a later solution is discarded for the "
        "previous plan; none by default (`inf`: none)",
    ),
    "tracking_margin": Key(
        Number(limits.ROOM),
        None,
        "m",
        "room planned for the plant's tracking error: every minimum distance larger by it; "
        "the plant's own by default (MuJoCo 1 mm, kinematic 0)",
    ),
}
RUN = {
    "duration": Key(Number(limits.DURATION), REQUIRED, "s", "simulated time"),
    "position_tol": Key(
        Number(limits.TOLERANCE), 1e-3, "m", "final position error counted as reached"
    ),
    "orientation_tol": Key(
        Number(limits.TOLERANCE), 1e-2, "rad", "final orientation error counted as reached"
    ),
    "servo_rate": Key(
        Number(limits.SERVO_RATE), SERVO_RATE, "Hz", "rate of the jerk-limited set-point stream"
    ),
}
SECTIONS: dict[str, Mapping[str, Key]] = {
    "robot": ROBOT,
    "task": TASK,
    "obstacles": OBSTACLES,
    "scene": SCENE,
    "weights": WEIGHTS,
    "controller": CONTROLLER,
    "run": RUN,
}
TOP = {
    "name": Key(String(), None, "", "scenario name; default the file name without .toml"),
    "description": Key(String(), "", "", "one line for `cnmpc scenarios`"),
    "paper": Key(String(), "", "", "what the paper reports (built-in scenarios)"),
    "robot": Key(Table(ROBOT), REQUIRED, "", "the robot and its start"),
    "task": Key(Table(TASK), REQUIRED, "", "what the end effector does"),
    "obstacles": Key(Table(OBSTACLES), {}, "", "obstacle points and test points"),
    "scene": Key(Table(SCENE), {}, "", "obstacle primitives: half-spaces, boxes, spheres"),
    "weights": Key(Table(WEIGHTS), {}, "", "cost weights"),
    "controller": Key(Table(CONTROLLER), {}, "", "the MPC"),
    "run": Key(Table(RUN), REQUIRED, "", "the closed-loop run"),
}


def check_document(doc: Mapping[str, Any], where: Where) -> dict[str, Any]:
    """Check a parsed TOML document against the schema; return it with numbers as floats."""
    return check_table(doc, TOP, where)
