"""``cnmpc replay DIR/log.npz``: a saved run in the 3-D viewer, or as one HTML file."""

from __future__ import annotations

import argparse
from pathlib import Path

from cnmpc.errors import CnmpcError


def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser("replay", help="show a saved run (log.npz) in 3-D, live or as HTML")
    p.add_argument("log", type=Path, help="a log.npz written by `cnmpc run`")
    p.add_argument(
        "--html", type=Path, default=None, help="write a self-contained HTML file instead"
    )
    p.add_argument(
        "--scenario", default=None, help="scenario name or FILE.toml [the one stored in the log]"
    )
    p.add_argument("--speed", type=float, default=1.0, help="playback speed × real time [1]")
    p.add_argument("--host", default="127.0.0.1", help="viewer address [127.0.0.1]")
    p.add_argument("--port", type=int, default=8080, help="viewer port [8080, or the next free]")
    return p


def run(args: argparse.Namespace) -> int:
    from cnmpc.viz._deps import require_viser
    from cnmpc.viz.scene import replay_from_log
    from cnmpc.viz.source import load_run

    require_viser()
    if not args.speed > 0:
        raise CnmpcError(f"--speed must be > 0, got {args.speed}")
    scenario, log = load_run(args.log, args.scenario)
    replay = replay_from_log(scenario.problem, log, scenario.name)
    if args.html is not None:
        from cnmpc.viz.html import write_html

        out = write_html(replay, args.html, speed=args.speed)
        print(f"wrote {out} ({out.stat().st_size / 1e6:.1f} MB, {len(replay.frames)} steps)")
        return 0
    from cnmpc.viz.live import LiveViewer

    with LiveViewer(
        replay.scene, replay.dt / args.speed, host=args.host, port=args.port, follow=False
    ) as viewer:
        for frame in replay.frames:
            viewer.add(frame)
        viewer.show(0)
        viewer.play()
        print(f"replaying {args.log} at {viewer.url} (Ctrl-C to stop)")
        viewer.wait()
    return 0
