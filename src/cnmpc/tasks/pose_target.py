"""A constant pose target: reach ``y_d`` and stay there."""

from __future__ import annotations

from dataclasses import dataclass

from cnmpc.errors import InputError
from cnmpc.tasks.pose import Pose


@dataclass(frozen=True, eq=False)
class PoseTarget:
    """Reach a constant 6-D pose ``target`` (paper VI-A)."""

    target: Pose

    def __post_init__(self) -> None:
        if not isinstance(self.target, Pose):
            raise InputError(
                f"PoseTarget.target must be a cnmpc.Pose (e.g. Pose.from_matrix(T)), "
                f"got {type(self.target).__name__}"
            )

    def reference(self, t: float) -> Pose:
        """The desired pose at time ``t`` [s]: always the target."""
        return self.target

    @property
    def duration(self) -> float:
        """A pose target has no end time of its own [s]."""
        return 0.0
