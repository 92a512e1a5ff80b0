"""``cnmpc soak``: a long run with moving obstacles; memory and solve-time growth."""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING

from cnmpc.errors import InputError

if TYPE_CHECKING:
    from cnmpc.campaign.soak import SoakResult


def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser("soak", help="long simulated run: memory and solve time per block")
    p.add_argument("--minutes", type=float, default=30.0, help="simulated minutes [30]")
    p.add_argument("--seed", type=int, default=0, help="obstacle random-walk seed [0]")
    p.add_argument("--block", type=int, default=600, help="steps per block [600 = 1 min]")
    p.add_argument("--out", type=Path, default=Path("out/soak"), help="[out/soak]")
    return p


def run(args: argparse.Namespace) -> int:
    from cnmpc.campaign.soak import soak
    from cnmpc.ui import progress

    if not args.minutes > 0 or args.minutes != args.minutes or args.minutes == float("inf"):
        raise InputError(f"--minutes must be a finite number > 0, got {args.minutes}")
    if args.block < 1:
        raise InputError(f"--block must be an integer ≥ 1, got {args.block}")
    if args.out.exists() and not args.out.is_dir():
        raise InputError(f"--out must be a directory, got the file {str(args.out)!r}")
    total = max(round(args.minutes * 600), 1)
    args.out.mkdir(parents=True, exist_ok=True)
    done = [0]
    with progress("soak", total) as advance:

        def on_block(partial: SoakResult) -> None:
            # Saved after every block, so that a run cut short still leaves its figures.
            _write(args.out, partial)
            for _ in range(partial.steps - done[0]):
                advance()
            done[0] = partial.steps

        res = soak(args.minutes, seed=args.seed, block=args.block, on_block=on_block)
    _write(args.out, res)
    print(
        f"{res.steps} steps in {res.wall_s:.0f} s: RSS {res.rss_mb[0]:.0f}→{res.rss_mb[-1]:.0f} MB "
        f"(slope {res.rss_slope_mb_per_h:+.2f} MB/h), median step "
        f"{res.step_ms_median[0]:.1f}→{res.step_ms_median[-1]:.1f} ms "
        f"(slope {res.step_ms_slope_per_h:+.2f} ms/h); statuses {res.statuses}; "
        f"collision steps {res.collision_steps}"
    )
    print(f"wrote {args.out / 'soak.json'}")
    return 0


def _write(out: Path, res: SoakResult) -> None:
    (out / "soak.json").write_text(json.dumps(asdict(res), indent=2) + "\n")
