"""The README's Python example is a test: it must run and reach its target."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_example_runs_and_reaches() -> None:
    code = re.search(r"## Python in 15 lines\n\n```python\n(.*?)```", README.read_text(), re.S)
    assert code is not None
    assert len(code.group(1).strip().splitlines()) <= 15
    scope: dict = {}
    with contextlib.redirect_stdout(io.StringIO()) as out:
        exec(compile(code.group(1), "README.md", "exec"), scope)
    assert "solved" in out.getvalue()
    error = float(out.getvalue().split()[-1])
    assert error < 5e-3  # [m] within 10 s of simulated time
