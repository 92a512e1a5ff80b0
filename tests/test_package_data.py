"""The files the package reads besides its Python (C sources and headers, scenario files, URDFs)
are all named by ``pyproject.toml``'s package data, so that a wheel carries them: an editable
install, as the tests run, would not notice one left out."""

from __future__ import annotations

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "cnmpc"


def _data_files() -> list[Path]:
    return sorted(
        p.relative_to(PACKAGE)
        for p in PACKAGE.rglob("*")
        if p.is_file() and p.suffix not in {".py", ".pyc"} and "__pycache__" not in p.parts
    )


def test_every_data_file_is_in_the_package_data():
    patterns = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"][
        "package-data"
    ]["cnmpc"]
    files = _data_files()
    assert any(f.suffix == ".h" for f in files)  # the riccati QP solver's header is among them
    missing = [str(f) for f in files if not any(f.match(pattern) for pattern in patterns)]
    assert missing == [], f"not in [tool.setuptools.package-data]: {missing}"
