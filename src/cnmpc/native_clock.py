"""The time a control step spends inside the package's small compiled kernels.

The step's figures (``Command.compiled_time_ms``, ``Command.kernel_time_ms``, the bench's
"Python median") split its wall time into compiled code and Python. The linearisation and
the QP are timed by the backend; the kernels around them (the bounds, the clamp, the guard's
chain, the reference rows, the obstacle-row screening, the kinematics along a plan) by a
:class:`NativeClock` that their wrappers share. Each call adds ~0.2 µs of timing.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any


class NativeClock:
    """A running total of the time inside the compiled calls made through it [s]; callers
    take differences (one owner per clock: threads sharing one mix their times)."""

    __slots__ = ("total_s",)

    def __init__(self) -> None:
        self.total_s = 0.0


def timed(fn: Callable[..., Any], clock: NativeClock | None) -> Callable[..., Any]:
    """``fn`` with each call's wall time added to ``clock``; ``fn`` itself without one."""
    if clock is None:
        return fn
    now = time.perf_counter

    def call(*args: Any) -> Any:
        t0 = now()
        try:
            return fn(*args)
        finally:
            clock.total_s += now() - t0

    return call
