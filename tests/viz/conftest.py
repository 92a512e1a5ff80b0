"""Shared helpers of the viewer tests: synthetic run logs (no solver) and a headless Chromium."""

from __future__ import annotations

import base64
import re
import shutil
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from cnmpc.ocp.obstacles import Obstacles
from cnmpc.scenarios.scenario import Scenario
from cnmpc.sim.log import RunLog

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
#: Software WebGL: CI machines have no GPU.
CHROMIUM_ARGS = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox"]


def joint_motion(scenario: Scenario) -> np.ndarray:
    """A visible joint offset: the arm's shoulder and elbow, and 1.5 m of platform travel."""
    robot = scenario.problem.robot
    dq = np.zeros(robot.n_joints)
    arm = robot.n_platform
    dq[arm + 0], dq[arm + 1], dq[arm + 3] = 0.9, 0.4, -0.5
    if robot.n_platform:
        dq[1] = 1.5
    return dq


def synthetic_log(scenario: Scenario, steps: int) -> RunLog:
    """A run log of ``steps`` steps in which the joints move linearly from ``q0`` by
    :func:`joint_motion`, the prediction continues that motion, and the obstacles are the
    scenario's. It needs no solver, so the viewer is tested on its own."""
    pb = scenario.problem
    robot, N = pb.robot, pb.horizon
    dq = joint_motion(scenario) / steps
    t = np.arange(steps) * pb.Ts
    q = scenario.q0 + np.arange(steps)[:, None] * dq
    q_pred = q[:, None, :] + np.arange(N + 1)[None, :, None] * dq
    obs = [
        (scenario.obstacles(tk) if scenario.obstacles else Obstacles.coerce(None)).points
        for tk in t
    ]
    m = max(len(o) for o in obs)
    obstacles = np.full((steps, m, 3), np.nan)
    for k, o in enumerate(obs):
        obstacles[k, : len(o)] = o
    T = np.array([robot.fk(qk) for qk in q])
    zeros = np.zeros(steps)
    return RunLog(
        t=t,
        q=q,
        v=np.tile(dq / pb.Ts, (steps, 1)),
        ee_p=T[:, :3, 3],
        ee_R=T[:, :3, :3],
        ref_p=T[:, :3, 3],
        ref_R=T[:, :3, :3],
        solve_ms=zeros,
        iterations=zeros.astype(int),
        status=np.array(["solved"] * steps),
        solver_status=np.array(["Solve_Succeeded"] * steps),
        q_pred=q_pred,
        theta=np.full(steps, np.nan),
        v_theta=np.full(steps, np.nan),
        clearance=np.full(steps, np.inf),
        self_clearance=np.full(steps, np.inf),
        obstacles=obstacles,
        scenario=scenario.name,
    )


@pytest.fixture(scope="session")
def browser() -> Iterator[object]:
    """One headless Chromium for every browser test (``make test`` installs it)."""
    playwright = pytest.importorskip("playwright.sync_api", reason="needs the test extra")
    if not Path(CHROMIUM).is_file():
        pytest.skip(f"no Chromium at {CHROMIUM}: `make test` installs Debian's chromium")
    with playwright.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture(scope="session")
def screenshot_dir() -> Path:
    """Where the browser tests leave their screenshots (not committed), to look at."""
    out = Path(__file__).resolve().parents[2] / "out" / "viewer-tests"
    out.mkdir(parents=True, exist_ok=True)
    return out


@pytest.fixture(scope="session")
def make_log() -> object:
    """:func:`synthetic_log`, as a fixture (test modules cannot import conftest)."""
    return synthetic_log


def embedded_recording(html: str) -> dict:
    """The viser recording embedded in a self-contained page: zstd-compressed msgpack after an
    8-byte size."""
    import msgspec
    import zstandard

    b64 = re.search(r'window\.__VISER_EMBED_DATA__="([^"]+)"', html).group(1)
    raw = base64.b64decode(b64)
    inner = zstandard.ZstdDecompressor().decompress(raw[8:], max_output_size=2**28)
    n = int.from_bytes(inner[:8], "little")
    return msgspec.msgpack.decode(inner[8 : 8 + n])


@pytest.fixture(scope="session")
def recording() -> object:
    """:func:`embedded_recording`, as a fixture."""
    return embedded_recording
