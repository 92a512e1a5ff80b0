"""The HTML export: one self-contained file per paper scenario, its embedded recording decoded
and checked (the browser tests render it), and the `cnmpc replay` command."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

from cnmpc.cli import main
from cnmpc.scenarios import get_scenario, paper_scenario_names

pytest.importorskip("viser", reason="needs the viz extra")

STEPS = 6


@pytest.mark.parametrize("name", paper_scenario_names())
def test_each_paper_scenario_exports_a_self_contained_replay(
    name: str, make_log: object, recording: object
) -> None:
    from cnmpc.viz.html import replay_html
    from cnmpc.viz.scene import replay_from_log

    sc = get_scenario(name)
    html = replay_html(replay_from_log(sc.problem, make_log(sc, STEPS), name))
    # Nothing is loaded from elsewhere: no external scripts, styles or imports.
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", html)
    assert not re.search(r"@import\s+url\(\s*['\"]?https?:", html)
    rec = recording(html)
    assert rec["durationSeconds"] == pytest.approx(STEPS * sc.problem.Ts)
    names = {m[1].get("name") for m in rec["messages"] if isinstance(m[1], dict)}
    assert {"/reference", "/prediction", "/floor"} <= names
    assert sum(n.startswith("/robot/") for n in names if n) >= 4
    n_points = len(sc.problem.test_points)
    assert {f"/test_points/{i}" for i in range(n_points)} <= names
    assert ("/obstacles/0" in names) == (sc.obstacles is not None)
    assert ("/robot/platform" in names) == (sc.problem.robot.n_platform == 3)


def test_cli_replay_writes_html(make_log: object, tmp_path: Path, capsys) -> None:
    make_log(get_scenario("mobile-path-cost"), 4).save(tmp_path / "log.npz")
    out = tmp_path / "sub" / "replay.html"
    assert main(["replay", str(tmp_path / "log.npz"), "--html", str(out)]) == 0
    assert out.stat().st_size > 100_000
    assert "wrote" in capsys.readouterr().out
    assert main(["replay", str(tmp_path / "log.npz"), "--html", str(out), "--speed", "0"]) == 2
    assert "--speed" in capsys.readouterr().err


def test_cli_names_the_extra_when_viser_is_missing(
    make_log: object, tmp_path: Path, monkeypatch, capsys
) -> None:
    make_log(get_scenario("fixed-pose"), 2).save(tmp_path / "log.npz")
    monkeypatch.setitem(sys.modules, "viser", None)  # import viser now raises ImportError
    assert main(["replay", str(tmp_path / "log.npz"), "--html", str(tmp_path / "x.html")]) == 2
    assert capsys.readouterr().err.strip() == (
        "cnmpc: error: the viewer needs 'pip install cnmpc[viz]'"
    )
    assert not (tmp_path / "x.html").exists()


def test_panda_export_carries_its_meshes(make_log: object, recording: object) -> None:
    from cnmpc.viz.html import replay_html
    from cnmpc.viz.scene import Mesh, replay_from_log

    sc = get_scenario("panda-pose-obstacles")
    replay = replay_from_log(sc.problem, make_log(sc, STEPS), sc.name)
    html = replay_html(replay)
    meshes = {f"/robot/{b.name}" for b in replay.scene.bodies if isinstance(b, Mesh)}
    assert len(meshes) == len(sc.problem.robot.visuals) == 11
    sent = {
        m[1]["name"]
        for m in recording(html)["messages"]
        if isinstance(m[1], dict) and m[1].get("type") == "MeshMessage"
    }
    assert meshes <= sent
    assert len(html) < 3_000_000  # decimated: the Panda's DAE files are 11 MB
