"""The motion the clearance guard checks for a command: the servo stream's ramp to it over the
sample, then the hardest braking to rest the limits allow, at a few instants per sample.

All ramps are evaluated in one vectorised :class:`~cnmpc.servo.ramp.RampTimes` call; the
braking velocities and the ramps' start positions are the same left folds as a stage-by-stage
loop (``np.subtract.accumulate`` and ``np.add.accumulate`` run sequentially), so the
configurations are bit for bit those of the loop (``tests/control/test_control_guard_motion.py``).
"""

from __future__ import annotations

import numpy as np

from cnmpc.control.clearance_guard import Motion
from cnmpc.control.safety import rate_limit
from cnmpc.servo.ramp import RampTimes


def brake_times(Ts: float, instants: int, samples: int) -> np.ndarray:
    """Instants (samples + 1, instants) [s] of the command's sample and of each braking one,
    from the command's start: ``t_i + Ts·(1..instants)/instants`` with ``t_i`` the sum of i
    samples of ``Ts`` [s] (added one at a time, as the robot's clock does)."""
    within = Ts * np.arange(1, instants + 1) / instants
    starts, t_i = [0.0], Ts
    for _ in range(samples):
        starts.append(t_i)
        t_i = t_i + Ts
    out = np.empty((samples + 1, instants))
    out[0] = within
    for i in range(1, samples + 1):
        out[i] = starts[i] + within
    return out


def braking_velocities(
    v: np.ndarray, dv: np.ndarray, v_max: np.ndarray, samples: int
) -> np.ndarray:
    """``v`` then ``samples`` steps of braking at ``dv`` per step (samples + 1, n) [rad/s or
    m/s]: each step is :func:`rate_limit` of 0 from the one before."""
    if np.any(np.abs(v) > v_max):  # beyond the limits the steps saturate: as the loop does
        rows = [v]
        for _ in range(samples):
            rows.append(rate_limit(np.zeros_like(v), rows[-1], dv, v_max))
        return np.array(rows)
    # Within ±v_max, rate_limit(0, v_i) = sign(v)·max(|v_i| − dv, 0), so |v_i| is the running
    # difference |v| − dv − dv − … clipped at 0 (a clipped 0 stays 0, as the loop's).
    steps = np.empty((samples + 1, len(v)))
    steps[0] = np.abs(v)
    steps[1:] = dv
    mags = np.maximum(np.subtract.accumulate(steps, axis=0), 0.0)
    return np.sign(v) * mags + 0.0  # + 0.0: no −0.0 where a joint has stopped


def ramp_and_brake(
    q: np.ndarray,
    v_last: np.ndarray,
    ramp: RampTimes,
    dv: np.ndarray,
    v_max: np.ndarray,
    times: np.ndarray,
) -> Motion:
    """The guard's :data:`Motion` from ``q`` [rad or m] after the command ``v_last`` [rad/s or
    m/s]: the ramp to the new command over one sample, then up to ``len(times) − 1`` samples
    of braking at ``dv`` per sample [rad/s or m/s] (until at rest), each at the instants of
    its row of ``times`` (:func:`brake_times`).

    Args:
        ramp: the servo stream's ramps at the instants ``times[0]`` within a sample
            (``RampTimes.at(j_max, Ts, times[0])``, built once by the caller).
    """
    samples = times.shape[0] - 1

    def motion(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        V = braking_velocities(v, dv, v_max, samples)
        moving = np.any(V[:samples] != 0.0, axis=1)
        s = int(np.argmin(moving)) if not moving.all() else samples  # braking samples used
        v0 = np.concatenate([v_last[None], V[:s]])  # (s + 1, n): each ramp's start velocity
        disp = ramp.displacement(v0, V[: s + 1])  # (s + 1, instants, n)
        ends = np.empty((s + 1, len(q)))
        ends[0] = q
        ends[1:] = disp[:-1, -1]
        starts = np.add.accumulate(ends, axis=0)  # the position at each ramp's start
        Q = (starts[:, None, :] + disp).reshape(-1, len(q))
        return times[: s + 1].reshape(-1), Q

    return motion
