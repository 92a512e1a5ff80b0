"""The reference poses of a step's stages 1..N, packed as the OCP's parameters want them.

A pose target's rows are the same every step and packed once; a spline trajectory's (poses
with time stamps) come from C (:mod:`.reference_rows`), which the usual step's call runs
itself; otherwise (a callable trajectory, no compiler) they come from the task in NumPy,
cached by time, as consecutive steps share N−1 of them. A path task has none: its
reference moves with the path parameter inside the OCP.
"""

from __future__ import annotations

import numpy as np

from cnmpc.control import reference_rows as reference_rows_c
from cnmpc.control.reference_rows import SplineRows
from cnmpc.native_clock import NativeClock
from cnmpc.ocp.problem import Problem
from cnmpc.ocp.transcription import reference_row, reference_rows
from cnmpc.tasks import Trajectory
from cnmpc.tasks.pose_target import PoseTarget


class StageReferences:
    """The rows (N, 12) of stages 1..N at ``t + k·Ts`` (:func:`reference_row`).

    Args:
        problem: the problem (its task, horizon N and sample time Ts [s]); a trajectory or a
            pose target.
        clock: times the spline's C (optional).
    """

    def __init__(self, problem: Problem, clock: NativeClock | None = None) -> None:
        self._task, self._N, self._Ts = problem.task, problem.horizon, problem.Ts
        #: A spline's rows in C (the usual step's call packs them with it), or ``None``.
        self.spline = spline_rows(problem, clock)
        self.reset()

    def reset(self) -> None:
        """Forget the rows made so far (a new start packs every row again)."""
        self._cache: dict[int, np.ndarray] = {}  # [µs] -> reference_row
        self._pose: np.ndarray | None = None  # a pose target's rows, the same every step

    @property
    def constant(self) -> bool:
        """Whether the rows are a pose target's, the same every step, and were made since
        :meth:`reset` (a usual step's parameters keep them from the step before)."""
        return self._pose is not None

    @property
    def cached(self) -> int:
        """How many rows the NumPy path keeps (by stage time)."""
        return len(self._cache)

    def __call__(self, t: float) -> np.ndarray:
        """The rows at ``t`` [s] (a pose target's: the same array every call)."""
        task, N, Ts = self._task, self._N, self._Ts
        if isinstance(task, PoseTarget):  # one pose for every stage and step
            if self._pose is None:
                self._pose = np.tile(reference_row(task.target), (N, 1))
            return self._pose
        if self.spline is not None:  # in C, whatever the times: no cache
            return self.spline(t)
        cache = self._cache
        keys = [round((t + k * Ts) * 1e6) for k in range(1, N + 1)]  # [µs]
        missing = [k for k, key in enumerate(keys, start=1) if key not in cache]
        if missing:
            rows = reference_rows(*task.reference_poses(np.array([t + k * Ts for k in missing])))
            for k, row in zip(missing, rows, strict=True):
                cache[keys[k - 1]] = row
        if len(cache) > 2 * N:  # drop the past
            now = round(t * 1e6)
            for key in [key for key in cache if key <= now]:
                del cache[key]
        return np.array([cache[key] for key in keys])  # (N, 12); np.stack costs 4× more


def spline_rows(problem: Problem, clock: NativeClock | None = None) -> SplineRows | None:
    """The reference rows in C for a trajectory of time-stamped poses (its spline), timed by
    ``clock``, or ``None`` (a pose target, a path, a callable trajectory, no C compiler)."""
    task = problem.task
    if not isinstance(task, Trajectory) or task.spline is None:
        return None
    lib = reference_rows_c.library()
    if lib is None:
        return None
    return SplineRows(task.spline, problem.horizon, problem.Ts, lib, clock)
