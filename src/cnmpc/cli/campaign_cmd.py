"""``cnmpc campaign``: random scenes in parallel, a table and ``summary.json``."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from cnmpc.errors import InputError


def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "campaign", help="run random scenes (fixed/mobile, pose/trajectory/path, obstacles)"
    )
    p.add_argument("--n", type=int, default=500, help="number of scenes [500]")
    p.add_argument("--seed", type=int, default=0, help="campaign seed [0]")
    p.add_argument("--jobs", type=int, default=1, help="worker processes [1]")
    p.add_argument("--start", type=int, default=0, help="index of the first scene [0]")
    p.add_argument(
        "--family",
        default="lwr4",
        metavar="NAME",
        help="scenes: 'lwr4' (fixed and mobile LWR IV, obstacle points) or 'panda' (the Panda "
        "with self-collision, a box or a wall, targets near its body) [lwr4]",
    )
    p.add_argument(
        "--ray",
        metavar="ADDRESS",
        default=None,
        help="run on the Ray cluster at ADDRESS ('local': a local Ray instance)",
    )
    p.add_argument(
        "--max-minutes",
        type=float,
        default=None,
        help="start no new scene after this many minutes (local runs); the summary counts "
        "the scenes run",
    )
    p.add_argument("--out", type=Path, default=Path("out/campaign"), help="[out/campaign]")
    return p


def run(args: argparse.Namespace) -> int:
    from cnmpc.campaign.runner import run_local, run_ray
    from cnmpc.campaign.scenes import check_family
    from cnmpc.campaign.summary import print_table, summarize, write_outputs
    from cnmpc.ui import progress

    if args.n < 1:
        raise InputError(f"--n must be an integer ≥ 1, got {args.n}")
    if args.jobs < 1:
        raise InputError(f"--jobs must be an integer ≥ 1, got {args.jobs}")
    if args.start < 0:
        raise InputError(f"--start must be an integer ≥ 0, got {args.start}")
    if args.out.exists() and not args.out.is_dir():
        raise InputError(f"--out must be a directory, got the file {str(args.out)!r}")
    if args.max_minutes is not None and not 0 < args.max_minutes < float("inf"):
        raise InputError(f"--max-minutes must be a finite number > 0, got {args.max_minutes}")
    family = check_family(args.family)
    deadline = None if args.max_minutes is None else time.monotonic() + 60 * args.max_minutes
    indices = range(args.start, args.start + args.n)
    t0 = time.perf_counter()
    results = []
    source = (
        run_ray(args.seed, indices, args.ray, family)
        if args.ray
        else run_local(args.seed, indices, args.jobs, deadline, family)
    )
    with progress(f"campaign seed {args.seed} ({family})", args.n) as advance:
        for r in source:
            results.append(r)
            advance()
    summary = summarize(
        results,
        seed=args.seed,
        jobs=args.jobs,
        wall_s=time.perf_counter() - t0,
        runner=f"ray {args.ray}" if args.ray else "processes",
        family=family,
    )
    write_outputs(args.out, results, summary)
    print_table(summary)
    print(f"wrote {args.out / 'summary.json'} and {args.out / 'scenes.csv'}")
    return 0
