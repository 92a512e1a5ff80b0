"""Waiting for a point in time on a monotonic clock, more precisely than ``time.sleep``."""

from __future__ import annotations

import time
from collections.abc import Callable

SPIN = 2e-3  # [s] the last part of a wait is spent spinning: time.sleep overshoots ~0.1–1 ms


def sleep_until(
    target: float,
    clock: Callable[[], float] = time.perf_counter,
    sleep: Callable[[float], None] = time.sleep,
    spin: float = SPIN,
) -> None:
    """Wait until ``clock() ≥ target`` [s]: sleep most of the way, spin the last ``spin`` [s]
    (0: sleep only, e.g. in a thread that must not hold the GIL while it waits)."""
    while (remaining := target - clock()) > 0:
        if remaining > spin:
            sleep(remaining - spin)
