"""A Cartesian trajectory ``y_t(t)`` (paper eq. 5): time-stamped poses or a callable."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from cnmpc import limits
from cnmpc._validate import as_array, in_range
from cnmpc.errors import InputError
from cnmpc.tasks.pose import Pose, check_poses
from cnmpc.tasks.spline import PoseSpline

#: From this many times :meth:`Trajectory.reference_poses` evaluates the spline once for all
#: (~70 µs) rather than once per time (~12 µs each).
VECTORISE_FROM = 6


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Desired pose as a function of time. Before the first and after the last time stamp the
    end poses are held.

    Build it with :meth:`from_poses` (C² interpolation) or :meth:`from_callable`.
    """

    fn: Callable[[float], Pose]
    t_start: float
    t_end: float
    #: The interpolation of time-stamped poses (:meth:`from_poses`), for
    #: :meth:`reference_poses`; ``None`` for a callable.
    spline: PoseSpline | None = field(default=None, repr=False)

    @classmethod
    def from_poses(cls, times: Sequence[float], poses: Sequence[Pose]) -> Trajectory:
        """Interpolate poses at strictly increasing ``times`` [s]: C² in position, smooth in
        rotation (see :mod:`cnmpc.tasks.spline`)."""
        t = as_array("trajectory times", times, (None,), limits.TIME)
        poses = check_poses("trajectory poses", poses)
        if len(poses) != len(t):
            raise InputError(
                f"trajectory needs one pose per time stamp: {len(t)} times, {len(poses)} poses"
            )
        spline = PoseSpline.fit(t, np.array([p.p for p in poses]), np.array([p.R for p in poses]))
        return cls(lambda s: Pose(*spline.pose(s)), float(t[0]), float(t[-1]), spline)

    @classmethod
    def from_callable(
        cls, fn: Callable[[float], Pose], t_end: float, t_start: float = 0.0
    ) -> Trajectory:
        """Wrap ``fn(t) -> Pose`` defined on ``[t_start, t_end]`` [s]."""
        if not callable(fn):
            raise InputError(f"trajectory function must be callable, got {fn!r}")
        t_end, t_start = (
            in_range("t_end", t_end, limits.TIME),
            in_range("t_start", t_start, limits.TIME),
        )
        if not t_end > t_start:
            raise InputError(f"trajectory t_end must be > t_start, got {t_end} ≤ {t_start}")
        return cls(fn, float(t_start), float(t_end))

    def reference(self, t: float) -> Pose:
        """The desired pose at time ``t`` [s]."""
        pose = self.fn(min(max(float(t), self.t_start), self.t_end))  # np.clip of a scalar
        if not isinstance(pose, Pose):
            raise InputError(
                f"trajectory function must return a cnmpc.Pose, got {type(pose).__name__}"
            )
        return pose

    def reference_poses(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The desired poses at ``times`` (k,) [s], the same as :meth:`reference` at each:
        positions (k, 3) [m] and rotation matrices (k, 3, 3). Time-stamped poses skip the
        :class:`Pose` checks (the spline's rotations are rotations by construction), which
        took 15 of the 27 µs a control step spent on its new reference, and from
        :data:`VECTORISE_FROM` times on are evaluated at once (a real-time loop's measured
        times miss the cache at every stage)."""
        times = np.clip(np.asarray(times, dtype=float), self.t_start, self.t_end)
        if self.spline is not None and len(times) >= VECTORISE_FROM:
            return self.spline.poses(times)
        times = times.tolist()
        if self.spline is not None:
            pairs = [self.spline.pose(t) for t in times]
        else:
            pairs = [(pose.p, pose.R) for pose in map(self.reference, times)]
        positions = np.array([p for p, _ in pairs]).reshape(-1, 3)
        return positions, np.array([R for _, R in pairs]).reshape(-1, 3, 3)

    @property
    def duration(self) -> float:
        """Time until the end of the trajectory [s]."""
        return self.t_end
