"""Fixtures shared across test folders."""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest

from cnmpc import ObstacleSettings, Pose, PoseTarget, Problem, RobotModel
from cnmpc.collision import CollisionModel, CollisionSphere
from cnmpc.control import guard_first, kernels, reference_rows
from cnmpc.ocp import point_distances
from cnmpc.ocp.transcription import Transcription, transcribe
from cnmpc.scenarios import get_scenario
from cnmpc.scene import Box, HalfSpace, Scene, SphereObstacle
from cnmpc.solvers.codegen import CODEGEN_ENV
from cnmpc.solvers.ocpqp import native
from cnmpc.solvers.rti import screen_kernel
from cnmpc.toolchain import compiler_works


def pytest_configure(config: pytest.Config) -> None:
    """The suite runs the rti backend and the controller's sphere clearances interpreted unless
    a test asks for generated code: the first build takes seconds to minutes per problem
    (docs/solvers.md), too long for CI. The tests of the compiled paths
    (tests/solvers/test_solvers_rti_compiled.py, tests/control/test_control_collision_guard.py)
    ask for it."""
    os.environ.setdefault(CODEGEN_ENV, "0")


class FirstStep(NamedTuple):
    """The NLP of a scenario's first control step, as the controller would pose it."""

    tr: Transcription
    p: np.ndarray
    lbw: np.ndarray
    ubw: np.ndarray
    w0: np.ndarray  # the cold-start guess: the robot held at q0


def _first_step(name: str, horizon: int | None = None) -> FirstStep:
    sc = get_scenario(name)
    pb = sc.problem if horizon is None else dataclasses.replace(sc.problem, horizon=horizon)
    return _first_step_of(name, transcribe(pb))


def _first_step_of(name: str, tr: Transcription) -> FirstStep:
    """The first step of scenario ``name`` posed on ``tr`` (its problem, maybe changed)."""
    sc, pb = get_scenario(name), tr.problem
    p = np.zeros(tr.params.size)
    refs = None if pb.is_path else [pb.task.reference(k * pb.Ts) for k in range(1, tr.N + 1)]
    obs = sc.obstacles(0.0) if sc.obstacles else None
    tr.pack_params(p, home=pb.robot.home, refs=refs, obstacles=obs)
    theta0 = pb.task.theta_min if pb.is_path else 0.0
    lbw, ubw = tr.bounds(sc.q0, theta0)
    return FirstStep(tr, p, lbw, ubw, tr.hold(sc.q0, theta0))


@pytest.fixture(scope="session")
def first_step() -> Callable[..., FirstStep]:
    """``first_step(name, horizon=None)``: the first-step NLP of built-in scenario ``name``."""
    return _first_step


@pytest.fixture(scope="session")
def first_step_of() -> Callable[[str, Transcription], FirstStep]:
    """``first_step_of(name, tr)``: scenario ``name``'s first step on the transcription ``tr``
    of its problem with some settings changed."""
    return _first_step_of


# -- a planar arm with collision spheres (tests of self-collision and scenes) -----------------
def _planar_arm(links: int = 3) -> RobotModel:
    """A planar arm of ``links`` 0.4 m links in the xy plane, with spheres on every link and
    pairs between non-adjacent links."""
    robot = RobotModel.from_dh(
        [(0.4, 0.0, 0.0, 0.0)] * links, v_max=1.5, a_max=15.0, j_max=300.0, name="planar"
    )
    names = robot.link_names
    spheres = [CollisionSphere("base", np.zeros(3), 0.08)]
    for name in names[1:-1]:
        spheres += [
            CollisionSphere(name, np.array([-0.2, 0.0, 0.0]), 0.05),
            CollisionSphere(name, np.array([0.0, 0.0, 0.0]), 0.05),
        ]
    order = [names.index(s.link) for s in spheres]
    pairs = [
        (i, j)
        for i in range(len(spheres))
        for j in range(i + 1, len(spheres))
        if abs(order[i] - order[j]) >= 2
    ]
    return replace(robot, collision=CollisionModel(tuple(spheres), tuple(pairs)))


_SCENE = Scene(
    (
        HalfSpace([0.0, 0.0, 1.0], -0.3),
        Box([0.6, 0.5, 0.0], [0.1, 0.2, 0.3]),
        SphereObstacle([-0.5, 0.3, 0.0], 0.1),
    )
)


def _problem(mode: str = "none", self_slots: int = 4, scene: Scene | None = None, **kw) -> Problem:
    robot = _planar_arm()
    target = Pose(np.array([0.5, 0.3, 0.0]), np.eye(3))
    settings = ObstacleSettings(mode=mode, self_slots=self_slots, scene_slots=3, **kw)
    scene = _SCENE if scene is None else scene
    return Problem(robot, PoseTarget(target), Ts=0.1, horizon=3, obstacles=settings, scene=scene)


def _centres(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    """Sphere centres (m, 3) [m] from the numeric frames: the independent reference."""
    frames = robot.frames(q)
    return np.array(
        [
            frames[robot.link_index(s.link)][:3, :3] @ s.centre
            + frames[robot.link_index(s.link)][:3, 3]
            for s in robot.collision.spheres
        ]
    )


@pytest.fixture(scope="session")
def collision_problem() -> Callable[..., Problem]:
    """``f(mode, self_slots, scene, **ObstacleSettings) -> Problem``: a 3-link planar arm with
    spheres on its links, pairs between non-adjacent links, and a three-primitive scene."""
    return _problem


@pytest.fixture(scope="session")
def collision_scene() -> Scene:
    """The default scene of ``collision_problem``: a half-space, a box and a sphere."""
    return _SCENE


@pytest.fixture(scope="session")
def sphere_centres() -> Callable[[RobotModel, np.ndarray], np.ndarray]:
    """``f(robot, q) -> (m, 3)``: collision-sphere centres from the numeric frames [m]."""
    return _centres


@pytest.fixture
def no_compiler(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """A machine without gcc: PATH without it, the default left on, and the compiler probe
    and every library of the package's own C (each loaded once per process) forgotten before
    and after, so that the test sees no compiler whatever ran before it in its worker."""
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.delenv(CODEGEN_ENV, raising=False)
    caches = (compiler_works, native.load, kernels.library, point_distances.library,
              screen_kernel.library, guard_first.library, reference_rows.library)  # fmt: skip
    for cache in caches:
        cache.cache_clear()
    yield
    for cache in caches:
        cache.cache_clear()
