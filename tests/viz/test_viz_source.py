"""Replays of runs of scenario files: the log stores the file's absolute path, `cnmpc replay`
rebuilds the scene from it, and a file that has gone gives an error pointing at --scenario."""

from __future__ import annotations

from pathlib import Path

import pytest

from cnmpc.cli import main
from cnmpc.scenarios.files import builtin_path
from cnmpc.sim.log import RunLog

pytest.importorskip("viser", reason="needs the viz extra")


def test_a_scenario_file_run_replays_from_its_path(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    text = builtin_path("fixed-pose").read_text()
    assert 'name = "fixed-pose"' in text
    (tmp_path / "mine").mkdir()
    toml = tmp_path / "mine" / "tiny.toml"
    toml.write_text(text.replace('name = "fixed-pose"', 'name = "tiny-file"'))
    monkeypatch.chdir(tmp_path)
    assert main(["run", "mine/tiny.toml", "--steps", "3", "--out", "run"]) == 0  # relative
    log = tmp_path / "run" / "log.npz"
    assert RunLog.load(log).scenario == str(toml.resolve())  # not the name "tiny-file"
    assert main(["replay", str(log), "--html", "replay.html"]) == 0
    assert (tmp_path / "replay.html").stat().st_size > 100_000
    capsys.readouterr()

    moved = toml.rename(tmp_path / "moved.toml")
    assert main(["replay", str(log), "--html", "again.html"]) == 2
    err = capsys.readouterr().err
    assert str(toml.resolve()) in err and "no longer exists" in err and "--scenario" in err
    assert not (tmp_path / "again.html").exists()
    assert main(["replay", str(log), "--html", "again.html", "--scenario", str(moved)]) == 0
