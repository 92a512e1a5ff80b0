"""Plants: what the controller drives. A simulator or a real robot implements :class:`Plant`."""

from __future__ import annotations

from typing import Protocol

import numpy as np

from cnmpc.servo import ServoSegment


class Plant(Protocol):
    """A joint-velocity-controlled robot, sampled at the controller's rate.

    Simulated plants: :class:`KinematicPlant`, :class:`~cnmpc.sim.mujoco_plant.MujocoPlant`,
    by name from :func:`cnmpc.sim.plants.make_plant`. A real robot, which cannot be reset or
    stepped, implements :class:`cnmpc.sim.realtime.RobotIO` for the fixed-rate loop instead.
    """

    def reset(self, q0: np.ndarray) -> None:
        """Start at joint positions ``q0`` [rad or m]."""
        ...

    def read(self) -> np.ndarray:
        """Measured joint positions (n,) [rad or m]."""
        ...

    def apply(self, v: np.ndarray, dt: float) -> None:
        """Hold joint velocities ``v`` [rad/s or m/s] for ``dt`` [s]."""
        ...

    def apply_stream(self, segment: ServoSegment) -> None:
        """Follow one controller sample of the servo stream (its set points ``segment.v``
        [rad/s or m/s] at the instants ``segment.t`` [s])."""
        ...


class KinematicPlant:
    """The controller's own model: ``q(k+1) = q(k) + Ts·v(k)`` (8), exact integration of
    ``q̇ = v`` with ``v`` held over the sample; or of the servo stream (``q += dq`` of the
    segment, its exact integral)."""

    def __init__(self) -> None:
        self._q = np.zeros(0)

    def reset(self, q0: np.ndarray) -> None:
        self._q = np.array(q0, dtype=float)

    def read(self) -> np.ndarray:
        return self._q.copy()

    def apply(self, v: np.ndarray, dt: float) -> None:
        self._q = self._q + dt * np.asarray(v, dtype=float)

    def apply_stream(self, segment: ServoSegment) -> None:
        self._q = self._q + np.asarray(segment.dq[-1], dtype=float)
