"""The viewer in a real browser: headless Chromium renders the exported HTML (from file://,
asserting it requests nothing from the network) and the live viewer; the pictures are checked by the colours
of what must be drawn, the robot's pose in the page against the log, and that playing moves it."""

from __future__ import annotations

import io
import time
from pathlib import Path

import numpy as np
import pytest

from cnmpc.scenarios import get_scenario

pytest.importorskip("viser", reason="needs the viz extra")

VIEWPORT = {"width": 720, "height": 540}
TIMEOUT_MS = 60_000  # software WebGL on a loaded 2-core machine is slow
_NODES_READY = (
    "() => window.__viserMutable && "
    "Object.keys(window.__viserMutable.nodeRefFromName || {}).some(k => k.startsWith('/robot/'))"
)
_HIDE_TOASTS = ".mantine-Notifications-root { display: none !important; }"


def colour_counts(png: bytes) -> dict[str, int]:
    """Pixels of each object colour (style.py) in a screenshot."""
    from PIL import Image

    a = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    r, g, b = a[..., 0], a[..., 1], a[..., 2]
    mean = a.mean(axis=2)
    green = (g > 100) & (g > r + 50) & (g > b + 50)
    # Yellow, also seen through a translucent blue sphere (then darker and less saturated).
    yellow = (r > 110) & (g > 90) & (b < 0.6 * r) & (r - g < 90) & (g - b > 40)
    red = (r > 160) & (g < 90) & (b < 90)
    blue = (b > r + 25) & (b > g + 10) & ~green
    robot = (mean < 150) & (r < 150) & ~green & ~yellow & ~red & (b - r < 90)
    return {
        "robot": int(robot.sum()),
        "test points": int(blue.sum()),
        "obstacles": int(green.sum()),
        "reference": int(yellow.sum()),
        "prediction": int(red.sum()),
    }


def _node_position(page: object, name: str) -> np.ndarray | None:
    pos = page.evaluate(
        "(n) => { const d = window.__viserMutable.nodePoseData[n]; return d ? d.position : null; }",
        name,
    )
    return None if pos is None else np.array(pos, dtype=float)


def _wait_for_pose(
    page: object, name: str, expected: np.ndarray, tol: float = 2e-3, timeout: int = TIMEOUT_MS
) -> None:
    """Wait until node ``name`` sits at ``expected`` [m] (world = its parent, ``/robot``)."""
    page.wait_for_function(
        """([n, e, tol]) => { const d = window.__viserMutable.nodePoseData[n];
            return d && d.position.every((x, i) => Math.abs(x - e[i]) < tol); }""",
        arg=[name, [float(x) for x in expected], tol],
        timeout=timeout,
    )


def _seek_to(page: object, replay: object, k: int, name: str) -> None:
    """Seek to frame ``k`` and wait until node ``name`` is there; the seek is typed again
    every 5 s, since a field typed into while the page is still busy may miss it."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    for _ in range(TIMEOUT_MS // 5000 - 1):
        _seek(page, replay, k)
        try:
            _wait_for_pose(page, name, _body_position(replay, k, name), timeout=5000)
            return
        except PlaywrightTimeout:
            continue
    _seek(page, replay, k)
    _wait_for_pose(page, name, _body_position(replay, k, name))


def _settle(page: object) -> None:
    """Let two frames render, so that the screenshot shows the applied poses."""
    page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")


def _shot(page: object, path: Path) -> bytes:
    _settle(page)
    png = page.screenshot(timeout=TIMEOUT_MS)
    path.write_bytes(png)
    return png


def _counts_once_drawn(page: object, path: Path, minimum: dict[str, int]) -> dict[str, int]:
    """Colour counts of a screenshot, retaken (up to the timeout) until every colour in
    ``minimum`` reaches its count: a live page may still be receiving the scene's nodes."""
    deadline = time.monotonic() + TIMEOUT_MS / 1e3
    while True:
        counts = colour_counts(_shot(page, path))
        if all(counts[k] > v for k, v in minimum.items()) or time.monotonic() > deadline:
            return counts
        page.wait_for_timeout(250)


def _seek(page: object, replay: object, k: int) -> None:
    """Type the time of frame ``k`` into the player's time field (this pauses the playback);
    half a step later, so that the value differs from the one shown and the field fires."""
    page.locator("input").first.fill(f"{(k + 0.5) * replay.dt:.3f}")


def _body_position(replay: object, k: int, name: str) -> np.ndarray:
    body = next(b for b in replay.scene.bodies if f"/robot/{b.name}" == name)
    return (replay.frames[k].links[body.link] @ body.pose)[:3, 3]


def _open(browser: object, url: str, requests: list[str]) -> object:
    page = browser.new_page(viewport=VIEWPORT)
    local = ("file://", "data:", "blob:", "http://127.0.0.1", "ws://127.0.0.1")
    page.on("request", lambda r: None if r.url.startswith(local) else requests.append(r.url))
    page.goto(url)
    page.wait_for_function(_NODES_READY, timeout=TIMEOUT_MS)
    page.add_style_tag(content=_HIDE_TOASTS)
    return page


@pytest.fixture(scope="module")
def fixed_replay(make_log: object, tmp_path_factory: pytest.TempPathFactory) -> tuple:
    from cnmpc.viz.html import write_html
    from cnmpc.viz.scene import replay_from_log

    sc = get_scenario("fixed-pose-obstacles")
    replay = replay_from_log(sc.problem, make_log(sc, 20), sc.name)
    path = write_html(replay, tmp_path_factory.mktemp("html") / "fixed.html")
    return replay, path


def test_html_replay_draws_the_scene_offline_and_plays(
    browser: object, fixed_replay: tuple, screenshot_dir: Path
) -> None:
    replay, path = fixed_replay
    blocked: list[str] = []
    page = _open(browser, path.as_uri(), blocked)
    try:
        tip = f"/robot/{[b for b in replay.scene.bodies][-1].name}"
        _seek_to(page, replay, 0, tip)
        first = _shot(page, screenshot_dir / "fixed-start.png")
        counts = colour_counts(first)
        assert counts["robot"] > 800, counts
        assert counts["test points"] > 3000, counts
        assert counts["obstacles"] > 40, counts  # two spheres of 4 cm
        # The target sits inside the tool's translucent sphere, too pale to count by colour:
        # check that the page placed it (its pixels are checked in the mobile test's line).
        target = _node_position(page, "/reference")
        assert target is not None
        np.testing.assert_allclose(target, replay.scene.reference[0], atol=1e-6)
        last = len(replay.frames) - 1
        _seek_to(page, replay, last, tip)
        end = _shot(page, screenshot_dir / "fixed-end.png")
        # Playing from the start moves the robot away from its first pose. Seek back first:
        # from the last frame the player would wrap to frame 0, where the pose is the start's.
        _seek_to(page, replay, 0, tip)
        page.get_by_role("button").first.click()  # play
        page.wait_for_function(
            """([n, e]) => { const d = window.__viserMutable.nodePoseData[n];
                return d && Math.hypot(...d.position.map((x, i) => x - e[i])) > 0.01; }""",
            arg=[tip, [float(x) for x in _body_position(replay, 0, tip)]],
            timeout=TIMEOUT_MS,
        )
        moved = _node_position(page, tip)
        assert moved is not None
        assert np.linalg.norm(moved - _body_position(replay, 0, tip)) > 0.01
    finally:
        page.close()
    assert blocked == [], f"the HTML fetched from the network: {blocked}"
    diff = np.abs(_pixels(first) - _pixels(end)).max(axis=2) > 40
    assert diff.sum() > 500, "the start and end pictures are the same"


def _open_replay(
    browser: object, make_log: object, name: str, steps: int, html: Path
) -> tuple[object, object, object, list[str]]:
    """Export ``steps`` steps of scenario ``name`` to ``html`` and open it: (scenario, replay,
    page, the network requests the page made)."""
    from cnmpc.viz.html import write_html
    from cnmpc.viz.scene import replay_from_log

    sc = get_scenario(name)
    replay = replay_from_log(sc.problem, make_log(sc, steps), sc.name)
    blocked: list[str] = []
    page = _open(browser, write_html(replay, html).as_uri(), blocked)
    return sc, replay, page, blocked


def _pixels(png: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)


def test_html_replay_of_the_mobile_robot(
    browser: object, make_log: object, tmp_path: Path, screenshot_dir: Path
) -> None:
    _, replay, page, blocked = _open_replay(
        browser, make_log, "mobile-trajectory-cost", 10, tmp_path / "mobile.html"
    )
    try:
        _seek_to(page, replay, 0, "/robot/platform")
        counts = colour_counts(_shot(page, screenshot_dir / "mobile-start.png"))
    finally:
        page.close()
    assert blocked == []
    assert counts["robot"] > 300, counts
    assert counts["test points"] > 3000, counts
    assert counts["obstacles"] > 40, counts
    assert counts["reference"] > 200, counts  # the 4 m trajectory line


def test_live_viewer_follows_the_frames(
    browser: object, fixed_replay: tuple, screenshot_dir: Path
) -> None:
    from cnmpc.viz.live import LiveViewer

    replay, _ = fixed_replay
    tip = f"/robot/{replay.scene.bodies[-1].name}"
    with LiveViewer(replay.scene, replay.dt, port=None, quiet=True) as viewer:
        assert viewer.host == "127.0.0.1"
        viewer.add(replay.frames[0])
        page = _open(browser, viewer.url, [])
        try:
            _wait_for_pose(page, tip, _body_position(replay, 0, tip))
            minimum = {"robot": 800, "obstacles": 40}
            counts = _counts_once_drawn(page, screenshot_dir / "live-0.png", minimum)
            assert counts["robot"] > 800, counts
            assert counts["obstacles"] > 40, counts
            for frame in replay.frames[1:]:
                viewer.add(frame)
            last = len(replay.frames) - 1
            _wait_for_pose(page, tip, _body_position(replay, last, tip))
            assert viewer.current == last
            assert page.get_by_text("time [s]").count() >= 1
            assert page.get_by_role("button", name="Play").count() == 1
        finally:
            page.close()


def test_html_replay_draws_the_panda_meshes(
    browser: object, make_log: object, tmp_path: Path, screenshot_dir: Path
) -> None:
    from cnmpc.viz.scene import Mesh

    sc, replay, page, blocked = _open_replay(
        browser, make_log, "panda-pose-obstacles", 6, tmp_path / "panda.html"
    )
    hand = next(f"/robot/{b.name}" for b in replay.scene.bodies[::-1] if isinstance(b, Mesh))
    try:
        _seek_to(page, replay, 0, hand)
        counts = colour_counts(_shot(page, screenshot_dir / "panda-meshes.png"))
        meshes = page.evaluate(
            "() => Object.keys(window.__viserMutable.nodeRefFromName)"
            ".filter(k => k.startsWith('/robot/visual')).length"
        )
    finally:
        page.close()
    assert blocked == []
    assert meshes == len(sc.problem.robot.visuals)
    # ≈15 000 px when drawn whole; a shredded mesh (decimated across texture seams) gave 5 300.
    assert counts["robot"] > 10_000, counts
