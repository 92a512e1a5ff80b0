"""The servo stream: limits on every sample, targets reached in time, exact displacement."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import ruckig
from hypothesis import given, settings
from hypothesis import strategies as st

from cnmpc.errors import InputError, ServoError
from cnmpc.servo import ServoStream, max_velocity_change
from cnmpc.servo.ramp import ramp_displacement

REL = 1e-9  # relative tolerance on the limits (rounding in ruckig and in the differences:
# at 1 kHz ~eps·v/dt² ≈ 2e-9 rad/s³ on the jerk, so j_max ≥ 10 keeps it below REL·j_max)


@st.composite
def streams(draw: st.DrawFn) -> tuple[ServoStream, np.ndarray, list[np.ndarray]]:
    """A stream with random limits, a start velocity (some joints at full speed) and targets
    (some at full speed, some within one sample's reach)."""
    n = draw(st.integers(1, 6))
    floats = st.floats
    arr = lambda lo, hi: np.array(draw(st.lists(floats(lo, hi), min_size=n, max_size=n)))  # noqa: E731
    v_max, a_max, j_max = arr(0.01, 10.0), arr(0.05, 1000.0), arr(10.0, 1e6)
    Ts = draw(st.sampled_from([0.002, 0.004, 0.01, 0.02, 0.1, 0.5]))
    rate = draw(st.sampled_from([500.0, 1000.0]))
    stream = ServoStream(v_max, a_max, j_max, Ts, rate)
    full = np.array(draw(st.lists(st.sampled_from([-1.0, 0.0, 1.0]), min_size=n, max_size=n)))
    v0 = np.where(full != 0, full, arr(-1.0, 1.0)) * v_max
    reach = max_velocity_change(a_max, j_max, Ts)
    targets = []
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["any", "full", "near"]))
        u = arr(-1.0, 1.0)
        if kind == "any":
            targets.append(u * v_max)
        elif kind == "full":
            targets.append(np.sign(u + 1e-3) * v_max)
        else:  # within one sample's reach of where the stream was sent last
            last = targets[-1] if targets else v0
            targets.append(np.clip(last + u * reach, -v_max, v_max))
    return stream, v0, targets


@settings(max_examples=150, deadline=None)
@given(case=streams())
def test_every_sample_is_within_the_limits_and_reachable_targets_are_reached(
    case: tuple[ServoStream, np.ndarray, list[np.ndarray]],
) -> None:
    stream, v0, targets = case
    stream.reset(v0)
    dt = stream.period
    vs = [v0, v0]  # at rest acceleration before the start
    for target in targets:
        a_start = stream.acceleration
        v_start = stream.velocity
        seg = stream.segment(target)
        assert np.all(np.isfinite(seg.v)) and np.all(np.isfinite(seg.a))
        assert np.all(np.isfinite(seg.dq))
        np.testing.assert_allclose(np.diff(np.r_[0.0, seg.t]), dt, rtol=1e-9)
        # Joints that start at rest acceleration within one sample's reach get there.
        reach = max_velocity_change(stream.a_max, stream.j_max, stream.Ts)
        done = (a_start == 0.0) & (np.abs(target - v_start) <= reach * (1 - 1e-9))
        np.testing.assert_allclose(seg.v[-1, done], target[done], rtol=1e-9, atol=1e-12)
        assert np.all(np.abs(seg.a[-1, done]) <= REL * stream.a_max[done])
        np.testing.assert_array_equal(stream.velocity, seg.v[-1])
        vs.extend(seg.v)
    v = np.array(vs)
    assert np.all(np.abs(v) <= stream.v_max * (1 + REL))
    # Finite differences over the servo period, across segment boundaries too.
    acc = np.diff(v, axis=0) / dt
    jerk = np.diff(acc, axis=0) / dt
    assert np.all(np.abs(acc) <= stream.a_max * (1 + REL))
    assert np.all(np.abs(jerk) <= stream.j_max * (1 + REL))


def _dense(v0: np.ndarray, target: np.ndarray, s: ServoStream) -> ruckig.Trajectory:
    """An independent ruckig plan of the same ramp: the symmetric one-sample profile, whose
    peak acceleration solves |Δv| = A·(Ts − A/j)."""
    mag = np.abs(target - v0)
    peak = 0.5 * (s.j_max * s.Ts - np.sqrt((s.j_max * s.Ts) ** 2 - 4 * s.j_max * mag))
    inp = ruckig.InputParameter(s.n)
    inp.control_interface = ruckig.ControlInterface.Velocity
    inp.synchronization = ruckig.Synchronization.No
    inp.current_position, inp.current_velocity = [0.0] * s.n, v0.tolist()
    inp.current_acceleration = [0.0] * s.n
    inp.target_velocity, inp.target_acceleration = target.tolist(), [0.0] * s.n
    inp.max_velocity, inp.max_acceleration = s.v_max.tolist(), peak.tolist()
    inp.max_jerk = s.j_max.tolist()
    traj = ruckig.Trajectory(s.n)
    assert ruckig.Ruckig(s.n).calculate(inp, traj) in (
        ruckig.Result.Working,
        ruckig.Result.Finished,
    )
    return traj


def test_displacement_is_the_integral_of_the_velocity() -> None:
    v_max, a_max, j_max = np.array([1.0, 2.0, 0.5]), np.array([10.0, 3.0, 20.0]), np.full(3, 500.0)
    s = ServoStream(v_max, a_max, j_max, Ts=0.1)
    v0 = np.array([0.2, -1.5, 0.0])
    target = v0 + np.array([-0.9, 0.8, 0.4]) * max_velocity_change(a_max, j_max, 0.1)
    s.reset(v0)
    seg = s.segment(target)
    traj = _dense(v0, target, s)
    # Simpson's rule on a dense sampling of ruckig's velocity (an independent integral).
    h = 1e-5
    tt = np.arange(0, round(s.Ts / h) + 1) * h
    vel = np.array([traj.at_time(float(t))[1] for t in tt])
    simpson = np.zeros_like(vel)
    simpson[2::2] = np.cumsum(h / 3 * (vel[:-2:2] + 4 * vel[1:-1:2] + vel[2::2]), axis=0)
    idx = np.round(seg.t / h).astype(int)
    even = idx % 2 == 0
    np.testing.assert_allclose(seg.dq[even], simpson[idx[even]], atol=1e-9)
    pos = np.array([traj.at_time(float(t))[0] for t in seg.t])
    np.testing.assert_allclose(seg.dq, pos, atol=1e-12)
    # The trapezoid of the servo samples errs by dt³·j/12 per period (v is quadratic).
    trap = np.cumsum(0.5 * s.period * (np.vstack([v0, seg.v[:-1]]) + seg.v), axis=0)
    np.testing.assert_allclose(seg.dq, trap, atol=s.Ts * s.period**2 * j_max.max() / 12)


def test_a_ramp_longer_than_a_sample_carries_over() -> None:
    s = ServoStream(np.ones(1), np.ones(1), np.full(1, 100.0), Ts=0.1)
    seg = s.segment(np.ones(1))  # 0 → 1 rad/s at 1 rad/s² takes 1.01 s
    assert 0.05 < seg.v[-1, 0] < 0.1 and seg.a[-1, 0] == pytest.approx(1.0)
    later = [s.segment(np.ones(1)).v[-1, 0] for _ in range(10)]
    assert later[-1] == pytest.approx(1.0) and np.all(np.diff(later) >= 0)


def test_preview_leaves_the_stream_where_it_was() -> None:
    s = ServoStream(np.ones(2), np.full(2, 10.0), np.full(2, 5000.0), Ts=0.01)
    s.segment(np.array([0.5, -0.5]))
    v, a = s.velocity, s.acceleration
    first = s.preview(np.array([1.0, 1.0]))
    np.testing.assert_array_equal(s.velocity, v)
    np.testing.assert_array_equal(s.acceleration, a)
    again = s.segment(np.array([1.0, 1.0]))
    for x, y in zip(first, again, strict=True):
        np.testing.assert_array_equal(x, y)
    # Targets beyond the velocity limits are clipped to them.
    seg = s.segment(np.array([50.0, -50.0]))
    assert np.all(np.abs(seg.v) <= 1.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"rate": 0.0}, "servo rate must be"),
        ({"Ts": 0.0105}, "whole number"),
        ({"Ts": 0.0004}, "whole number"),
        ({"a_max": [10.0, 0.0]}, "a_max must be > 0"),
        ({"j_max": [np.inf, 1.0]}, "j_max must be finite"),
        ({"v_max": [1.0, np.nan]}, "v_max must be finite"),
        ({"a_max": [1.0, 2.0, 3.0]}, "a_max must have shape"),
    ],
)
def test_bad_settings_are_named(kwargs: dict, match: str) -> None:
    args = {"v_max": [1.0, 1.0], "a_max": [10.0, 10.0], "j_max": [5e3, 5e3], "Ts": 0.01}
    with pytest.raises(InputError, match=match):
        ServoStream(**{**args, **kwargs})


def test_bad_targets_and_start_states_are_named() -> None:
    s = ServoStream(np.ones(2), np.full(2, 10.0), np.full(2, 5000.0), Ts=0.01)
    with pytest.raises(InputError, match="v_target must be finite"):
        s.segment([np.nan, 0.0])
    with pytest.raises(InputError, match="v_target must have shape"):
        s.preview([0.0, 0.0, 0.0])
    with pytest.raises(InputError, match="v0 must be within"):
        s.reset([2.0, 0.0])
    with pytest.raises(InputError, match="a0 must be within"):
        s.reset(None, [0.0, -11.0])


def test_a_failed_plan_is_a_servo_error_not_nan(monkeypatch: pytest.MonkeyPatch) -> None:
    s = ServoStream(np.ones(2), np.full(2, 10.0), np.full(2, 5000.0), Ts=0.01)

    class Failing:
        def calculate(self, inp: object, traj: object) -> ruckig.Result:
            return ruckig.Result.ErrorExecutionTimeCalculation

    monkeypatch.setattr(s, "_ruckig", Failing())
    with pytest.raises(ServoError, match="ruckig could not plan"):
        s.segment(np.ones(2))
    np.testing.assert_array_equal(s.velocity, 0.0)  # the stream did not move


@settings(max_examples=60, deadline=None)
@given(case=streams())
def test_a_reachable_change_is_the_closed_form_ramp_over_exactly_one_sample(
    case: tuple[ServoStream, np.ndarray, list[np.ndarray]],
) -> None:
    """From rest acceleration, a change within one sample's reach takes exactly Ts and covers
    Ts·(v0 + v1)/2 (the OCP's model); every servo instant matches ramp_displacement."""
    stream, v0, targets = case
    stream.reset(v0)
    reach = max_velocity_change(stream.a_max, stream.j_max, stream.Ts)
    target = np.clip(v0 + np.clip(targets[0] - v0, -reach, reach), -stream.v_max, stream.v_max)
    seg = stream.segment(target)
    scale = np.maximum(np.abs(v0) + np.abs(target), 1.0) * stream.Ts
    np.testing.assert_allclose(seg.dq[-1], stream.Ts * (v0 + target) / 2, atol=1e-9 * scale.max())
    closed = ramp_displacement(v0, target, stream.j_max, stream.Ts, seg.t)
    np.testing.assert_allclose(seg.dq, closed, atol=1e-9 * scale.max())
    np.testing.assert_allclose(seg.v[-1], target, rtol=1e-9, atol=1e-12)


def test_docs_example_runs() -> None:
    doc = Path(__file__).resolve().parents[2] / "docs" / "servo-stream.md"
    code = re.search(r"```python\n(.*?)```", doc.read_text(), re.S)
    assert code is not None
    scope: dict = {}
    exec(compile(code.group(1), str(doc), "exec"), scope)
    np.testing.assert_allclose(scope["seg"].v[-1], 0.5)
