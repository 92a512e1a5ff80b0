"""``cnmpc init NAME FILE``: copy a built-in scenario file as a start for one's own."""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

from cnmpc.errors import CnmpcError


def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser("init", help="copy a built-in scenario file to FILE, to edit and run")
    p.add_argument("name", help="a built-in scenario (see `cnmpc scenarios`)")
    p.add_argument("file", type=Path, help="the new scenario file, e.g. my-scene.toml")
    p.add_argument("--force", action="store_true", help="overwrite FILE if it exists")
    return p


def run(args: argparse.Namespace) -> int:
    from cnmpc.scenarios.files import builtin_path

    src = builtin_path(args.name)
    dst: Path = args.file
    if dst.suffix != ".toml":
        raise CnmpcError(f"FILE must end in .toml (as `cnmpc run` expects), got {str(dst)!r}")
    if dst.exists() and not args.force:
        raise CnmpcError(f"{str(dst)!r} exists; use --force to overwrite it")
    if not dst.parent.is_dir():
        raise CnmpcError(f"folder {str(dst.parent)!r} does not exist")
    shutil.copyfile(src, dst)  # byte for byte, comments included
    print(f"wrote {dst} (from built-in {args.name!r}); run it with: cnmpc run {dst}")
    return 0
