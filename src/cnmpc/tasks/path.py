"""A geometric path ``y_p(θ)`` without timing (paper eq. 7), for path following (V-B)."""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import casadi as cs
import numpy as np
from scipy.integrate import quad

from cnmpc import limits
from cnmpc._validate import in_range
from cnmpc.errors import InputError
from cnmpc.tasks.pose import Pose, check_poses
from cnmpc.tasks.pose_error import orientation_error_angle
from cnmpc.tasks.spline import PoseSpline

SymbolicPose = Callable[[cs.SX], tuple[cs.SX, cs.SX]]


@dataclass(frozen=True, eq=False)
class Path:
    """Desired pose as a function of the path parameter θ ∈ [θ_min, θ_max].

    ``pose_sym(θ)`` gives CasADi expressions (position 3×1 [m], rotation 3×3), which the OCP
    differentiates; ``pose(θ)`` evaluates numerically.
    """

    pose_sym: SymbolicPose
    theta_min: float
    theta_max: float

    @classmethod
    def from_poses(
        cls, poses: Sequence[Pose], rotation_length: float = 0.1, refine: int = 3
    ) -> Path:
        """Interpolate a sequence of poses, C² in position, parametrised by arc length [m].

        θ at each knot is the arc length of the interpolated position curve, found by fixed-point
        iteration (``refine`` re-fits). Where the path only turns, a segment counts
        ``rotation_length`` [m per rad] of its rotation angle, so that θ still increases.
        """
        poses = check_poses("path poses", poses)
        if len(poses) < 2:
            raise InputError(f"a path needs at least 2 poses, got {len(poses)}")
        rho = in_range("rotation_length", rotation_length, limits.TOLERANCE)
        if isinstance(refine, bool) or not isinstance(refine, int) or refine < 0:
            raise InputError(f"refine must be an integer ≥ 0, got {refine!r}")
        P = np.array([p.p for p in poses])
        R = np.array([p.R for p in poses])
        turn = np.array([orientation_error_angle(R[i], R[i + 1]) for i in range(len(poses) - 1)])
        seg = np.maximum(np.linalg.norm(np.diff(P, axis=0), axis=1), rho * turn)
        if np.any(seg <= 1e-9):
            raise InputError("consecutive path poses must differ in position or orientation")
        knots = np.concatenate([[0.0], np.cumsum(seg)])
        for _ in range(refine):
            spline = PoseSpline.fit(knots, P, R)
            arc = _segment_lengths(spline, knots)
            knots = np.concatenate([[0.0], np.cumsum(np.maximum(arc, rho * turn))])
        spline = PoseSpline.fit(knots, P, R)
        return cls(spline.pose_sym, 0.0, float(knots[-1]))

    @classmethod
    def from_callable(
        cls, pose_sym: SymbolicPose, theta_max: float, theta_min: float = 0.0
    ) -> Path:
        """Wrap ``pose_sym(θ) -> (p, R)`` written with CasADi operations (it must accept SX)."""
        if not callable(pose_sym):
            raise InputError(f"path function must be callable, got {pose_sym!r}")
        theta_max = in_range("path theta_max", theta_max, limits.COORDINATE)
        theta_min = in_range("path theta_min", theta_min, limits.COORDINATE)
        if not theta_max > theta_min:
            raise InputError(f"path theta_max must be > theta_min, got {theta_max} ≤ {theta_min}")
        return cls(pose_sym, float(theta_min), float(theta_max))

    def _fun(self) -> cs.Function:
        fun = self.__dict__.get("_cached_fun")
        if fun is None:
            th = cs.SX.sym("theta")
            p, R = self.pose_sym(th)
            fun = cs.Function("path_pose", [th], [p, R])
            self.__dict__["_cached_fun"] = fun
        return fun

    def pose(self, theta: float) -> Pose:
        """The desired pose at θ (clamped to [θ_min, θ_max])."""
        p, R = self._fun()(float(np.clip(theta, self.theta_min, self.theta_max)))
        return Pose(np.array(p).ravel(), np.array(R))

    def sample(self, n: int = 400) -> tuple[np.ndarray, np.ndarray]:
        """θ samples (n,) and positions (n, 3) [m], for plots and distance metrics."""
        th = np.linspace(self.theta_min, self.theta_max, n)
        f = self._fun().map(n)
        P = np.array(f(th.reshape(1, -1))[0]).T
        return th, P

    def distance_to(self, p: np.ndarray, n: int = 2000) -> float:
        """Distance from a point to the nearest point of the path's position curve [m]."""
        _, P = self.sample(n)
        i = int(np.argmin(np.linalg.norm(P - p, axis=1)))
        # Refine locally on a fine grid around the nearest sample.
        th = np.linspace(self.theta_min, self.theta_max, n)
        lo, hi = th[max(i - 1, 0)], th[min(i + 1, n - 1)]
        fine = np.linspace(lo, hi, 201)
        Pf = np.array(self._fun().map(201)(fine.reshape(1, -1))[0]).T
        return float(np.min(np.linalg.norm(Pf - p, axis=1)))

    @property
    def duration(self) -> float:
        """A path has no timing [s]."""
        return 0.0


def _segment_lengths(spline: PoseSpline, knots: np.ndarray) -> list[float]:
    """Arc length [m] of the position curve between consecutive knots (adaptive quadrature)."""
    vel = spline.position.derivative()
    return [
        quad(lambda s: float(np.linalg.norm(vel(s))), a, b)[0] for a, b in itertools.pairwise(knots)
    ]
