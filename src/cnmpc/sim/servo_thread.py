"""Sending the servo stream to a robot at the servo rate, from a thread next to the controller.

The controller's step blocks for milliseconds, longer than a servo period, so the set points
are sent by a thread of their own: every servo period it sends the next sample of the current
segment; a new command (:meth:`ServoThread.submit`) is planned at the next tick from the state
of the last sample sent, so the stream stays continuous in velocity and acceleration. When a
segment runs out without a new command (the controller is late or gone), the thread plans
towards a decelerating command (:func:`~cnmpc.control.safety.decelerate`) itself: the robot
slows down within its acceleration and jerk limits.

A Python thread keeps the period to within the interpreter's scheduling (sleep overshoot
~0.1 ms, and up to the GIL switch interval, 5 ms, while the controller holds the GIL); a real
robot's 1 kHz loop belongs in its driver's real-time thread, fed with the same segments.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable

import numpy as np

from cnmpc.control.safety import decelerate
from cnmpc.servo import ServoSegment, ServoStream
from cnmpc.sim.waiting import sleep_until


class ServoThread:
    """Streams set points to ``send`` every ``stream.period`` [s] of ``clock``.

    Args:
        stream: the jerk-limited stream (reset to rest when started).
        send: the robot's ``send(v)`` (velocity set points (n,) [rad/s or m/s]).
        clock, sleep: monotonic clock [s] and sleep function.

    Attributes:
        t: when each set point was sent, from :meth:`start`'s ``start`` [s].
        v: the set points sent (the stream as sent).
        missed_ticks: servo ticks that passed while the thread was held up (the stream goes
            on from its next sample, it does not skip samples).
        error: what stopped the thread, raised again by :meth:`stop`.
    """

    def __init__(
        self,
        stream: ServoStream,
        send: Callable[[np.ndarray], None],
        clock: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self.stream, self._send, self._clock, self._sleep = stream, send, clock, sleep
        self._lock = threading.Lock()
        self._halt = threading.Event()
        self._target: np.ndarray | None = None
        self._goal = np.zeros(stream.n)
        self._seg: ServoSegment | None = None
        self._i = 0
        self._thread: threading.Thread | None = None
        self.t: list[float] = []
        self.v: list[np.ndarray] = []
        self.missed_ticks = 0
        self.error: BaseException | None = None

    def start(self, start: float) -> None:
        """Send the first set point at ``clock() = start`` [s], then every servo period."""
        self.stream.reset()
        self._thread = threading.Thread(target=self._run, args=(start,), daemon=True)
        self._thread.start()

    def submit(self, v: np.ndarray) -> None:
        """A new command (n,) [rad/s or m/s], followed from the next servo tick."""
        with self._lock:
            self._target = np.array(v, dtype=float)

    def stop(self) -> None:
        """End the thread after its current tick; raise what stopped it, if anything."""
        self._halt.set()
        if self._thread is not None:
            self._thread.join()
        if self.error is not None:
            raise self.error

    def _run(self, start: float) -> None:
        dt, k = self.stream.period, 0
        try:
            while not self._halt.is_set():
                # Sleep only: spinning would hold the GIL that the controller's step needs.
                sleep_until(start + k * dt, self._clock, self._sleep, spin=0.0)
                v = self._next()
                self._send(v)
                self.t.append(self._clock() - start)
                self.v.append(v)
                nxt = max(k + 1, math.floor((self._clock() - start) / dt + 1e-9))
                self.missed_ticks += nxt - (k + 1)
                k = nxt
        except Exception as exc:  # handed to the loop by stop(), which raises it
            self.error = exc

    def _next(self) -> np.ndarray:
        """The next set point: of a segment planned from the last one sent when a command
        came in or the current segment ran out."""
        with self._lock:
            target, self._target = self._target, None
        seg = self._seg
        if target is not None or seg is None or self._i >= len(seg.t):
            if target is None:  # no new command in a whole sample: slow down
                target = decelerate(self._goal, self.stream.v_max, self.stream.Ts)
            self._goal = target
            if seg is not None and 0 < self._i < len(seg.t):
                self.stream.reset(seg.v[self._i - 1], seg.a[self._i - 1])
            self._seg, self._i = self.stream.segment(target), 0
        v = self._seg.v[self._i]
        self._i += 1
        return v
