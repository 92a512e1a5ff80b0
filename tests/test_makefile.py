"""The Makefile's choice of Python: the first python3.X with X ≥ 11 on PATH, or one error line.

The PATH holds only stub interpreters (shell scripts named ``python3.X``), so the tests show what
happens on a machine that has only those.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FIND = ROOT / "tools" / "find-python.sh"
SH = "/bin/sh"


def _stub_python(folder: Path, name: str) -> Path:
    """A fake interpreter ``name`` whose ``-m venv DIR`` logs its call and makes DIR/bin/{python,pip}."""
    folder.mkdir(parents=True, exist_ok=True)
    exe = folder / name
    exe.write_text(
        "#!/bin/sh\n"
        f'echo "{name} $*" >> "{folder}/calls.log"\n'
        'if [ "$1" = -m ] && [ "$2" = venv ]; then\n'
        '  /bin/mkdir -p "$3/bin"\n'
        "  for f in python pip; do\n"
        '    printf "#!/bin/sh\\n" > "$3/bin/$f" && /bin/chmod +x "$3/bin/$f"\n'
        "  done\n"
        "fi\n"
    )
    exe.chmod(0o755)
    return exe


def _find(path: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [SH, str(FIND), *args], env={"PATH": str(path)}, capture_output=True, text=True, timeout=30
    )


@pytest.mark.parametrize(
    ("present", "chosen"),
    [
        (["python3.13"], "python3.13"),
        (["python3.12", "python3.13"], "python3.12"),
        (["python3.10", "python3.14"], "python3.14"),
        (["python3.11", "python3.12"], "python3.11"),
    ],
)
def test_first_python3_x_with_x_at_least_11(
    tmp_path: Path, present: list[str], chosen: str
) -> None:
    for name in present:
        _stub_python(tmp_path, name)
    proc = _find(tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == str(tmp_path / chosen)


@pytest.mark.parametrize("present", [[], ["python3.10", "python3", "python3.9"]])
def test_no_python_is_one_error_line(tmp_path: Path, present: list[str]) -> None:
    for name in present:
        _stub_python(tmp_path, name)
    proc = _find(tmp_path)
    assert proc.returncode == 1 and proc.stdout == ""
    assert len(proc.stderr.strip().splitlines()) == 1
    assert "python3.11" in proc.stderr and "PYTHON=" in proc.stderr


def test_python_override(tmp_path: Path) -> None:
    _stub_python(tmp_path, "python3.12")
    mine = _stub_python(tmp_path / "mine", "py")
    assert _find(tmp_path, str(mine)).stdout.strip() == str(mine)
    proc = _find(tmp_path, "python9")
    assert proc.returncode == 1 and "PYTHON=python9" in proc.stderr


def _make_venv(venv: Path, path: Path) -> subprocess.CompletedProcess[str]:
    """``make <venv>/bin/python`` with only ``path`` on PATH."""
    make = str(shutil.which("make"))
    return subprocess.run(
        [make, "-C", str(ROOT), f"VENV={venv}", f"{venv}/bin/python"],
        env={"PATH": str(path)},
        capture_output=True,
        text=True,
        timeout=60,
    )


@pytest.mark.skipif(shutil.which("make") is None, reason="needs GNU make")
def test_make_builds_the_venv_with_the_stub(tmp_path: Path) -> None:
    stubs, venv = tmp_path / "bin", tmp_path / "venv"
    _stub_python(stubs, "python3.13")
    proc = _make_venv(venv, stubs)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert (stubs / "calls.log").read_text().splitlines() == [f"python3.13 -m venv {venv}"]

    empty = tmp_path / "empty"
    empty.mkdir()
    proc = _make_venv(tmp_path / "v2", empty)
    assert proc.returncode != 0
    assert "find-python: no python3.11" in proc.stderr
    assert not (tmp_path / "v2").exists()
