"""The live viewer: a viser server on localhost that shows a run as it happens, or a replay.

The panel has a time slider over the frames received so far, a play/pause button that replays
them in real time, and a "follow" switch that jumps to each new frame (on during a live run).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import numpy as np

from cnmpc._validate import positive
from cnmpc.control import Command
from cnmpc.ocp.obstacles import Obstacles
from cnmpc.ocp.problem import Problem
from cnmpc.scenarios.scenario import Scenario
from cnmpc.viz._deps import start_server, stop_server
from cnmpc.viz.scene import Frame, Scene, build_scene, frame_at
from cnmpc.viz.viser_draw import ViserScene

#: The viewer listens on loopback unless told otherwise: it has no authentication.
DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8080


class LiveViewer:
    """A viser server showing ``scene``, moved to the frames given to :meth:`add`.

    Args:
        scene: what to draw.
        dt: time between frames [s] (playback speed and slider step).
        host: address to listen on (loopback by default).
        port: TCP port; None picks a free one. viser moves to the next free port if taken.
        follow: show each new frame as it arrives (a live run) rather than staying put.
        quiet: hide viser's banner.
    """

    def __init__(
        self,
        scene: Scene,
        dt: float,
        *,
        host: str = DEFAULT_HOST,
        port: int | None = DEFAULT_PORT,
        follow: bool = True,
        quiet: bool = False,
    ) -> None:
        self.dt = positive("dt", dt)
        self.host = host
        self._quiet = quiet
        self._server = start_server(host, port, quiet)
        self._lock = threading.RLock()
        self._frames: list[Frame] = []
        self._current = -1
        self._playing = threading.Event()
        self._stop = threading.Event()
        self._view = ViserScene(self._server, scene)
        self._gui(scene.title, follow)
        self._player = threading.Thread(target=self._play_loop, name="cnmpc-viewer", daemon=True)
        self._player.start()

    # -- public ---------------------------------------------------------------------------------
    @property
    def port(self) -> int:
        """The TCP port the server listens on."""
        return int(self._server.get_port())

    @property
    def url(self) -> str:
        """The viewer's address, to open in a browser."""
        return f"http://{self.host}:{self.port}"

    @property
    def current(self) -> int:
        """Index of the frame shown, −1 before the first."""
        return self._current

    def add(self, frame: Frame) -> None:
        """Append a frame; show it if following (and not playing back)."""
        with self._lock:
            self._frames.append(frame)
            if len(self._frames) == 1:
                self._view.look_at(self._frames)
            t0 = self._frames[0].t
            self._slider.max = max(frame.t, t0 + self.dt)
            if self._follow.value and not self._playing.is_set():
                self.show(len(self._frames) - 1)

    def show(self, index: int) -> None:
        """Show frame ``index`` and move the slider there."""
        with self._lock:
            if not self._frames:
                return
            index = int(np.clip(index, 0, len(self._frames) - 1))
            self._view.show(self._frames[index])
            self._current = index
            self._slider.value = self._frames[index].t

    def play(self) -> None:
        """Replay the frames from the one shown, in real time (from the start at the end)."""
        with self._lock:
            if self._current >= len(self._frames) - 1:
                self.show(0)
            self._playing.set()
            self._play_button.label = "Pause"

    def pause(self) -> None:
        """Stop the playback at the frame shown."""
        self._playing.clear()
        self._play_button.label = "Play"

    def wait(self) -> None:
        """Block until :meth:`close` is called (from another thread) or Ctrl-C."""
        self._stop.wait()

    def close(self) -> None:
        """Stop the playback thread and the server."""
        self._stop.set()
        self._playing.set()  # wake the player so that it sees the stop
        self._player.join(timeout=2.0)
        stop_server(self._server, self._quiet)

    def __enter__(self) -> LiveViewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- internals ------------------------------------------------------------------------------
    def _gui(self, title: str, follow: bool) -> None:
        gui = self._server.gui
        gui.configure_theme(titlebar_content=None, control_layout="floating")
        gui.add_markdown(f"**{title}**")
        self._slider = gui.add_slider(
            "time [s]", min=0.0, max=self.dt, step=self.dt, initial_value=0.0
        )
        self._play_button = gui.add_button("Play", icon=None)
        self._follow = gui.add_checkbox("follow the run", initial_value=follow)
        self._spheres = gui.add_checkbox("collision spheres", initial_value=False)
        self._spheres.on_update(lambda _: self._view.show_collision_spheres(self._spheres.value))
        self._slider.on_update(self._on_slider)
        self._play_button.on_click(
            lambda _: self.pause() if self._playing.is_set() else self.play()
        )

    def _on_slider(self, event: Any) -> None:
        """A client moved the slider: show the nearest frame (programmatic moves are ignored)."""
        if getattr(event, "client", None) is None:
            return
        with self._lock:
            if not self._frames:
                return
            ts = np.array([f.t for f in self._frames])
            self.pause()
            self.show(int(np.argmin(np.abs(ts - self._slider.value))))

    def _play_loop(self) -> None:
        while not self._stop.is_set():
            self._playing.wait()
            if self._stop.is_set():
                return
            with self._lock:
                if self._current >= len(self._frames) - 1:
                    self.pause()
                    continue
                self.show(self._current + 1)
            self._stop.wait(self.dt)


def follow_run(
    viewer: LiveViewer,
    problem: Problem,
    obstacles: Callable[[float], Obstacles] | None = None,
    t0: float = 0.0,
) -> Callable[[int, Command], None]:
    """An ``on_step`` callback for :func:`cnmpc.sim.simulate` that sends each step to
    ``viewer``. The measured joints are the plan's first state ``q_pred[0]`` (pinned to the
    measurement); obstacles are read again from ``obstacles(t)`` [m]."""
    robot, points = problem.robot, problem.test_points

    def on_step(k: int, cmd: Command) -> None:
        t = t0 + k * problem.Ts
        obs = (obstacles(t) if obstacles is not None else Obstacles.coerce(None)).points
        viewer.add(frame_at(robot, points, t, cmd.q_pred[0], cmd.q_pred, obs))

    return on_step


def view_scenario(
    scenario: Scenario, host: str = DEFAULT_HOST, port: int | None = DEFAULT_PORT
) -> tuple[LiveViewer, Callable[[int, Command], None]]:
    """A live viewer of ``scenario``'s run and the ``on_step`` callback that feeds it."""
    pb = scenario.problem
    scene = build_scene(pb, scenario.name, scenario.q0, scenario.duration)
    viewer = LiveViewer(scene, pb.Ts, host=host, port=port, follow=True)
    return viewer, follow_run(viewer, pb, scenario.obstacles)
