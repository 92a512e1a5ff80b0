"""The receding-horizon controller: build once, then ``step()`` every sample."""

from __future__ import annotations

import contextlib
import math
import time
from collections import Counter
from collections.abc import Mapping
from typing import Any

import casadi as cs
import numpy as np

from cnmpc import limits
from cnmpc._validate import all_finite, as_array, finite_time, in_range
from cnmpc.control import kernels, usual_step
from cnmpc.control.budget import as_budget
from cnmpc.control.clearance_guard import TOLERANCE
from cnmpc.control.collision_guard import compiled_sphere_clearances
from cnmpc.control.command import Command, StepStatus
from cnmpc.control.safety import brake_within_limits, decelerate
from cnmpc.control.slot_check import SLOT_BARRIER_CLEARANCE, SlotCheck
from cnmpc.control.stage_references import StageReferences
from cnmpc.control.step_guard import StepGuard
from cnmpc.control.usual_step import Stop, UsualStep
from cnmpc.control.warm_start import Shift, shift_guess, shift_index
from cnmpc.errors import InputError
from cnmpc.native_clock import NativeClock
from cnmpc.ocp import point_distances
from cnmpc.ocp.collision_bodies import SphereClearances
from cnmpc.ocp.obstacles import Obstacles
from cnmpc.ocp.point_choice import point_choice
from cnmpc.ocp.problem import Problem, with_room
from cnmpc.ocp.slot_choice import slot_choice
from cnmpc.ocp.transcription import transcribe
from cnmpc.robot.point_map import PointMap
from cnmpc.solvers import Backend, Guess, SolveResult, available_backends, make_backend
from cnmpc.solvers.base import SplitBackend
from cnmpc.solvers.codegen import CodegenOptions, codegen_choice, compile_library
from cnmpc.solvers.codegen_entry import CodegenEntry, codegen_entry
from cnmpc.solvers.rti import sqp_loop
from cnmpc.tasks import Path
from cnmpc.tasks.pose import Pose

#: The solver's own time limit as a fraction of ``max_solve_time`` (IPOPT's and fatrop's wall
#: time, rti's iterations): the rest of the step (parameters, guard, command) fits in the
#: remainder. At 0.9 two of 32 IPOPT runs of ``cnmpc verify`` stepped 0.5 ms over 100 ms on a
#: loaded machine.
SOLVER_TIME_FRACTION = 0.8


class Controller:
    """Cartesian NMPC for one :class:`Problem` and one solver backend.

    The NLP is transcribed and the solver built here, once; :meth:`step` only fills in
    parameters and bounds, warm-starts from the shifted previous solution and solves. Every
    command then passes the clamp (within the velocity limits, and within
    ``Transcription.dv_max`` of the command before, so that a jerk-limited ramp, the servo
    stream of :mod:`cnmpc.servo`, reaches it within the sample) and the clearance guard
    (constraint modes: no test point enters a minimum distance during the next sample):
    :class:`~cnmpc.control.step_guard.StepGuard`.

    Call :meth:`warm_up` before a loop: it solves the first problem, which takes longest, so
    that the loop's first step is a warm one.

    Args:
        problem: the control problem.
        solver: backend name (``cnmpc.solvers.available_backends()``).
        solver_options: options for that backend.
        max_solve_time: time budget per step [ms]; a later solution is discarded for the
            previous plan. ``None`` or ``inf``: no budget (:mod:`cnmpc.control.budget`).
        warm_up_solver: the backend that solves :meth:`warm_up`'s first problem, when not
            ``solver``; the loop's steps then start from its solution. Default ``None``:
            ``"ipopt"`` for ``"rti"`` at the horizons where its steps iterate (Np > 20), else
            ``solver``. A redundant arm's configuration is chosen by the first steps, and
            there rti's Gauss–Newton steps can choose one that ends on joint limits short of
            the target (docs/limits.md: fixed-pose-obstacles at Np = 40 ended 128 mm short,
            and is reached from ipopt's first solution). It makes the first :meth:`warm_up`
            build that backend too (ipopt: about 5 s at Np = 40, 11 s at Np = 80).
            ``solver``'s own name turns it off.
        tracking_margin: how much nearer than the servo stream the robot may end up (its
            tracking error) [m]: the OCP and the clearance guard work with every minimum
            distance larger by it (:func:`~cnmpc.ocp.problem.with_room`), so that the robot
            keeps ``problem``'s. The guard's own margin, learned from the shortfalls it
            measures, comes on top. Default 0: the kinematic plant follows the stream exactly.
            A real robot's largest position error under the stream's ramps, or
            ``MujocoPlant.tracking_margin``.
    """

    def __init__(
        self,
        problem: Problem,
        solver: str = "ipopt",
        solver_options: Mapping[str, Any] | None = None,
        max_solve_time: float | None = None,
        warm_up_solver: str | None = None,
        tracking_margin: float = 0.0,
    ) -> None:
        if not isinstance(problem, Problem):
            raise InputError(f"problem must be a cnmpc.Problem, got {type(problem).__name__}")
        if warm_up_solver is not None and warm_up_solver not in available_backends():
            raise InputError(
                f"warm_up_solver must be None or one of {', '.join(available_backends())}, "
                f"got {warm_up_solver!r}"
            )
        self.problem = problem
        self.tracking_margin = in_range("tracking_margin", tracking_margin, limits.ROOM)  # [m]
        self.max_solve_time = as_budget("max_solve_time", max_solve_time)
        # What is planned and guarded: the minimum distances with the room for the tracking.
        planned = with_room(problem, self.tracking_margin)
        self.transcription = transcribe(planned)
        if (
            solver in ("ipopt", "fatrop")
            and self.max_solve_time is not None
            and (solver_options is None or isinstance(solver_options, Mapping))
        ):
            # The solver stops at the budget itself (less the rest of the step), so a late solve
            # costs no more than the budget (fatrop: as an iteration cap).
            wall = SOLVER_TIME_FRACTION * self.max_solve_time / 1e3
            solver_options = {"max_wall_time": wall, **(solver_options or {})}
        elif solver == "rti" and self.max_solve_time is not None and _mapping(solver_options):
            # The SQP iterations start none that would end after the same fraction of the budget.
            budget = SOLVER_TIME_FRACTION * self.max_solve_time
            solver_options = {"time_budget_ms": budget, **(solver_options or {})}
        self.backend = make_backend(solver, self.transcription, solver_options)
        if warm_up_solver is None and solver == "rti" and self.backend.max_iterations > 1:
            warm_up_solver = "ipopt"
        self.warm_up_solver = None if warm_up_solver == solver else warm_up_solver
        self._first: Backend | None = None  # warm_up_solver's, built at the first warm_up
        self._split = isinstance(self.backend, SplitBackend)  # real-time iteration: see step()
        self._p = np.zeros(self.transcription.params.size)
        # The time of the step inside the compiled kernels below (Command.kernel_time_ms).
        self._kernel_clock = clock = NativeClock()
        codegen = codegen_choice(None)
        points_at, points_entry = _points_at(problem, codegen)
        self._positions = PointMap(points_at, clock)  # Q (m, n) -> (m, nR, 3) [m]
        d_min = np.array([tp.d_min for tp in planned.test_points])
        # Sphere clearances (slot choice and guard, ~5 calls per step), compiled where generated
        # code is on by default ($CNMPC_CODEGEN, a working compiler), else interpreted.
        self._spheres, spheres_entry = compiled_sphere_clearances(
            self.transcription, codegen, clock
        )
        self._dv_max = self.transcription.dv_max
        # Stage index blocks (N+1, nx) and (N, nu), stacked once: step() is sub-millisecond.
        self._xi = np.stack(self.transcription.x_idx)
        self._ui = np.stack(self.transcription.u_idx)
        self._qi = self._xi[:, : problem.robot.n_joints]  # joints of x_0..x_N in w
        self._is_path = problem.is_path  # a property: read once
        self._v_theta_at = (
            int(self._ui[0, self.transcription.stage.v_theta]) if self._is_path else -1
        )
        # Warm-start gathers by stages shifted; the usual one made now (0.2 ms), not at step 2.
        self._shifts: dict[int, Shift] = {1: shift_index(self.transcription, 1)}
        if problem.test_points:  # the guard's distance kernels loaded now, not at step 1
            point_distances.library()
        # The bounds compiled (NumPy without a compiler: the same bits), and the stage every
        # command passes: the clamp and the clearance guard.
        self._bounds = kernels.Bounds(self.transcription, kernels.library(), clock)
        self._guard = StepGuard(
            planned,
            self.transcription,
            self._positions,
            d_min,
            self._spheres,
            points_entry,
            spheres_entry,
            clock,
        )
        self._refs = StageReferences(problem, clock)  # of stages 1..N
        # The slots chosen again along a solved plan, where Python chose them before the solve.
        self._slots = SlotCheck(
            planned, self.transcription, self._positions, self._spheres, d_min, self._p
        )
        # The collision slots chosen along the plan in C (by the usual step's call).
        col = self.transcription.collision
        block = self._p[self.transcription.params.collision]  # a view: C writes into _p
        self._slot_choice = slot_choice(col, spheres_entry, problem.horizon + 1, block, clock)
        # A cloud's points (more than the slots) chosen along the plan in C, by the same call.
        barrier = SLOT_BARRIER_CLEARANCE if problem.obstacles.mode.cost else 0.0
        self._point_choice = point_choice(
            points_entry,
            self.transcription,
            d_min,
            barrier,
            TOLERANCE,
            self._p[self.transcription.params.obstacles],
            clock,
        )
        self._usual = self._build_usual()
        self._usual_stops: Counter[Stop] = Counter()
        self._usual_resolves = 0
        self.reset()

    @property
    def robot(self):
        return self.problem.robot

    @property
    def usual_stops(self) -> Counter[Stop]:
        """How the usual step's C calls ended since this controller was built, by
        :class:`~cnmpc.control.usual_step.Stop` (a copy; empty where the call is off):
        ``DONE`` for the steps it finished, the others where the Python path went on."""
        return Counter(self._usual_stops)

    @property
    def usual_resolves(self) -> int:
        """How many of the usual step's C calls solved their step a second time, with the
        slots chosen along the first QP's plan (a cloud's nearest points, or collision pairs,
        that changed in its way), since this controller was built."""
        return self._usual_resolves

    def reset(self, theta0: float | None = None, v0: object = None) -> None:
        """Forget the previous solution (and restart a path at θ_min, or ``theta0``).

        Args:
            theta0: path parameter to restart from (path tasks).
            v0: the velocity the robot is moving with [rad/s or m/s] (default at rest): the
                next command stays within the acceleration limits of it.
        """
        self._guess: Guess | None = None
        self._guess_t = 0.0  # [s] the time of x_0 in the guess
        self._refs.reset()
        self._plan: np.ndarray | None = None  # velocities still usable after a failure
        self._last_v = self._start_velocity(v0)
        self._guard.reset()
        task = self.problem.task
        self._theta = (
            (task.theta_min if theta0 is None else float(theta0)) if isinstance(task, Path) else 0.0
        )

    def warm_up(
        self, q0: object, t: float = 0.0, obstacles: object = None, v0: object = None
    ) -> Command:
        """Solve the first problem before the loop starts, without a time budget, and keep its
        plan for the first :meth:`step` at the same ``t`` (which then starts warm and is
        protected by ``max_solve_time``: if late, it falls back to this plan).

        Args:
            q0: joint positions at the loop's start [rad or m].
            t: the time of the first step [s].
            obstacles: the obstacles then, as for :meth:`step`.
            v0: the velocity the robot is moving with [rad/s or m/s] (default at rest).

        Returns:
            the command the first step would send (nothing is sent).
        """
        self.reset(v0=v0)
        last_v, theta, budget = self._last_v.copy(), self._theta, self.max_solve_time
        backend, split = self.backend, self._split
        self.max_solve_time = None
        if self.warm_up_solver is not None:  # the same step, another solver
            self.backend = self._warm_up_backend()
            self._split = isinstance(self.backend, SplitBackend)
        try:
            cmd = self.step(q0, t, obstacles)
        finally:
            self.max_solve_time = budget
            self.backend, self._split = backend, split
        self._last_v, self._theta = last_v, theta  # nothing was sent
        self._guard.reset()
        self._guess_t = finite_time(t)
        if self._guess is not None and cmd.ok:
            self._plan = cmd.v_pred.copy()  # the first step's fallback
        return cmd

    def _warm_up_backend(self) -> Backend:
        """``warm_up_solver``'s backend for this transcription, built once."""
        if self._first is None:
            self._first = make_backend(self.warm_up_solver, self.transcription)
        return self._first

    # -- one control step ---------------------------------------------------------------------
    def step(
        self, q: object, t: float = 0.0, obstacles: object = None, v_sent: object = None
    ) -> Command:
        """One receding-horizon step.

        Args:
            q: measured joint positions (n,) [rad or m].
            t: current time [s], for trajectory references.
            obstacles: obstacle points now: an (m, 3) array [m], :class:`Obstacles` (with
                velocities), or ``None``.
            v_sent: the velocity last sent to the robot [rad/s or m/s], when it was not this
                controller's last command (a real-time loop sent a safe one instead); the new
                command stays within the acceleration limits of it. Default: the last command.

        Returns:
            the :class:`Command` to apply until the next step.
        """
        t_start = time.perf_counter()
        compiled_s = getattr(self.backend, "compiled_time_s", None)  # rti's running total [s]
        kernel_s = self._kernel_time_s()
        robot, tr, pb = self.robot, self.transcription, self.problem
        q = robot.check_q(q)
        t = finite_time(t)
        obs = Obstacles.coerce(obstacles)
        if len(obs) and not pb.obstacles.slots and pb.obstacles.mode.value != "none":
            raise InputError(
                f"this controller takes no obstacle points (obstacles.slots = 0), got {len(obs)}; "
                "build it with obstacles.slots ≥ 1 to keep clear of points"
            )
        if v_sent is not None:
            self._last_v = self._start_velocity(v_sent, "v_sent")
            self._guard.forget_expected()

        # The usual step runs in one C call (the same bits), which shifts the last plan itself
        # and packs the parameters, the slots chosen along it included, where it has their
        # compiled choice; Python shifts and packs here otherwise.
        usual = self._usual_applies(t)
        guess = None if usual else self._warm_guess(q, t)
        points_slotted = bool(tr.params.n_points) and len(obs) > tr.params.slots
        packs = usual and self._usual.packs and (not points_slotted or self._usual.chooses_points)
        refs = predicted = spheres = None
        if not packs:
            refs, predicted, spheres = self._pack(q, t, obs, guess, usual, points_slotted)
        slotted = predicted is not None or spheres is not None  # chosen along the plan here
        res: SolveResult | None = None
        stop: Stop | None = None  # where the usual step's C call ended, if it ran
        if usual:
            stop, t_feedback = self._run_usual(q, t, obs, packs, t_start)
            # Where the call chose the slots it checked them along its QP's plan too, and
            # solved again where they missed; a plan it left that to Python with, or HPIPM's
            # rescue of a failed QP, is checked here.
            chose = packs and (self._slots.predicts or points_slotted)
            again = (Stop.SLOTS_MISSED, Stop.QP_FAILED, Stop.SQP_REDO)
            slotted = slotted or (chose and stop in again)
            if stop is Stop.DONE and not slotted and not self._late(t_start):
                return self._usual_command(t, t_start, t_feedback, compiled_s, kernel_s)
            guess, res = self._after_usual(stop, q, t, t_feedback)
            if res is not None:  # the bounds its QPs were solved for
                lbw, ubw = self._usual.bounds[0].copy(), self._usual.bounds[1].copy()
        else:
            # Linearise at the shifted guess: needs no measurement (docs/solvers.md).
            if self._split:
                self._prepare(guess)
            t_feedback = time.perf_counter()  # from here on the step needs the measured q
        if res is None:
            lbw, ubw = self._bounds(q, self._theta, self._last_v)
            res = self._solve(lbw, ubw, guess)
        if slotted and res.success and all_finite(res.w) and self._time_for_another(t_start):
            again = self._resolve_if_slots_change(res, obs, refs, lbw, ubw, points_slotted)
            if again is res and stop is Stop.DONE and not self._late(t_start):
                # The slots stay: the C call's command stands (its arrays are still this step's).
                return self._usual_command(t, t_start, t_feedback, compiled_s, kernel_s)
            res = again

        return self._python_command(res, q, t, obs, t_start, t_feedback, compiled_s, kernel_s)

    def _python_command(
        self,
        res: SolveResult,
        q: np.ndarray,
        t: float,
        obs: Obstacles,
        t_start: float,
        t_feedback: float,
        compiled_s: float | None,
        kernel_s: float,
    ) -> Command:
        """The command of a step the Python path finished with ``res``: its plan kept (the
        next warm start, the fallback) where it solved in time, else the fallback plan's next
        velocity or a stop, within the joints' braking distance; then the clamp and the guard
        (:class:`StepGuard`). ``t_start`` and ``t_feedback`` are ``perf_counter`` times [s],
        ``compiled_s`` and ``kernel_s`` the compiled time totals at ``t_start`` [s]."""
        robot, tr, pb = self.robot, self.transcription, self.problem
        N, n = pb.horizon, robot.n_joints
        late = self._late(t_start)
        w = res.w
        finite = all_finite(w)
        V = tr.velocities(w) if finite else np.zeros((N, n))
        v_theta = 0.0
        self._guess_t = t
        if res.success and not late and finite:
            self._guess = Guess(w, res.lam_w, res.lam_g)
            self._plan = V[1:].copy()  # v_pred (the same V) is the caller's
            status, v = StepStatus.SOLVED, V[0]
            if pb.is_path:  # IPOPT may overshoot a bound by its relaxation (1e-8)
                v_theta = _clip(
                    float(w[self._ui[0, tr.stage.v_theta]]), pb.v_theta_min, pb.v_theta_max
                )
        else:
            # A late or failed solve still starts the next one warm (and so within the time
            # budget, which only the warm solver has: Controller.warm_up runs the cold one).
            duals = np.all(np.isfinite(res.lam_w)) and np.all(np.isfinite(res.lam_g))
            if not finite:
                self._guess = None
            else:
                self._guess = Guess(w, res.lam_w, res.lam_g) if duals else Guess(w)
            if self._plan is not None and len(self._plan):
                status, v = StepStatus.FALLBACK, self._plan[0]
                self._plan = self._plan[1:]
            else:
                status = StepStatus.STOPPING
                v = decelerate(self._last_v, robot.v_max, pb.Ts, self._dv_max)
            # No solve planned this command: keep every joint able to stop before its limit.
            v = brake_within_limits(
                v, q, self._last_v, robot.q_min, robot.q_max, pb.Ts, self._dv_max
            )

        last = self._last_v
        v, scale = self._guard(v, q, last, obs, t)
        if scale < 1.0:
            status = StepStatus.GUARDED if status is StepStatus.SOLVED else status
        self._last_v = v
        q_next = q + 0.5 * pb.Ts * (last + v)  # the ramp's end
        self._guard.sent(t + pb.Ts, q_next)
        theta_now = self._theta
        if pb.is_path:
            task = pb.task
            self._theta = _clip(theta_now + pb.Ts * v_theta, task.theta_min, task.theta_max)
        X = w[self._qi] if finite else np.tile(q, (N + 1, 1))
        t_end = time.perf_counter()
        return Command(
            v=v,
            q_next=q_next.copy(),
            status=status,
            solver_status=res.status,
            solve_time_ms=(t_end - t_start) * 1e3,
            feedback_time_ms=(t_end - t_feedback) * 1e3 if self._split else None,
            compiled_time_ms=(
                None if compiled_s is None else (self.backend.compiled_time_s - compiled_s) * 1e3
            ),
            kernel_time_ms=(self._kernel_time_s() - kernel_s) * 1e3,
            iterations=res.iterations,
            q_pred=X,
            v_pred=V,
            theta=theta_now if pb.is_path else None,
            v_theta=v_theta if pb.is_path else None,
            platform_velocity=robot.platform_command(q, v),
        )

    # -- the usual step in C -------------------------------------------------------------------
    def _build_usual(self) -> UsualStep | None:
        """The usual step in one C call (:mod:`.usual_step`) where this controller's steps can
        take it: the ``rti`` backend with riccati QPs (one a step, or SQP iterations with the
        compiled loop), everything it chains compiled, and a compiled first check wherever the
        guard checks anything. The call chooses the slots along the plan too (a dense cloud's
        points, the sphere pairs) where their kinematics are compiled; else Python chooses them
        before the call and checks them after it (:meth:`_resolve_if_slots_change`)."""
        usual_parts = getattr(self.backend, "usual_parts", None)
        lib, casadi = usual_step.library(), usual_step.casadi_buffer_entry()
        if not self._split or usual_parts is None or lib is None or casadi is None:
            return None
        if self._bounds.entry is None:
            return None
        guard = self._guard
        if guard.may_check and guard.first is None:
            return None
        parts = usual_parts(self._bounds.entry.output)
        if parts is None:
            return None
        sqp_lib = None if parts.sqp is None else sqp_loop.library()
        if parts.sqp is not None and sqp_lib is None:
            return None
        return UsualStep(lib, casadi, parts, self.transcription, self._shifts[1], self._p,
                         self._bounds, guard.clamp, guard.first,
                         self._refs.spline, self._slot_choice, self._point_choice,
                         sqp_lib)  # fmt: skip

    def _usual_applies(self, t: float) -> bool:
        """Whether this step is a usual one: warm from the last plan one sample ago."""
        if self._usual is None or self._guess is None:
            return False
        return round((t - self._guess_t) / self.problem.Ts) == 1

    def _shifted_w(self, q: np.ndarray) -> np.ndarray:
        """The last plan shifted by one sample as the warm start shifts it (its ``w``), for
        choosing slots along it."""
        prev = Guess(self._guess.w)
        return shift_guess(self.transcription, prev, q, self._last_v, 1, self._shifts[1]).w

    def _pack(
        self,
        q: np.ndarray,
        t: float,
        obs: Obstacles,
        guess: Guess | None,
        usual: bool,
        points_slotted: bool,
    ) -> tuple[np.ndarray | None, np.ndarray | None, SphereClearances | None]:
        """The step's parameters packed in Python, the slots chosen along the plan shifted
        (``guess``'s, or on a usual step the last one's); the reference rows, the test points
        and the sphere clearances along that plan (``None`` where not used)."""
        tr, pb = self.transcription, self.problem
        shifted = guess.w if guess is not None else None
        if shifted is None and (points_slotted or self._slots.predicts):
            shifted = self._shifted_w(q)
        refs = None if pb.is_path else self._refs(t)
        predicted = self._slots.points(shifted) if points_slotted else None
        spheres = self._slots.clearances(shifted)
        # A usual step's parameters hold what never changes (home, the stage times, a pose
        # target's references) from the step before, which packed them.
        tr.pack_params(
            self._p,
            home=pb.robot.home,
            ref_rows=None if usual and self._refs.constant else refs,
            obstacles=obs,
            predicted_points=predicted,
            predicted_clearances=spheres,
            constants=not usual,
        )
        return refs, predicted, spheres

    def _run_usual(
        self, q: np.ndarray, t: float, obs: Obstacles, packs: bool, t_start: float
    ) -> tuple[Stop, float]:
        """The C call of a usual step that began at ``t_start`` (a ``perf_counter`` time [s];
        the guard armed as :class:`StepGuard` would check it; the parameters that change packed
        by the call when ``packs``), its time booked; where it stopped, and when its feedback
        began (a ``perf_counter`` time [s])."""
        check = self._guard.arm(obs, t)
        u = self._usual
        # An iterating step's damping, as prepare() starts it (from the initial one on a guess
        # without multipliers); the call changes the backend's only where its result is used.
        damping = 0.0
        if u.sqp is not None:
            damping = self.backend.start_damping(cold=self._guess.lam_g is None)
        if packs:  # a second solve where its slots missed, as _time_for_another allows it
            until = math.inf if self.max_solve_time is None else t_start + self.max_solve_time / 2e3
            stop = u(q, self._last_v, self._guess.w, self._theta, check_guard=check, t=t,
                     obstacles=obs, damping=damping, resolve_until=until)  # fmt: skip
        else:
            stop = u(q, self._last_v, self._guess.w, self._theta, check_guard=check,
                     damping=damping)  # fmt: skip
        self._usual_stops[stop] += 1
        self._usual_resolves += u.resolved
        times = u.times
        t_feedback = time.perf_counter() - times.feedback_s
        used = stop in (Stop.DONE, Stop.PYTHON_FINISHES, Stop.SLOTS_MISSED)
        self.backend.took_usual(
            times.compiled_s, qp_ran=stop is not Stop.LIN_FAILED, sqp=u.report if used else None
        )
        self._kernel_clock.total_s += times.kernel_s
        if stop is Stop.CLEARANCES_FAILED:  # as the Python path's ClearanceMap raises
            raise RuntimeError("evaluating the sphere clearances along the plan failed")
        if stop is Stop.POINTS_FAILED:  # as the Python path's PointMap raises
            raise RuntimeError("choosing the obstacle slots along the plan failed")
        return stop, t_feedback

    def _after_usual(
        self, stop: Stop, q: np.ndarray, t: float, t_feedback: float
    ) -> tuple[Guess, SolveResult | None]:
        """Where the Python path goes on after a C call that stopped short of a command: the
        guess it solves from (prepared again where the call's iterations left the Python path,
        :attr:`Stop.SQP_REDO`) and the call's result, as ``feedback()`` gives it, where its
        QPs ran (else ``None``)."""
        u = self._usual
        if stop is Stop.SQP_REDO:  # the step again, on the Python path from the start
            guess = self._warm_guess(q, t)
            self._prepare(guess)
            return guess, None
        guess = Guess(u.shifted.copy())
        if stop is Stop.LIN_FAILED:
            return guess, None
        if stop is Stop.RESOLVE_FAILED:  # as _resolve_if_slots_change: the first, if need be
            ran, finite = u.second_qp
            lbw, ubw = u.bounds[0].copy(), u.bounds[1].copy()
            again = self.backend.usual_result(finite, lbw, ubw, t_feedback) if ran else None
            if again is not None and again.success:
                return guess, again
            w, lam_w, lam_g = u.first()
            ms = (time.perf_counter() - t_feedback) * 1e3
            return guess, SolveResult(w, lam_w, lam_g, True, u.solver_status, 1, ms)
        if u.sqp is not None:  # the result of the iterations, as the backend's feedback gives it
            res = SolveResult(u.w.copy(), u.lam_w.copy(), u.lam_g.copy(), True, u.solver_status,
                              u.iterations, (time.perf_counter() - t_feedback) * 1e3)  # fmt: skip
            return guess, res
        lbw, ubw = u.bounds[0].copy(), u.bounds[1].copy()
        return guess, self.backend.usual_result(stop is not Stop.QP_FAILED, lbw, ubw, t_feedback)

    def _usual_command(
        self,
        t: float,
        t_start: float,
        t_feedback: float,
        compiled_s: float,
        kernel_s: float,
    ) -> Command:
        """The command of a usual step the C call finished: what :meth:`step`'s Python path
        does after a solved QP whose command the guard finds clear, on the call's results."""
        u, pb = self._usual, self.problem
        w, lam_w, lam_g = u.take_guess()  # this step's, left alone by the next call
        V = u.V.copy()
        self._guess_t = t
        self._guess = Guess(w, lam_w, lam_g)
        self._plan = V[1:].copy()
        theta_now = self._theta
        v_theta = None
        if self._is_path:  # as step(): the command's v_θ within its bounds, θ within its range
            v_theta = _clip(float(w[self._v_theta_at]), pb.v_theta_min, pb.v_theta_max)
            task = pb.task
            self._theta = _clip(theta_now + pb.Ts * v_theta, task.theta_min, task.theta_max)
        v = self._last_v = u.v.copy()
        q_next = u.q_next.copy()
        self._guard.finish(u.checked, u.guard_ok, t + pb.Ts, q_next)
        t_end = time.perf_counter()
        return Command(
            v=v,
            q_next=q_next.copy(),
            status=StepStatus.SOLVED,
            solver_status=u.solver_status,
            solve_time_ms=(t_end - t_start) * 1e3,
            feedback_time_ms=(t_end - t_feedback) * 1e3,
            compiled_time_ms=(self.backend.compiled_time_s - compiled_s) * 1e3,
            kernel_time_ms=(self._kernel_time_s() - kernel_s) * 1e3,
            iterations=u.iterations,
            q_pred=u.X.copy(),
            v_pred=V,
            theta=theta_now if self._is_path else None,
            v_theta=v_theta,
            platform_velocity=None if u.platform_v is None else u.platform_v.copy(),
        )

    # -- helpers ------------------------------------------------------------------------------
    def _late(self, t_start: float) -> bool:
        """Whether the step has run past ``max_solve_time`` since ``t_start`` [s]."""
        if self.max_solve_time is None:
            return False
        return (time.perf_counter() - t_start) * 1e3 > self.max_solve_time

    def _kernel_time_s(self) -> float:
        """The running total of the time inside the compiled kernels, the controller's and
        the backend's (its obstacle-row screening) [s]."""
        return self._kernel_clock.total_s + getattr(self.backend, "kernel_time_s", 0.0)

    def _resolve_if_slots_change(
        self,
        res: SolveResult,
        obs: Obstacles,
        refs: np.ndarray | None,
        lbw: np.ndarray,
        ubw: np.ndarray,
        points_slotted: bool,
    ) -> SolveResult:
        """``res`` solved once more, warm from itself, where the slots chosen again along its
        plan changed in its way (:meth:`SlotCheck.changed`); ``res`` where they did not, or
        where the second solve failed."""
        if not self._slots.changed(res.w, obs, refs, points_slotted):
            return res
        guess = Guess(res.w, res.lam_w, res.lam_g)
        if self._split:
            self._prepare(guess)
        again = self._solve(lbw, ubw, guess)
        return again if again.success else res

    def _time_for_another(self, t_start: float) -> bool:
        """Whether a second solve, warm from the first and so expected to take no longer, still
        ends within ``max_solve_time`` of ``t_start`` (a ``perf_counter`` time [s])."""
        if self.max_solve_time is None:
            return True
        elapsed = (time.perf_counter() - t_start) * 1e3
        return 2.0 * elapsed <= self.max_solve_time

    def _solve(self, lbw: np.ndarray, ubw: np.ndarray, guess: Guess) -> SolveResult:
        """The backend's result; an error inside the solver counts as a failed solve, so that
        the robot still gets a safe command (fallback or stop) instead of an exception."""
        try:
            if self._split:
                return self.backend.feedback(lbw, ubw)
            return self.backend.solve(self._p, lbw, ubw, guess)
        except (RuntimeError, ArithmeticError, np.linalg.LinAlgError) as exc:
            nan = np.full(self.transcription.n_w, np.nan)
            return SolveResult(nan, nan, np.zeros(0), False, f"backend error: {exc}", 0, 0.0)

    def _prepare(self, guess: Guess) -> None:
        """The preparation of a split backend; an error in it leaves nothing prepared, which
        makes the feedback fail (and the step fall back)."""
        with contextlib.suppress(RuntimeError, ArithmeticError, np.linalg.LinAlgError):
            self.backend.prepare(self._p, guess)

    def _warm_guess(self, q: np.ndarray, t: float) -> Guess:
        """The last solution shifted to time ``t`` (by the whole samples since it was found),
        or, without one, the robot held where it is (a cold start)."""
        tr = self.transcription
        stages = round((t - self._guess_t) / self.problem.Ts)
        if self._guess is None or not 0 <= stages <= self.problem.horizon:
            return Guess(tr.hold(q, self._theta, self._last_v))
        index = self._shifts.get(stages)
        if index is None:
            index = self._shifts[stages] = shift_index(tr, stages)
        return shift_guess(tr, self._guess, q, self._last_v, stages, index)

    def _start_velocity(self, v0: object, name: str = "v0") -> np.ndarray:
        """``v0`` checked (finite, one per joint; errors call it ``name``) and within the
        velocity limits; 0 if None."""
        robot = self.robot
        if v0 is None:
            return np.zeros(robot.n_joints)
        v0 = as_array(name, v0, (robot.n_joints,))
        return np.clip(v0, -robot.v_max, robot.v_max)


def _points_at(
    problem: Problem, codegen: CodegenOptions | None
) -> tuple[cs.Function, CodegenEntry | None]:
    """``q -> P (3 × nR)``: every test point's world position [m]; on generated C when
    ``codegen`` is given (compiled once, cached on disk: 0.1 s the first time; then the
    guard's 38 configurations take 11 µs instead of 35, the same values), with its C entry
    point (else ``None``)."""
    robot, points = problem.robot, problem.test_points
    q = cs.SX.sym("q", robot.n_joints)
    frames = robot.link_frames_sym(q)
    cols = []
    for tp in points:
        T = frames[robot.link_index(tp.link)]
        cols.append(T[:3, :3] @ cs.DM(tp.offset) + T[:3, 3])
    P = cs.horzcat(*cols) if cols else cs.SX(3, 0)
    fun = cs.Function("test_points", [q], [P])
    if codegen is None:
        return fun, None
    lib = compile_library(fun.name(), [fun], codegen)
    return lib.functions[fun.name()], codegen_entry(lib.path, fun.name())


def _clip(x: float, lo: float, hi: float) -> float:
    """``float(np.clip(x, lo, hi))`` of a finite number, without NumPy's ~3 µs on a scalar."""
    return float(min(max(x, lo), hi))


def as_pose(value: object) -> Pose:
    """A :class:`Pose` from a Pose or a 4×4 matrix."""
    return value if isinstance(value, Pose) else Pose.from_matrix(as_array("pose", value, (4, 4)))


def _mapping(options: object) -> bool:
    """``solver_options`` is absent or a mapping (anything else is the backend's to reject)."""
    return options is None or isinstance(options, Mapping)
