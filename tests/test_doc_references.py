"""Every reference to the docs and the README resolves: Markdown links, and ``docs/…`` and
README paths named in code, comments, docstrings and TOML files."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: What is scanned: the sources, tests, docs, tools and top-level files.
SCANNED = ("src", "tests", "docs", "tools", "README.md", "pyproject.toml", "Makefile")
SUFFIXES = {".py", ".md", ".toml", ".sh", ".txt", ".cfg", ""}

#: ``docs/<name>.md`` (not the tail of a longer path such as ``/shared/docs/x.md``).
DOC_PATH = re.compile(r"(?<![\w/.-])docs/[\w./-]*\w")
README = re.compile(r"\bREADME(?:\.md)?\b")
MD_LINK = re.compile(r"\]\(([^)\s]+)\)")


def _files() -> list[Path]:
    out = []
    for name in SCANNED:
        p = ROOT / name
        if p.is_file():
            out.append(p)
        elif p.is_dir():
            out += [
                f
                for f in sorted(p.rglob("*"))
                if f.is_file() and f.suffix in SUFFIXES and "__pycache__" not in f.parts
            ]
    return out


def references(path: Path, text: str) -> list[tuple[str, Path]]:
    """(as written, resolved path) of every doc and README reference in a file's text."""
    refs = [(m.group(), ROOT / m.group()) for m in DOC_PATH.finditer(text)]
    refs += [(m.group(), ROOT / "README.md") for m in README.finditer(text)]
    if path.suffix == ".md":
        for m in MD_LINK.finditer(text):
            target = m.group(1).split("#", 1)[0]
            if target and not re.match(r"[a-z]+:", target):
                refs.append((m.group(1), (path.parent / target).resolve()))
    return refs


def test_the_reference_finder() -> None:
    md = ROOT / "docs" / "x.md"
    found = references(md, "see [a](b.md#c), [web](https://x.org), docs/" + "y.md, /s/docs/z.md")
    assert [ref for ref, _ in found] == ["docs/" + "y.md", "b.md#c"]
    assert found[1][1] == ROOT / "docs" / "b.md"
    assert [ref for ref, _ in references(ROOT / "a.py", "the README; README.md")] == [
        "README",
        "README.md",
    ]


def test_every_docs_and_readme_reference_resolves() -> None:
    files = _files()
    assert len(files) > 50  # the scan found the repository
    broken = [
        f"{f.relative_to(ROOT)}: {ref}"
        for f in files
        for ref, target in references(f, f.read_text(encoding="utf-8", errors="replace"))
        if not target.exists()
    ]
    assert broken == []
