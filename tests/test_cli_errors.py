"""Every CLI error path (bad file, bad option, bad value) exits 2 with one clear line."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from cnmpc.cli import main


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("cli")
    (d / "bad.toml").write_text("not = [toml\n")
    (d / "afile").write_text("a file, not a folder\n")
    return d


# (argv with {d} for the files folder, message fragment)
CASES = [
    # campaign
    (["campaign", "--n", "0"], "--n must be an integer ≥ 1, got 0"),
    (["campaign", "--n", "x"], "argument --n: invalid int value: 'x'"),
    (["campaign", "--jobs", "0"], "--jobs must be an integer ≥ 1, got 0"),
    (["campaign", "--start", "-1"], "--start must be an integer ≥ 0"),
    (["campaign", "--max-minutes", "0"], "--max-minutes must be a finite number > 0"),
    (["campaign", "--n", "1", "--out", "{d}/afile"], "--out must be a directory"),
    (["campaign", "--family", "ur5"], "scene family must be one of lwr4, panda, got 'ur5'"),
    (["campaign", "--frobnicate"], "unrecognized arguments: --frobnicate"),
    # soak
    (["soak", "--minutes", "0"], "--minutes must be a finite number > 0, got 0.0"),
    (["soak", "--minutes", "nan"], "--minutes must be a finite number > 0, got nan"),
    (["soak", "--minutes", "soon"], "argument --minutes: invalid float value: 'soon'"),
    (["soak", "--block", "0"], "--block must be an integer ≥ 1, got 0"),
    (["soak", "--out", "{d}/afile"], "--out must be a directory"),
    # run, init, bench, replay
    (["run", "nope"], "unknown scenario 'nope'"),
    (["run", "{d}/missing.toml"], "no such scenario file"),
    (["run", "{d}/bad.toml"], "malformed TOML"),
    (["run", "fixed-pose", "--steps", "0"], "--steps must be an integer ≥ 1"),
    (["run", "fixed-pose", "--solver", "nope"], "unknown solver 'nope'"),
    (["init", "fixed-pose", "{d}/x.txt"], "FILE must end in .toml"),
    (["bench", "--steps", "0"], "--steps must be an integer ≥ 1"),
    (["replay", "{d}/missing.npz"], "does not exist"),
    (["frobnicate"], "invalid choice: 'frobnicate'"),
]


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse's errors leave through Parser.exit
        rc = exc.code
    return rc, capsys.readouterr().err


@pytest.mark.parametrize(("argv", "fragment"), CASES, ids=[" ".join(c[0]) for c in CASES])
def test_error_exits_2_with_one_line(
    argv: list[str], fragment: str, files: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rc, err = _run([a.format(d=files) for a in argv], capsys)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2
    assert len(lines) == 1, err
    assert lines[0].startswith("cnmpc: error:") and fragment in lines[0]
    assert "Traceback" not in err


def test_exit_code_of_the_process() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "cnmpc.cli", "soak", "--minutes", "-1"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip() == "cnmpc: error: --minutes must be a finite number > 0, got -1.0"
