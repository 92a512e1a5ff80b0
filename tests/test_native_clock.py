"""Tests of cnmpc.native_clock: the compiled kernels' time, added up per owner."""

from __future__ import annotations

import time

import pytest

from cnmpc.native_clock import NativeClock, timed


def test_without_a_clock_the_function_is_itself() -> None:
    def fn(x: int) -> int:
        return x + 1

    assert timed(fn, None) is fn


def test_each_call_adds_its_wall_time() -> None:
    clock = NativeClock()

    def slow(x: float) -> float:
        time.sleep(0.02)
        return 2 * x

    f = timed(slow, clock)
    t0 = time.perf_counter()
    assert f(1.5) == 3.0 and f(2.0) == 4.0
    wall = time.perf_counter() - t0
    assert 0.04 <= clock.total_s <= wall


def test_a_call_that_raises_still_counts() -> None:
    clock = NativeClock()

    def fails() -> None:
        time.sleep(0.01)
        raise ArithmeticError("boom")

    with pytest.raises(ArithmeticError, match="boom"):
        timed(fails, clock)()
    assert clock.total_s >= 0.01
