"""The receding-horizon controller: build once, then ``step()`` every sample."""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from cnmpc._validate import as_array, finite_or_none, finite_time
from cnmpc.control.command import Command, StepStatus
from cnmpc.control.safety import clamp_velocity, decelerate
from cnmpc.control.warm_start import shift_guess
from cnmpc.errors import InputError
from cnmpc.ocp.obstacles import Obstacles
from cnmpc.ocp.problem import Problem
from cnmpc.ocp.transcription import transcribe
from cnmpc.solvers import Guess, make_backend
from cnmpc.tasks import Path
from cnmpc.tasks.pose import Pose


class Controller:
    """Cartesian NMPC for one :class:`Problem` and one solver backend.

    The NLP is transcribed and the solver built here, once; :meth:`step` only fills in
    parameters and bounds, warm-starts from the shifted previous solution and solves.

    Args:
        problem: the control problem.
        solver: backend name (``cnmpc.solvers.available_backends()``).
        solver_options: options for that backend.
        max_solve_time: time budget per step [ms]; a later solution is discarded for the
            previous plan. ``None``: no budget.
    """

    def __init__(
        self,
        problem: Problem,
        solver: str = "ipopt",
        solver_options: Mapping[str, Any] | None = None,
        max_solve_time: float | None = None,
    ) -> None:
        if not isinstance(problem, Problem):
            raise InputError(f"problem must be a cnmpc.Problem, got {type(problem).__name__}")
        self.problem = problem
        self.max_solve_time = finite_or_none("max_solve_time", max_solve_time)
        self.transcription = transcribe(problem)
        self.backend = make_backend(solver, self.transcription, solver_options)
        self._p = np.zeros(self.transcription.params.size)
        self.reset()

    @property
    def robot(self):
        return self.problem.robot

    def reset(self, theta0: float | None = None) -> None:
        """Forget the previous solution (and restart a path at θ_min, or ``theta0``)."""
        self._guess: Guess | None = None
        self._plan: np.ndarray | None = None  # velocities still usable after a failure
        self._last_v = np.zeros(self.robot.n_joints)
        task = self.problem.task
        self._theta = (
            (task.theta_min if theta0 is None else float(theta0)) if isinstance(task, Path) else 0.0
        )

    # -- one control step ---------------------------------------------------------------------
    def step(self, q: object, t: float = 0.0, obstacles: object = None) -> Command:
        """One receding-horizon step.

        Args:
            q: measured joint positions (n,) [rad or m].
            t: current time [s], for trajectory references.
            obstacles: obstacle points now: an (m, 3) array [m], :class:`Obstacles` (with
                velocities), or ``None``.

        Returns:
            the :class:`Command` to apply until the next step.
        """
        t_start = time.perf_counter()
        robot, tr, pb = self.robot, self.transcription, self.problem
        q = robot.check_q(q)
        t = finite_time(t)
        obs = Obstacles.coerce(obstacles)
        N, n = pb.horizon, robot.n_joints

        guess = self._warm_guess(q)
        refs = None if pb.is_path else [pb.task.reference(t + k * pb.Ts) for k in range(1, N + 1)]
        predicted = None
        if tr.params.n_points and len(obs) > tr.params.slots:
            predicted = self._predicted_points(guess.w)
        tr.pack_params(
            self._p, home=robot.home, refs=refs, obstacles=obs, predicted_points=predicted
        )
        lbw, ubw = tr.bounds(q, self._theta)
        res = self.backend.solve(self._p, lbw, ubw, guess)

        elapsed = (time.perf_counter() - t_start) * 1e3
        late = self.max_solve_time is not None and elapsed > self.max_solve_time
        w = res.w
        finite = bool(np.all(np.isfinite(w)))
        v_theta = 0.0
        if res.success and not late and finite:
            self._guess = Guess(w, res.lam_w, res.lam_g)
            V = w[np.stack(tr.u_idx)]
            self._plan = V[1:, :n]
            status, v = StepStatus.SOLVED, V[0, :n]
            if pb.is_path:
                v_theta = float(V[0, n])
        else:
            self._guess = Guess(w) if finite else None
            if self._plan is not None and len(self._plan):
                status, v = StepStatus.FALLBACK, self._plan[0]
                self._plan = self._plan[1:]
            else:
                status, v = StepStatus.STOPPING, decelerate(self._last_v, robot.v_max, pb.Ts)

        v = clamp_velocity(v, q, robot.q_min, robot.q_max, robot.v_max, pb.Ts)
        self._last_v = v
        theta_now = self._theta
        if pb.is_path:
            task = pb.task
            self._theta = float(
                np.clip(theta_now + pb.Ts * v_theta, task.theta_min, task.theta_max)
            )
        X = w[np.stack(tr.x_idx)][:, :n] if finite else np.tile(q, (N + 1, 1))
        V = w[np.stack(tr.u_idx)][:, :n] if finite else np.zeros((N, n))
        return Command(
            v=v,
            q_next=q + pb.Ts * v,
            status=status,
            solver_status=res.status,
            solve_time_ms=(time.perf_counter() - t_start) * 1e3,
            iterations=res.iterations,
            q_pred=X,
            v_pred=V,
            theta=theta_now if pb.is_path else None,
            v_theta=v_theta if pb.is_path else None,
            platform_velocity=robot.platform_command(q, v),
        )

    # -- helpers ------------------------------------------------------------------------------
    def _warm_guess(self, q: np.ndarray) -> Guess:
        tr = self.transcription
        if self._guess is None:
            # Cold start: hold the measured state over the horizon, zero inputs.
            w = np.zeros(tr.n_w)
            x0 = np.concatenate(
                [q, [self._theta] if self.problem.is_path else [], [0.0] if tr.has_slack else []]
            )
            for idx in tr.x_idx:
                w[idx] = x0
            return Guess(w)
        return shift_guess(tr, self._guess, q)

    def _predicted_points(self, w: np.ndarray) -> np.ndarray:
        tr = self.transcription
        n = self.robot.n_joints
        Q = w[np.stack(tr.x_idx)][:, :n]
        pts = self.problem.test_points
        return np.stack([self.robot.test_point_positions(qk, pts) for qk in Q])


def as_pose(value: object) -> Pose:
    """A :class:`Pose` from a Pose or a 4×4 matrix."""
    return value if isinstance(value, Pose) else Pose.from_matrix(as_array("pose", value, (4, 4)))
