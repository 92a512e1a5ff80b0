"""``RobotModel.check_q``: its fast path for a float vector and the general one answer alike."""

from __future__ import annotations

import numpy as np
import pytest

from cnmpc import robots
from cnmpc.errors import InputError


@pytest.mark.parametrize(
    "q",
    [
        np.linspace(-1.0, 1.0, 7),  # the usual input: float64, shape (7,)
        pytest.param(  # finite, but q·q overflows (NumPy warns): the general check accepts it
            np.full(7, 1e200), marks=pytest.mark.filterwarnings("ignore:overflow encountered")
        ),
        list(np.linspace(-1.0, 1.0, 7)),
        np.arange(7),  # integers
        np.linspace(-1.0, 1.0, 14)[::2],  # a strided view
    ],
)
def test_a_finite_q_comes_back_as_a_float_copy(q) -> None:
    robot = robots.lwr4()
    got = robot.check_q(q)
    assert got.dtype == np.float64 and got.shape == (7,)
    np.testing.assert_array_equal(got, np.asarray(q, dtype=float))
    assert not np.shares_memory(got, np.asarray(q))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_q_not_finite_is_named(bad: float) -> None:
    q = np.zeros(7)
    q[3] = bad
    with pytest.raises(InputError, match="q must be finite"):
        robots.lwr4().check_q(q)


def test_a_q_of_another_length_is_named() -> None:
    with pytest.raises(InputError, match=r"q must have shape \(7,\)"):
        robots.lwr4().check_q(np.zeros(6))
