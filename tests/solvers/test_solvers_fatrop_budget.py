"""fatrop's time budget as iteration caps (cnmpc.solvers.fatrop_budget): the pure rules.
The backend's use of them is tested in test_solvers_fatrop.py."""

from __future__ import annotations

import math

import pytest

from cnmpc.solvers.fatrop_budget import (
    CAP_FRACTIONS,
    DECAY,
    ITERATION_TIME_MARGIN,
    bank_caps,
    capped_max_iter,
    choose_cap,
    iteration_cap,
    updated_iteration_time,
)


def test_iteration_cap_from_the_time_per_iteration() -> None:
    # 90 ms at 10 ms per iteration, with the margin: floor(9 / 1.5) = 6.
    assert ITERATION_TIME_MARGIN == 1.5
    assert iteration_cap(0.09, 0.01, 200) == 6
    assert iteration_cap(0.09, 0.01, 4) == 5  # fatrop takes max_iter + 1 at most
    assert iteration_cap(1e-6, 0.01, 200) == 0
    assert iteration_cap(0.09, 0.0, 200) == 201  # no time measured
    # fatrop's max_iter for them: it counts from 0, and 0 returns the guess.
    assert [capped_max_iter(c) for c in (7, 1, 0)] == [6, 0, 0]


def test_bank_caps_are_fractions_of_the_cap_largest_first() -> None:
    assert CAP_FRACTIONS == (1.0, 0.6, 0.35)
    assert bank_caps(20) == (20, 12, 7)  # 0.35 · 20 = 7
    assert bank_caps(7) == (7, 5, 3)  # rounded up: 4.2 → 5, 2.45 → 3
    assert bank_caps(2) == (2, 1)  # duplicates merged
    assert bank_caps(1) == (1,)
    assert bank_caps(0) == (0,)  # not one iteration fits: the guess only


@pytest.mark.parametrize("cap", [1, 2, 3, 7, 20, 201])
def test_bank_caps_start_at_the_cap_and_fall(cap: int) -> None:
    caps = bank_caps(cap)
    assert caps[0] == cap and min(caps) >= 1
    assert list(caps) == sorted(set(caps), reverse=True)


def test_choose_cap_takes_the_largest_that_fits() -> None:
    caps = (20, 12, 7)
    # 120 ms at 4 ms per iteration with the margin: floor(120 / 6) = 20 fit.
    assert choose_cap(caps, 0.12, 0.004) == 0
    # At 8 ms: floor(120 / 12) = 10 fit, so 7 (not 12).
    assert choose_cap(caps, 0.12, 0.008) == 2
    # At 6 ms: floor(120 / 9) = 13 fit: 12.
    assert choose_cap(caps, 0.12, 0.006) == 1
    # Nothing fits: the smallest, the least overrun.
    assert choose_cap(caps, 0.12, 1.0) == 2
    # No time measured yet: the largest.
    assert choose_cap(caps, 0.12, 0.0) == 0


def test_the_estimate_rises_at_once_and_falls_slowly() -> None:
    assert updated_iteration_time(0.004, 0.010) == 0.010
    assert updated_iteration_time(0.010, 0.004) == pytest.approx(0.010 - DECAY * 0.006)
    # Quick solves in a row bring it down geometrically, never below them.
    est = 0.010
    for _ in range(5):
        est = updated_iteration_time(est, 0.004)
    assert est == pytest.approx(0.004 + 0.006 * (1 - DECAY) ** 5) and est > 0.004
    # A solve with no iteration, or a bad time, leaves it.
    for bad in (0.0, -1.0, math.nan, math.inf):
        assert updated_iteration_time(0.01, bad) == 0.01
