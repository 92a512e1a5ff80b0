"""How much a joint velocity can change within one controller sample.

A jerk-limited ramp that starts and ends at zero acceleration changes the velocity by ``Δv``
in ``Δv/a + a/j`` when ``Δv ≥ a²/j`` (jerk up, hold ``a``, jerk down), and in ``2·sqrt(Δv/j)``
otherwise (a triangle in acceleration). Requiring that time to be at most ``Ts`` gives the
largest change per sample that the servo stream can always follow.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def max_velocity_change(a_max: np.ndarray, j_max: np.ndarray, Ts: float) -> np.ndarray:
    """The largest ``|v_k − v_{k−1}|`` per joint that a ramp from rest acceleration to rest
    acceleration completes within one sample.

    Args:
        a_max: acceleration limits [rad/s² or m/s²], shape (n,).
        j_max: jerk limits [rad/s³ or m/s³], shape (n,).
        Ts: sample time [s].

    Returns:
        ``a·(Ts − a/j)`` where ``Ts ≥ 2a/j``, else ``j·Ts²/4`` [rad/s or m/s], shape (n,).
    """
    a = np.asarray(a_max, dtype=float)
    j = np.asarray(j_max, dtype=float)
    return np.where(Ts >= 2.0 * a / j, a * (Ts - a / j), 0.25 * j * Ts**2)


def ramp_displacement(
    v0: np.ndarray, v1: np.ndarray, j_max: np.ndarray, Ts: float, t: np.ndarray
) -> np.ndarray:
    """Displacement at times ``t`` of the servo stream's ramp from ``v0`` to ``v1``.

    The stream (:class:`~cnmpc.servo.stream.ServoStream`) takes exactly one sample ``Ts`` for
    every change within :func:`max_velocity_change`: jerk ``±j`` to the peak acceleration
    ``A``, ``A`` held, jerk back to zero, with ``A`` the smaller root of
    ``|Δv| = A·(Ts − A/j)`` (so ``A ≤ a_max``). The profile is point-symmetric about ``Ts/2``,
    so the sample covers ``Ts·(v0 + v1)/2``, the OCP's model. After ``Ts`` it holds ``v1``.

    Args:
        v0, v1: start and target velocities (n,) [rad/s or m/s], ``|v1 − v0|`` within
            ``j·Ts²/4`` (larger changes are treated as that); or (S, n) for S ramps at once.
        j_max: jerk limits (n,) [rad/s³ or m/s³].
        Ts: sample time [s].
        t: times from the ramp's start (m,) [s], ≥ 0.

    Returns:
        the displacements (m, n) [rad or m]; (S, m, n) for S ramps.
    """
    return RampTimes.at(j_max, Ts, t).displacement(v0, v1)


@dataclass(frozen=True, eq=False)
class RampTimes:
    """What :func:`ramp_displacement` needs of ``j_max``, ``Ts`` and ``t`` alone, computed once
    for a caller that evaluates many ramps at the same instants (the clearance guard, every
    step). Build it with :meth:`at`."""

    j: np.ndarray  # (n,) [rad/s³ or m/s³]
    Ts: float  # [s]
    t: np.ndarray  # (m, 1) [s]
    cap: np.ndarray  # j·Ts²/4, the largest change (n,)
    j_Ts: np.ndarray  # j·Ts
    j_Ts2: np.ndarray  # (j·Ts)²
    four_j: np.ndarray  # 4·j
    t3: np.ndarray  # t³
    r: np.ndarray  # Ts − t
    r3: np.ndarray  # (Ts − t)³
    after: np.ndarray  # t − Ts
    held: np.ndarray  # t ≥ Ts: the ramp is over

    @classmethod
    def at(cls, j_max: np.ndarray, Ts: float, t: np.ndarray) -> RampTimes:
        j = np.asarray(j_max, dtype=float)
        t = np.asarray(t, dtype=float)[:, None]
        r = Ts - t
        return cls(
            j=j,
            Ts=Ts,
            t=t,
            cap=0.25 * j * Ts**2,
            j_Ts=j * Ts,
            j_Ts2=(j * Ts) ** 2,
            four_j=4.0 * j,
            t3=t**3,
            r=r,
            r3=r**3,
            after=t - Ts,
            held=t >= Ts,
        )

    def displacement(self, v0: np.ndarray, v1: np.ndarray) -> np.ndarray:
        """:func:`ramp_displacement` from ``v0`` to ``v1`` ((n,) or (S, n)) at these times."""
        v0, v1 = np.asarray(v0, dtype=float), np.asarray(v1, dtype=float)
        j, Ts, t = self.j, self.Ts, self.t
        if v0.ndim == 2 or v1.ndim == 2:  # S ramps: (S, 1, n) against t (m, 1)
            v0, v1 = v0[..., None, :], v1[..., None, :]
        dv = v1 - v0
        s = np.sign(dv)
        mag = np.minimum(np.abs(dv), self.cap)
        A = 0.5 * (self.j_Ts - np.sqrt(np.maximum(self.j_Ts2 - self.four_j * mag, 0.0)))
        t1 = A / j
        x_T = Ts * (v0 + v1) / 2
        sj = s * j
        # Phase 1 (jerk s·j), phase 2 (acceleration s·A), phase 3 (jerk −s·j, from the end), hold.
        p1 = v0 * t + sj * self.t3 / 6
        x1 = v0 * t1 + sj * t1**3 / 6
        tau = t - t1
        p2 = x1 + (v0 + sj * t1**2 / 2) * tau + s * A * tau**2 / 2
        p3 = x_T - (v1 * self.r - sj * self.r3 / 6)
        hold = x_T + v1 * self.after
        return np.where(self.held, hold, np.where(t >= Ts - t1, p3, np.where(t >= t1, p2, p1)))
