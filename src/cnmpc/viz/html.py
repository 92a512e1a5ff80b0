"""A replay as one self-contained HTML file that plays offline from ``file://``.

The file is viser's single-file client (three.js and the player bundled, no network fetch)
with the run's scene messages embedded: the same nodes as the live viewer, moved once per
control step, with viser's play/pause button and time slider.
"""

from __future__ import annotations

from pathlib import Path

from cnmpc._validate import positive
from cnmpc.viz._deps import start_server, stop_server
from cnmpc.viz.scene import Replay
from cnmpc.viz.viser_draw import ViserScene


def replay_html(replay: Replay, speed: float = 1.0) -> str:
    """The HTML document of ``replay``, played at ``speed`` × real time."""
    speed = positive("speed", speed)
    # The scene API needs a server; it listens on loopback only while the recording is made.
    server = start_server("127.0.0.1", None, quiet=True)
    try:
        recording = server.get_scene_serializer()
        view = ViserScene(server, replay.scene)
        view.look_at(list(replay.frames))
        for frame in replay.frames:
            view.show(frame)
            recording.insert_sleep(replay.dt / speed)
        return recording.as_html()
    finally:
        stop_server(server, quiet=True)


def write_html(replay: Replay, out: str | Path, speed: float = 1.0) -> Path:
    """Write :func:`replay_html` to ``out`` (parent folders are created); returns the path."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(replay_html(replay, speed), encoding="utf-8")
    return out
