"""One stage-ordered multiple-shooting transcription of a :class:`Problem`, shared by every
solver backend.

Variables ``w = [x_0, u_0, x_1, u_1, …, u_{N−1}, x_N]`` with, per stage,

* state ``x_k = (q_k, v_{k−1}, θ_k, σ_k)``: joints; the velocity commanded in the stage
  before (``v_{−1}``: the command last sent); the path parameter (path tasks); the obstacle
  constraint slack (constraint modes);
* input ``u_k = (Δv_k, v_θ,k, s_k)``: the velocity change, so that the stage's velocity is
  ``v_k = v_{k−1} + Δv_k`` and ``x_{k+1} = (q_k + Ts·(v_{k−1} + v_k)/2, v_k, θ_k + Ts·v_θ,k,
  s_k)``.

The joints move as the servo stream moves them (:mod:`cnmpc.servo`): each command is reached
by a jerk-limited ramp that takes exactly one sample and is point-symmetric about its middle,
so a sample covers ``Ts·(v_{k−1} + v_k)/2`` exactly; the paper's (8), ``q_k + Ts·v_k``, is the
same model for a velocity that jumps at the sample instants.

Acceleration limits are then bounds, ``|Δv_k| ≤ Δv_max`` with ``Δv_max`` the change a
jerk-limited ramp completes within one sample (:func:`cnmpc.servo.max_velocity_change`),
tightened to ``PLAN_DV_FRACTION·Δv_max`` for k ≥ 1 so that each plan leaves the next step
room to brake (constraint tightening), and velocity limits are bounds on the states ``v_k``
(k ≥ 1): every constraint of the paper stays on one stage, and the velocity cost ``Qv`` and
the acceleration cost ``Qa`` act on one block each (the Gauss–Newton Hessian stays block
diagonal).

``x_0`` is pinned to the measurement and the last command by equal bounds. Constraints come
in the order of the structure-exploiting solvers, which every backend uses as is (no
permutation):

    g = [dyn_0, dyn_1, P_1, dyn_2, P_2, …, dyn_{N−1}, P_{N−1}, P_N]

with ``dyn_k = x_{k+1} − f(x_k, u_k)`` (nx rows) and ``P_j`` the path constraints on x_j
(obstacles, eq. 37; none on the pinned x_0). That is, per stage k its dynamics and then the
constraints on (x_k, u_k), the terminal ones last: the form fatrop's
``structure_detection="auto"`` recognises and CasADi's HPIPM interface requires
(``[gap_0, lincon_0, gap_1, lincon_1, …, lincon_N]``; HPIPM's gaps are ``A x + B u − x_{k+1}``,
so the RTI backend negates the dynamics rows; fatrop needs this sign, its solve raises with the
dynamics rows negated). ``dyn_rows`` and ``path_rows`` give the rows of each block.

The cost is ``‖r(w, p)‖² + lᵀw``: every term is a named, weighted residual (crocoddyl's
idea), so IPOPT sees the exact cost and a Gauss–Newton method sees ``2JᵀJ`` without
approximating anything but curvature. ``l`` holds the exact-penalty weight of the slacks.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as cs
import numpy as np

from cnmpc.ocp.barrier import barrier_residual
from cnmpc.ocp.collision_bodies import SphereClearances
from cnmpc.ocp.collision_slots import CollisionSlots, collision_slots
from cnmpc.ocp.obstacles import Obstacles, write_slots
from cnmpc.ocp.problem import Problem
from cnmpc.servo.ramp import max_velocity_change
from cnmpc.tasks.pose import Pose
from cnmpc.tasks.pose_error import N_RESIDUAL, pose_residual, residual_weights

FAR_AWAY = 1e3  # [m] where unused obstacle slots are parked
#: Stages k ≥ 1 plan velocity changes of at most this fraction of ``dv_max``; only stage 0,
#: the command, may use all of it. Without the margin an optimum that brakes as hard as
#: allowed onto a joint limit leaves the next step a feasible set of width ~1e-4 rad, where
#: IPOPT needs hundreds of iterations (seen on fixed-pose).
PLAN_DV_FRACTION = 0.9
BRAKE_SLACK = 1e-6  # [rad or m] keeps a relaxed joint bound off the return trajectory itself
SLACK_QUADRATIC = 1.0  # small quadratic slack weight, keeps the QP Hessian positive definite


@dataclass(frozen=True, eq=False)
class ParamLayout:
    """Where each parameter lives in ``p``."""

    home: slice
    refs: slice  # N × 12 reference poses (reference tasks); empty for paths
    obstacles: slice  # nR × K × 7 (position, velocity, active ∈ {0, 1})
    n_points: int
    slots: int
    collision: slice  # self-collision and scene slots (ocp/collision_slots.py)
    #: t_1..t_N = Ts, 2·Ts, …, N·Ts [s], the stages' times for the obstacles' prediction
    #: (obstacle tasks; empty otherwise). Parameters rather than constants, so that every inner
    #: stage is one and the same Function of its own variables and parameters (compiled once,
    #: solvers/rti/stage_map.py); :meth:`Transcription.pack_params` writes them.
    times: slice

    @property
    def size(self) -> int:
        return max(self.obstacles.stop, self.collision.stop, self.times.stop)


@dataclass(frozen=True, eq=False)
class StageLayout:
    """Where each part of a stage's state and input lives (offsets inside x_k and u_k).

    Attributes:
        q, v: joints q_k and the previous stage's velocity v_{k−1} in x_k.
        theta: θ_k in x_k (path tasks), else ``None``.
        slack: σ_k in x_k (constraint modes), else ``None``.
        dv: the velocity change Δv_k in u_k.
        v_theta: v_θ,k in u_k (path tasks), else ``None``.
        slack_input: s_k in u_k (constraint modes), else ``None``.
    """

    q: slice
    v: slice
    theta: int | None
    slack: int | None
    dv: slice
    v_theta: int | None
    slack_input: int | None


def stage_layout(n: int, path: bool, slack: bool) -> StageLayout:
    """The stage layout for n joints, with a path parameter and/or a slack."""
    theta = 2 * n if path else None
    return StageLayout(
        q=slice(0, n),
        v=slice(n, 2 * n),
        theta=theta,
        slack=2 * n + int(path) if slack else None,
        dv=slice(0, n),
        v_theta=n if path else None,
        slack_input=n + int(path) if slack else None,
    )


@dataclass(frozen=True, eq=False)
class Transcription:
    """The NLP ``min ‖r‖² + lᵀw  s.t.  lbg ≤ g ≤ ubg,  lbw ≤ w ≤ ubw`` of a problem.

    Attributes:
        problem: what was transcribed.
        w, p: decision variables and parameters (SX column vectors).
        residual: stacked weighted residuals r(w, p).
        linear_cost: l, shape (len(w),).
        g, lbg, ubg: stage-ordered constraints and their bounds, in the order
            ``[dyn_0, dyn_1, P_1, …, dyn_{N−1}, P_{N−1}, P_N]`` (see the module docstring).
        x_idx, u_idx: indices of x_k (k = 0..N) and u_k (k = 0..N−1) in w.
        dyn_rows: rows of g of the dynamics ``x_{k+1} − f(x_k, u_k)`` of stage k (k = 0..N−1).
        path_rows: rows of g of the path constraints on x_j (j = 0..N; empty for j = 0).
        terms: name → residual rows, for reporting cost terms.
        residual_stages: the stage of each residual row (len(residual),): k for the terms
            on u_k, j for those on x_j.
        params: layout of p.
        stage: where q, v, θ and the slack sit in x_k and u_k.
        dv_max: the largest velocity change per stage (n,) [rad/s or m/s].
        collision: the self-collision and scene slots, or ``None``.
    """

    problem: Problem
    w: cs.SX
    p: cs.SX
    residual: cs.SX
    linear_cost: np.ndarray
    g: cs.SX
    lbg: np.ndarray
    ubg: np.ndarray
    x_idx: tuple[np.ndarray, ...]
    u_idx: tuple[np.ndarray, ...]
    dyn_rows: tuple[np.ndarray, ...]
    path_rows: tuple[np.ndarray, ...]
    terms: dict[str, np.ndarray]
    residual_stages: np.ndarray
    params: ParamLayout
    stage: StageLayout
    dv_max: np.ndarray
    collision: CollisionSlots | None = None

    # -- sizes --------------------------------------------------------------------------------
    @property
    def N(self) -> int:
        return self.problem.horizon

    @property
    def nx(self) -> int:
        return len(self.x_idx[0])

    @property
    def nu(self) -> int:
        return len(self.u_idx[0])

    @cached_property
    def n_w(self) -> int:
        return self.w.numel()  # a CasADi call (~1 µs), asked every control step

    @cached_property
    def n_g(self) -> int:
        return self.g.numel()

    @property
    def ng(self) -> tuple[int, ...]:
        """Path-constraint rows on x_j (j = 0..N), the stage sizes of structured solvers."""
        return tuple(len(rows) for rows in self.path_rows)

    @property
    def has_slack(self) -> bool:
        col = self.collision is not None and self.collision.has_constraints
        return self.problem.obstacles.mode.constraint or col

    def cost(self) -> cs.SX:
        """The scalar objective ``‖r‖² + lᵀw``."""
        return cs.sumsqr(self.residual) + cs.dot(cs.DM(self.linear_cost), self.w)

    def nlp(self) -> dict[str, cs.SX]:
        """The NLP as CasADi's ``nlpsol`` takes it."""
        return {"x": self.w, "p": self.p, "f": self.cost(), "g": self.g}

    # -- numeric data per step ----------------------------------------------------------------
    def state(self, q: np.ndarray, theta: float = 0.0, v: np.ndarray | None = None) -> np.ndarray:
        """The stage state ``x = (q, v, θ, σ = 0)``: joints [rad or m], the velocity commanded
        before [rad/s or m/s] (zero by default), the path parameter (path tasks) and a zero
        slack (constraint modes)."""
        pb = self.problem
        v = np.zeros(len(q)) if v is None else v
        return np.concatenate(
            [q, v, [theta] if pb.is_path else [], [0.0] if self.has_slack else []]
        )

    def hold(self, q: np.ndarray, theta: float = 0.0, v: np.ndarray | None = None) -> np.ndarray:
        """``w`` with every state at :meth:`state` at rest and every input zero: the robot held
        where it is, the cold-start guess; ``x_0`` carries the last command ``v`` (if any)."""
        w = np.zeros(self.n_w)
        w[self._x_stack] = self.state(q, theta)
        if v is not None:
            w[self.x_idx[0][self.stage.v]] = v
        return w

    def velocities(self, w: np.ndarray) -> np.ndarray:
        """The planned velocities ``v_0 … v_{N−1}`` (N, n) [rad/s or m/s] in ``w``."""
        return w[self._v_plan]

    @cached_property
    def _x_stack(self) -> np.ndarray:
        """Indices of x_0..x_N in w (N+1, nx)."""
        return np.stack(self.x_idx)

    @cached_property
    def _v_plan(self) -> np.ndarray:
        """Indices of v_0..v_{N−1} (in x_1..x_N) in w (N, n)."""
        return self._x_stack[1:, self.stage.v]

    def bounds(
        self, q0: np.ndarray, theta0: float = 0.0, v0: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Variable bounds for the measured ``q0``, path parameter ``theta0`` and the command
        last sent ``v0`` [rad/s or m/s] (default: at rest).

        A joint measured outside its limits (encoder noise, overshoot), or moving towards one
        faster than it can brake (after a guarded or fallback step), would make
        ``q_min ≤ q(k) ≤ q_max`` infeasible. Each side's bound is relaxed to the joint's
        return: from ``v0``, the velocity changed towards half the speed limit inwards at the
        tightened rate ``PLAN_DV_FRACTION·dv_max`` per stage. The bounds allow all of
        ``dv_max`` at stage 0, so the relaxed problem keeps an interior, and its solution
        brings the joint back inside.
        """
        # Called every control step: only the rows of x_0 and the joints depend on it.
        lbw, ubw, qi = self.bounds_template
        lbw, ubw = lbw.copy(), ubw.copy()
        robot, st = self.problem.robot, self.stage
        v0 = np.zeros(robot.n_joints) if v0 is None else v0
        x0 = self.x_idx[0]
        lbw[qi[0]] = ubw[qi[0]] = q0
        lbw[x0[st.v]] = ubw[x0[st.v]] = v0
        if st.theta is not None:
            lbw[x0[st.theta]] = ubw[x0[st.theta]] = theta0
        inward, outward = self._return(q0, v0, self._half_speeds)  # towards +v_max/2, −v_max/2
        lbw[qi[1:]] = np.minimum(robot.q_min, inward - BRAKE_SLACK)
        ubw[qi[1:]] = np.maximum(robot.q_max, outward + BRAKE_SLACK)
        return lbw, ubw

    def _return(self, q0: np.ndarray, v0: np.ndarray, v_in: np.ndarray) -> np.ndarray:
        """Joint positions (..., N, n) of x_1..x_N when the velocity goes from ``v0`` towards
        ``v_in`` (..., 1, n) by ``PLAN_DV_FRACTION·dv_max`` per stage (the stream's ramps in
        between)."""
        # v_{−1} = v0, v_0 … v_{N−1}: v0 − clip(v0 − v_in, −a_k, a_k), a_k the change by stage k
        a = self.return_steps
        V = v0 - np.minimum(np.maximum(v0 - v_in, -a), a)
        return q0 + 0.5 * self.problem.Ts * np.cumsum(V[..., :-1, :] + V[..., 1:, :], axis=-2)

    @cached_property
    def return_steps(self) -> np.ndarray:
        """``k·PLAN_DV_FRACTION·dv_max`` for k = 0..N (N+1, n) [rad/s or m/s] (0 for v_{−1})."""
        return np.arange(self.N + 1)[:, None] * (PLAN_DV_FRACTION * self.dv_max)

    @cached_property
    def _half_speeds(self) -> np.ndarray:
        """``±v_max/2`` (2, 1, n): the inward return speeds of the lower and upper bounds."""
        half = 0.5 * self.problem.robot.v_max
        return np.stack([half, -half])[:, None, :]

    @cached_property
    def stage_times(self) -> np.ndarray:
        """``t_j = j·Ts`` for the stages j = 1..N (N,) [s]: the obstacles' prediction times."""
        return self.problem.Ts * np.arange(1, self.N + 1, dtype=float)

    @cached_property
    def bounds_template(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Bounds for q0 = 0, θ0 = 0, at rest; the joint indices of x_0..x_N (N+1, n)."""
        n = self.problem.robot.n_joints
        qi = np.stack(self.x_idx)[:, :n]
        return (*self._bounds_loop(np.zeros(n), 0.0), qi)

    def _bounds_loop(self, q0: np.ndarray, theta0: float) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`bounds`, stage by stage (builds the template)."""
        pb = self.problem
        robot = pb.robot
        lbw = np.empty(self.n_w)
        ubw = np.empty(self.n_w)
        lbw[self.x_idx[0]] = ubw[self.x_idx[0]] = self.state(q0, theta0)
        for k in range(1, self.N + 1):
            xl, xu = [robot.q_min, -robot.v_max], [robot.q_max, robot.v_max]
            if pb.is_path:
                xl.append([pb.task.theta_min])
                xu.append([pb.task.theta_max])
            if self.has_slack:
                xl.append([0.0])
                xu.append([np.inf])
            lbw[self.x_idx[k]] = np.concatenate(xl)
            ubw[self.x_idx[k]] = np.concatenate(xu)
        ul = [-self.dv_max]
        uu = [self.dv_max]
        if pb.is_path:
            ul.append([pb.v_theta_min])
            uu.append([pb.v_theta_max])
        if self.has_slack:
            ul.append([0.0])
            uu.append([np.inf])
        ul_v, uu_v = np.concatenate(ul), np.concatenate(uu)
        dv = self.stage.dv
        for k in range(self.N):
            lbw[self.u_idx[k]] = ul_v
            ubw[self.u_idx[k]] = uu_v
            if k:  # tightened: the next step's plan keeps room to brake (module docstring)
                lbw[self.u_idx[k][dv]] *= PLAN_DV_FRACTION
                ubw[self.u_idx[k][dv]] *= PLAN_DV_FRACTION
        return lbw, ubw

    def pack_params(
        self,
        out: np.ndarray,
        *,
        home: np.ndarray,
        refs: list[Pose] | None = None,
        obstacles: Obstacles | None = None,
        predicted_points: np.ndarray | None = None,
        predicted_clearances: SphereClearances | None = None,
        ref_rows: np.ndarray | None = None,
        constants: bool = True,
    ) -> np.ndarray:
        """Write the parameter vector into ``out`` (preallocated, length ``params.size``).

        Args:
            home: home configuration q_h.
            refs: reference poses for stages 1..N (reference tasks).
            ref_rows: the same, already packed by :func:`reference_row` (N, 12), instead of
                ``refs`` (the controller keeps each pose's row from step to step).
            obstacles: obstacle points now.
            predicted_points: test-point positions (h, nR, 3) over the last plan, used to pick
                each test point's nearest obstacle points.
            predicted_clearances: every sphere pair's and sphere's clearance over the last plan
                (``Bodies.clearances_along``), to pick the nearest pairs and spheres per
                primitive.
            constants: write the blocks that never change (``home``, the stage times);
                ``False`` where ``out`` holds them from an earlier call (the controller's
                usual step).
        """
        lay = self.params
        if constants:
            out[lay.home] = home
        if ref_rows is not None:
            out[lay.refs] = np.asarray(ref_rows, dtype=float).ravel()
        elif refs is not None:
            out[lay.refs] = np.concatenate([reference_row(ref) for ref in refs])
        if lay.n_points:
            obs = obstacles if obstacles is not None else Obstacles(np.zeros((0, 3)))
            slots = out[lay.obstacles].reshape(lay.n_points, lay.slots, 7)  # of a 1-D out: a view
            write_slots(slots, predicted_points, obs, self.problem.Ts, far=FAR_AWAY)
            if constants:
                out[lay.times] = self.stage_times
        if self.collision is not None:
            out[lay.collision] = self.collision.pack(out[lay.collision], predicted_clearances)
        return out


def reference_row(pose: Pose) -> np.ndarray:
    """A reference pose as its stage's parameters (12,): position [m], then the rotation
    matrix column-major (as ``cs.reshape`` reads it in :func:`transcribe`)."""
    return np.concatenate([pose.p, pose.R.T.ravel()])


def reference_rows(positions: np.ndarray, rotations: np.ndarray) -> np.ndarray:
    """:func:`reference_row` of k poses at once (k, 12), from positions (k, 3) [m] and
    rotation matrices (k, 3, 3)."""
    k = len(positions)
    return np.concatenate([positions, np.swapaxes(rotations, 1, 2).reshape(k, 9)], axis=1)


def transcribe(problem: Problem) -> Transcription:
    """Build the NLP of ``problem`` symbolically, once."""
    pb = problem
    robot = pb.robot
    n, N, Ts = robot.n_joints, pb.horizon, pb.Ts
    wts = pb.weights
    K = pb.obstacles.slots
    points = pb.test_points if pb.obstacles.mode.value != "none" and K else ()
    n_r = len(points)
    path = pb.task if pb.is_path else None
    slots = collision_slots(pb)
    slack = pb.obstacles.mode.constraint or (slots is not None and slots.has_constraints)

    # Parameters.
    p_home = cs.SX.sym("q_home", n)
    p_refs = cs.SX.sym("refs", N_RESIDUAL * N) if path is None else cs.SX(0, 1)
    p_obs = cs.SX.sym("obstacles", n_r * K * 7)
    p_col = cs.SX.sym("collision", slots.size if slots is not None else 0)
    p_times = cs.SX.sym("stage_times", N if n_r else 0)
    p = cs.vertcat(p_home, p_refs, p_obs, p_col, p_times)
    obs_end = n + p_refs.numel() + p_obs.numel()
    col_end = obs_end + p_col.numel()
    lay = ParamLayout(
        home=slice(0, n),
        refs=slice(n, n + p_refs.numel()),
        obstacles=slice(n + p_refs.numel(), obs_end),
        n_points=n_r,
        slots=K,
        collision=slice(obs_end, col_end),
        times=slice(col_end, p.numel()),
    )
    obs = cs.reshape(p_obs, 7, n_r * K) if n_r else None  # column (i*K + j)

    # Variables, stage by stage.
    st = stage_layout(n, path is not None, slack)
    nx = 2 * n + (1 if path else 0) + (1 if slack else 0)
    nu = n + (1 if path else 0) + (1 if slack else 0)
    dv_max = max_velocity_change(robot.a_max, robot.j_max, Ts)
    xs = [cs.SX.sym(f"x{k}", nx) for k in range(N + 1)]
    us = [cs.SX.sym(f"u{k}", nu) for k in range(N)]
    w_parts, x_idx, u_idx, offset = [], [], [], 0
    for k in range(N + 1):
        w_parts.append(xs[k])
        x_idx.append(np.arange(offset, offset + nx))
        offset += nx
        if k < N:
            w_parts.append(us[k])
            u_idx.append(np.arange(offset, offset + nu))
            offset += nu
    w = cs.vertcat(*w_parts)

    q_sym = cs.SX.sym("q", n)
    frames = cs.Function("frames", [q_sym], robot.link_frames_sym(q_sym))
    point_links = [robot.link_index(tp.link) for tp in points]

    terms: dict[str, list[cs.SX]] = {}
    term_stages: dict[str, list[int]] = {}

    def add(name: str, weight: np.ndarray | float, r: cs.SX, stage: int) -> None:
        sw = np.sqrt(np.broadcast_to(np.asarray(weight, dtype=float), (r.numel(),)))
        if np.any(sw > 0):
            terms.setdefault(name, []).append(cs.DM(sw) * r)
            term_stages.setdefault(name, []).extend([stage] * r.numel())

    Qv, Qa, Qq, Rq = (wts.per_joint(k, n) for k in ("Qv", "Qa", "Qq", "Rq"))
    Qe, Re = residual_weights(wts.pose("Qe")), residual_weights(wts.pose("Re"))
    q_vth, q_th, r_th, r_O = (wts.scalar(k) for k in ("q_vtheta", "q_theta", "r_theta", "r_O"))
    margin = pb.obstacles.barrier_margin

    # (g, lbg, ubg) blocks: dyn[k] the dynamics of stage k, on_x[j − 1] the path constraints
    # on x_j (j = 1..N); placed in the solvers' order below.
    dyn: list[tuple[cs.SX, np.ndarray, np.ndarray]] = []
    on_x: list[tuple[cs.SX, np.ndarray, np.ndarray]] = []
    lin = np.zeros(offset)
    for k in range(N):
        u, xk = us[k], xs[k]
        add("acceleration", Qa, u[st.dv], k)
        if path:
            add("path_speed", q_vth, u[st.v_theta], k)
        # Dynamics of stage k: v_k = v_{k−1} + Δv_k, reached by the stream's symmetric ramp.
        v_k = xk[st.v] + u[st.dv]
        nxt = [xk[st.q] + 0.5 * Ts * (xk[st.v] + v_k), v_k]
        if path:
            nxt.append(xk[st.theta] + Ts * u[st.v_theta])
        if slack:
            nxt.append(u[st.slack_input])
        dyn.append((xs[k + 1] - cs.vertcat(*nxt), np.zeros(nx), np.zeros(nx)))

        # Stage k+1: costs and path constraints on x_{k+1}.
        j = k + 1
        x = xs[j]
        q = x[st.q]
        add("velocity", Qv, x[st.v], j)  # v_k, the velocity of stage k
        fr = frames(q)
        ee = fr[-1]
        if path:
            p_d, R_d = path.pose_sym(x[st.theta])
        else:
            ref = p_refs[N_RESIDUAL * k : N_RESIDUAL * (k + 1)]
            p_d, R_d = ref[:3], cs.reshape(ref[3:], 3, 3)
        e = pose_residual(ee[:3, 3], ee[:3, :3], p_d, R_d)
        add("posture", Qq, q - p_home, j)
        add("pose", Qe, e, j)
        if path:
            add("path_progress", q_th, x[st.theta] - path.theta_max, j)
        if j == N:
            add("terminal_posture", Rq, q - p_home, j)
            add("terminal_pose", Re, e, j)
            if path:
                add("terminal_path_progress", r_th, x[st.theta] - path.theta_max, j)
        cons = []
        for i, tp in enumerate(points):
            T = fr[point_links[i]]
            pr = T[:3, :3] @ cs.DM(tp.offset) + T[:3, 3]
            for jj in range(K):
                col = obs[:, i * K + jj]
                o = col[0:3] + p_times[k] * col[3:6]  # t_j = j·Ts
                s = cs.sumsqr(pr - o) - tp.d_min**2
                if pb.obstacles.mode.cost:
                    r = col[6] * barrier_residual(
                        s, tp.c, margin * tp.d_min**2
                    )  # col[6]: 1 active, 0 not
                    add("obstacle", 1.0, r, j)
                    if j == N:
                        add("terminal_obstacle", r_O, r, j)
                if pb.obstacles.mode.constraint:  # the slack may exist for other rows only
                    cons.append(s + x[st.slack])
        if slots is not None:  # self-collision and scene rows of this stage (P_j)
            col_cons, col_bars = slots.stage_rows(fr, p_col)
            cons.extend(c + x[st.slack] for c in col_cons)
            for r in col_bars:
                add("collision", 1.0, r, j)
        if slack:
            add("slack", SLACK_QUADRATIC, x[st.slack], j)
            lin[x_idx[j][st.slack]] = pb.obstacles.slack_weight
        g_x = cs.vertcat(*cons) if cons else cs.SX(0, 1)
        on_x.append((g_x, np.zeros(len(cons)), np.full(len(cons), np.inf)))

    # fatrop's / HPIPM's order: dyn_0; dyn_k, P_k for k = 1..N−1; P_N (none on the pinned x_0).
    g_parts, lbg, ubg = [], [], []
    dyn_rows: list[np.ndarray] = []
    path_rows: list[np.ndarray] = [np.arange(0)]

    def place(block: tuple[cs.SX, np.ndarray, np.ndarray], rows: list[np.ndarray]) -> None:
        start = sum(len(lo) for lo in lbg)
        rows.append(np.arange(start, start + len(block[1])))
        g_parts.append(block[0])
        lbg.append(block[1])
        ubg.append(block[2])

    place(dyn[0], dyn_rows)
    for k in range(1, N):
        place(dyn[k], dyn_rows)
        place(on_x[k - 1], path_rows)
    place(on_x[N - 1], path_rows)

    rows, residual, start = {}, [], 0
    for name, parts in terms.items():
        r = cs.vertcat(*parts)
        rows[name] = np.arange(start, start + r.numel())
        start += r.numel()
        residual.append(r)
    residual_stages = np.array([k for name in terms for k in term_stages[name]], dtype=int)
    return Transcription(
        problem=pb,
        w=w,
        p=p,
        residual=cs.vertcat(*residual),
        linear_cost=lin,
        g=cs.vertcat(*g_parts),
        lbg=np.concatenate(lbg),
        ubg=np.concatenate(ubg),
        x_idx=tuple(x_idx),
        u_idx=tuple(u_idx),
        dyn_rows=tuple(dyn_rows),
        path_rows=tuple(path_rows),
        terms=rows,
        residual_stages=residual_stages,
        params=lay,
        stage=st,
        dv_max=dv_max,
        collision=slots,
    )
