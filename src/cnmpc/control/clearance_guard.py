"""A last check of each command against the obstacles, in the constraint modes, and against
self-collision (whenever the OCP has it) and the scene's primitives (constraint modes).

The soft constraints (37) are exact only while their slack weight exceeds the constraints'
multipliers. With large pose weights and a far target it may not, and the optimum then cuts
into a minimum distance to reduce the pose error (seen in the campaign: docs/reliability.md).
The guard makes "no test point enters a minimum distance during the next sample" hold anyway:
it scales the command down, ``v ← v(α)`` with the largest α ∈ [0, 1] found by bisection, so
that no pair of test point and obstacle point that is clear now is inside at any checked
instant of the sample, and the total depth of the pairs that are inside now does not grow
(escaping may take one of them deeper for a step while the others leave).

The instants checked are those of the motion the robot will really make: with a servo stream,
the jerk-limited ramp from the last command to the new one, sampled along the sample (not only
its end). The family ``v(α)`` is ``α·v`` kept within the acceleration limits around the last
command, so ``α = 0`` is the hardest braking the limits allow. For static obstacles and a robot
at rest, ``α = 0`` (standing still) is always admissible. When even ``α = 0`` is not (a moving
obstacle closes in, the robot cannot brake in time, or a real robot's tracking error took it a
millimetre further than planned), the guard takes, among :data:`LAST_RESORT` scales, the one
whose motion breaks the rule least (:func:`rule_excess`), the largest on a tie. So a stale
fallback plan that would drive on into a table is braked (measured on MuJoCo: it went 106 mm
inside d_min when the command was left unscaled), and an evasive command that does better
than braking is kept.

The rule holds for the stream as sent. A plant that ends nearer than the stream took it (a
real servo, MuJoCo's arm) eats the room the rule left, so every clearance is checked less a
``margin``: the caller's (the shortfalls of the last steps, fading) or, when it passes where
the last command should have taken the robot (``expected``), the shortfall measured now
(:func:`tracking_shortfall`) if that is larger. Measured in the same kinematics call as the
rest of the check: apart, it cost 40 µs a step.

The usual step, every pair clear now and along the unscaled command's motion, is decided by
one call into C (:func:`~cnmpc.ocp.point_distances.guard_first_clear`) on the same numbers,
the same margin to the bit; anything else (a pair inside, moving points, no compiler) goes
through the NumPy checks. On fixed-pose-obstacles that took a step from 0.198 to 0.179 ms,
and with a 1000-point cloud the guard from 144 to 73 µs (docs/solvers-history.md). When every pair
is clear now, the bisection's scales can be decided by the controller's compiled chain too
(``check``); the controller then runs the bisection by it alone (:func:`scale_by_check`),
without the NumPy checks.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from cnmpc.control import point_screen
from cnmpc.ocp import point_distances
from cnmpc.ocp.obstacles import Obstacles
from cnmpc.ocp.point_distances import pair_clearances

BISECTIONS = 12  # α to within 2.4e-4 of the largest admissible scale
TOLERANCE = 1e-6  # [m] solver tolerance: active constraints end ~1e-9 m inside d_min
#: The scales compared when none keeps the rule (α = 0 included: the hardest braking).
LAST_RESORT = (0.0, 0.25, 0.5, 0.75, 1.0)

#: ``Q (m, n) -> (m, nR, 3)``: world positions of the test points [m] at m configurations.
Positions = Callable[[np.ndarray], np.ndarray]
#: ``v -> (τ (m,) [s], Q (m, n))``: the configurations the robot passes through during the next
#: sample when commanded ``v``, at instants τ ∈ (0, Ts] after its start.
Motion = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
#: ``α -> v``: the command scaled by α ∈ [0, 1] (α = 1: unchanged).
Family = Callable[[float], np.ndarray]
#: ``Q (m, n) -> (m, k)``: clearances [m] of static pairs at m configurations (robot sphere
#: pairs, spheres and primitives).
Clearances = Callable[[np.ndarray], np.ndarray]
#: ``v -> bool``: whether the motion that the command v starts keeps every pair clear, now and
#: at each instant along it (less the margin; :func:`guard_velocity`'s ``check``).
Check = Callable[[np.ndarray], bool]


class Guarded(NamedTuple):
    """A guarded command.

    Attributes:
        v: the command [rad/s or m/s], scaled.
        scale: the scale α applied, in [0, 1] (1.0: unchanged).
        margin: the room kept for the plant's tracking [m] (the larger of the caller's and
            the shortfall measured now).
    """

    v: np.ndarray
    scale: float
    margin: float


def tracking_shortfall(expected: np.ndarray | None, now: np.ndarray) -> float:
    """How much closer [m] than expected the robot (or an obstacle) came: the largest
    ``expected − now`` over the pairs, 0.0 if none came closer or the pairs differ (another
    number of obstacle points)."""
    if expected is None or expected.shape != now.shape or not now.size:
        return 0.0
    return float(max(np.max(expected - now), 0.0))


def rule_excess(after: np.ndarray, clear: np.ndarray, depth_max: float) -> float:
    """How far clearances ``after`` (m instants, K pairs) [m] break the guard's rule, at the
    worst instant: the depths by which pairs ``clear`` now go beyond :data:`TOLERANCE` inside,
    plus the growth of the others' total depth beyond ``depth_max`` [m]; 0.0 if kept."""
    entered = np.maximum(-after[:, clear] - TOLERANCE, 0.0).sum(axis=-1)
    depth = np.maximum(-after[:, ~clear], 0.0).sum(axis=-1)
    return float(np.max(entered + np.maximum(depth - depth_max, 0.0), initial=0.0))


def held_motion(q: np.ndarray, Ts: float) -> Motion:
    """The motion of a velocity held over the sample, checked at its end only."""

    def motion(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.array([Ts]), (q + Ts * v)[None, :]

    return motion


def guard_velocity(
    positions: Positions,
    d_min: np.ndarray,
    obstacles: Obstacles,
    q: np.ndarray,
    v: np.ndarray,
    Ts: float,
    *,
    motion: Motion | None = None,
    family: Family | None = None,
    extra: Clearances | None = None,
    margin: float = 0.0,
    expected: np.ndarray | None = None,
    check: Check | None = None,
) -> Guarded:
    """The command scaled so that no test point enters (or goes deeper into) a minimum
    distance during one sample of ``Ts`` [s], with the scale α applied and the margin kept.

    Args:
        positions: test-point positions at configurations, ``Q (m, n) -> (m, nR, 3)`` [m].
        d_min: their minimum distances (nR,) [m].
        obstacles: obstacle points now (with velocities, if known).
        q, v: measured configuration and the command [rad or m, rad/s or m/s].
        Ts: sample time [s].
        motion: the configurations passed through when commanded a velocity; default the
            velocity held over the sample, checked at its end.
        family: the command for a scale α, ``v`` itself at α = 1 (the controller's clamp
            of ``α·v`` is, for a clamped ``v``); default ``α·v``.
        extra: clearances of further static pairs at configurations (sphere pairs of the
            robot, spheres against scene primitives); the same rule holds for them, together
            with the points.
        margin: room [m] kept for the plant's tracking: every clearance is checked less this
            (:func:`tracking_shortfall` of the last steps; 0 for a plant that follows the
            stream exactly). A pair nearer than it counts as inside: it may not come nearer.
        expected: the configuration [rad or m] the last command should have taken the robot
            to by now (``None``: not known); the margin is at least how much nearer than
            there any pair is at ``q``, against the same obstacles.
        check: whether a command's motion keeps every pair clear now and along it, on the
            same numbers and so with the same decision as the checks here (the controller's
            compiled chain, :mod:`cnmpc.control.guard_first`, given the same ``margin`` and
            ``expected``). When every pair is clear now, that is the rule, and the bisection
            asks it for each scale, without the checks' NumPy set-up: fixed-pose-obstacles'
            guarded step took half the time (docs/solvers-history.md, session 20).
    """
    use_points = len(obstacles) > 0 and len(d_min) > 0
    if not use_points and extra is None:
        return Guarded(v, 1.0, margin)
    motion = motion or held_motion(q, Ts)
    family = family or (lambda alpha: alpha * v)

    # Now, where the robot was expected and the unscaled command's motion in one kinematics
    # call; the points' clearances now set which of them the checks need
    # (control/point_screen.py).
    tau_1, Q_1 = motion(v)  # family(1.0) is v itself
    batch = _batch(positions, d_min, obstacles, extra, q, Q_1, expected)
    quick = _clear_first(batch, d_min, obstacles, margin)
    if quick is not None:  # the usual step: every pair clear now and along the motion
        return Guarded(v, 1.0, quick)
    checks = _Checks(positions, d_min, obstacles, extra, margin, tau_1, batch)
    margin, now, clear = checks.margin, checks.now, checks.now >= 0.0
    depth_now = 0.0 if clear.all() else -now[~clear].sum()
    # Pairs inside by no more than TOLERANCE in total stay within it: with "no deeper than now
    # plus TOLERANCE" a pair held at a boundary crept 1 µm per step (Panda campaign scenes,
    # docs/collision.md). Deeper ones keep TOLERANCE of slack on their total.
    depth_max = depth_now + TOLERANCE if depth_now > TOLERANCE else TOLERANCE

    def within(after: np.ndarray, clear: np.ndarray) -> bool:
        """Whether clearances (m, K) [m] along a motion keep the rule (``clear``: the pairs
        clear now, (K,))."""
        if clear.all():  # the usual case, in one pass: no depth now to keep from growing
            return bool(after.min(initial=np.inf) >= -TOLERANCE)
        if np.any(after[:, clear] < -TOLERANCE):
            return False
        depth = np.maximum(-after[:, ~clear], 0.0).sum(axis=-1)
        return bool(np.all(depth <= depth_max))

    fast = check is not None and bool(clear.all())

    def admissible(alpha: float) -> bool:
        u = family(alpha)
        if fast and check is not None:
            return check(u)
        return within(*checks.along(*motion(u)))

    if within(*checks.first):
        return Guarded(v, 1.0, margin)
    if fast and check is not None:
        scaled = scale_by_check(family, check, margin)
        if scaled is not None:
            return scaled
    if not admissible(0.0):  # no scale keeps the rule: the one that breaks it least
        excess = [rule_excess(*checks.along(*motion(family(a))), depth_max) for a in LAST_RESORT]
        best = max(range(len(LAST_RESORT)), key=lambda i: (-excess[i], LAST_RESORT[i]))
        alpha = LAST_RESORT[best]
        return Guarded(v, 1.0, margin) if alpha == 1.0 else Guarded(family(alpha), alpha, margin)
    lo, hi = 0.0, 1.0
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if admissible(mid) else (lo, mid)
    return Guarded(family(lo), lo, margin)


def scale_by_check(family: Family, check: Check, margin: float) -> Guarded | None:
    """:func:`guard_velocity`'s scale when every pair is clear now and the unscaled command's
    motion is not, by ``check`` alone: the same bisection on ``family`` (α → command), the
    margin [m] the caller's check kept. ``None`` when not even the hardest braking (α = 0) is
    admissible: then :func:`guard_velocity` chooses among :data:`LAST_RESORT` with its own
    checks. The controller calls it straight after its compiled first check, without the
    NumPy checks' set-up (a third of a guarded step on panda-self-collision)."""
    if not check(family(0.0)):
        return None
    lo, hi = 0.0, 1.0
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if check(family(mid)) else (lo, mid)
    return Guarded(family(lo), lo, margin)


class _Batch(NamedTuple):
    """The configurations the guard checks first and their kinematics, in one call.

    Attributes:
        Q: now, where the robot was expected (if known), then the unscaled motion's (c, n).
        h: rows before the motion's (1, or 2 with the expected configuration).
        P: the test points at Q (c, nR, 3) [m], or ``None`` without obstacle points.
        E: the extra pairs' clearances at Q (c, k) [m].
    """

    Q: np.ndarray
    h: int
    P: np.ndarray | None
    E: np.ndarray


def _batch(
    positions: Positions,
    d_min: np.ndarray,
    obstacles: Obstacles,
    extra: Clearances | None,
    q: np.ndarray,
    Q_1: np.ndarray,
    expected: np.ndarray | None,
) -> _Batch:
    """Now, where expected and the motion Q_1, with their test points and extra clearances."""
    head = (q[None, :],) if expected is None else (q[None, :], expected[None, :])
    Q = np.concatenate([*head, Q_1])
    points = len(obstacles) > 0 and len(d_min) > 0
    return _Batch(Q, len(head), positions(Q) if points else None, _raw_extra(extra, Q))


def _clear_first(
    batch: _Batch, d_min: np.ndarray, obstacles: Obstacles, margin: float
) -> float | None:
    """The margin if every pair is clear now and along the unscaled motion (the usual step),
    from one call into C (``point_distances.guard_first_clear``) with the numbers
    :class:`_Checks` and ``within`` compute; ``None`` if not, and where that call does not
    apply: moving obstacle points (``control/guard_first.py`` takes them), or no compiler.
    Then :class:`_Checks` decides. A dense cloud goes to C too: there, as the screen does, only the pairs that the
    motion's travel could take inside are differenced along it."""
    if batch.P is not None and obstacles.velocities is not None:
        return None
    if point_distances.library() is None:
        return None
    return point_distances.guard_first_clear(
        batch.P, d_min, obstacles.points, batch.E, batch.h, TOLERANCE, margin
    )


def _pairs(P: np.ndarray, d_min: np.ndarray, points: np.ndarray) -> np.ndarray:
    """The pairs' clearances, in C whenever it is built (whatever their number): the same bits
    as the checks in C (``_clear_first``, ``control/guard_first.py``), whose decisions and
    margins they must reproduce."""
    return pair_clearances(P, d_min, points, c_from=0)


def _raw_extra(extra: Clearances | None, Q: np.ndarray) -> np.ndarray:
    """The extra pairs' clearances (m, k) [m] at configurations Q (m, n); (m, 0) without
    them."""
    if extra is None:
        return np.zeros((len(Q), 0))
    return np.asarray(extra(Q), dtype=float).reshape(len(Q), -1)


#: A screen's reach is the travel it was built for times this (plus REACH_PAD): the scaled
#: commands of the bisection then mostly fit in the first one built for them.
REACH_GROWTH = 1.5
REACH_PAD = 1e-3  # [m]


class _Checks:
    """The guard's clearances (less the margin) along motions, of the pairs that can matter:
    obstacle points outside the current :class:`~cnmpc.control.point_screen.Screen` are
    clear and stay clear, so leaving them out changes no check. A motion that travels further
    than the screen holds for gets a new, wider one."""

    def __init__(
        self,
        positions: Positions,
        d_min: np.ndarray,
        obstacles: Obstacles,
        extra: Clearances | None,
        margin: float,
        tau_1: np.ndarray,
        batch: _Batch,
    ) -> None:
        self._positions, self._d_min, self._obstacles = positions, d_min, obstacles
        self._extra = extra
        self._points = len(obstacles) > 0 and len(d_min) > 0
        Q, h, P, E = batch  # now, where expected (if known), then the motion's
        n_pairs = len(d_min) * len(obstacles) if self._points else 0
        # Few static points: every pair, now and along the motion, in one call.
        whole = (
            self._points
            and obstacles.velocities is None
            and len(obstacles) < point_screen.SCREEN_FROM
        )
        if whole:
            pairs = _pairs(P, d_min, obstacles.points).reshape(len(Q), -1)
        elif self._points:
            pairs = _pairs(P[:h], d_min, obstacles.points).reshape(h, -1)
        else:
            pairs = np.zeros((h, 0))
        # Rows: now, expected, (whole: the motion's); the points' pairs, then the extra ones.
        C = pairs if not E.shape[1] else np.concatenate([pairs, E[: len(pairs)]], axis=1)
        if h == 2:  # the tracking's shortfall now, against where the robot was expected
            margin = max(margin, tracking_shortfall(C[1], C[0]))
        if margin:
            C = C - margin
        self.margin = margin
        self.now = C[0]
        self._clear = self.now >= 0.0
        self._clear_extra = self._clear[n_pairs:]
        if self._points:
            self._p0 = P[0]
            self._pairs_now = C[0, :n_pairs].reshape(len(d_min), -1)  # (nR, m)
            vel = obstacles.velocities
            self._speed = np.zeros(len(obstacles)) if vel is None else np.linalg.norm(vel, axis=1)
        self._screen: point_screen.Screen | None = None
        #: (clearances, pairs clear now) along the unscaled command's motion.
        if whole:
            self.first = C[h:], self._clear
        else:
            self.first = self._along(tau_1, None if P is None else P[h:], E[h:] - margin)

    def along(self, tau: np.ndarray, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Clearances (m, K') [m] at the instants τ (m,) [s] and configurations Q (m, n) of
        the pairs that can matter, and which of them are clear now (K',)."""
        P = self._positions(Q) if self._points else None
        return self._along(tau, P, self._raw_extra(Q) - self.margin)

    def _along(
        self, tau: np.ndarray, P: np.ndarray | None, E: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`along` from the test points' positions P (m, nR, 3) [m] (``None``: no
        points to check) and the extra pairs' clearances E (m, k) [m]."""
        if P is None:
            return E, self._clear
        obs = self._obstacles
        # Few points: all of them (the screen would cost more than it leaves out).
        keep = slice(None) if len(obs) < point_screen.SCREEN_FROM else self._widened(tau, P).keep
        later = obs.points[keep]  # (k, 3): the same at every instant
        if obs.velocities is not None:
            later = later[None] + tau[:, None, None] * obs.velocities[keep][None]
        pairs = _pairs(P, self._d_min, later).reshape(len(tau), -1)
        pairs -= self.margin
        return np.concatenate([pairs, E], axis=1), self._clear

    def _widened(self, tau: np.ndarray, P: np.ndarray) -> point_screen.Screen:
        """The screen, widened if the motion at τ with test points at P goes beyond it."""
        reach = point_screen.travel(P, self._p0)
        drift = float(tau.max(initial=0.0)) * self._speed
        s = self._screen
        if s is None or not point_screen.holds(s, reach, drift):
            if s is not None:  # wider than both motions
                reach, drift = np.maximum(reach, s.reach), np.maximum(drift, s.drift)
            s = self._screen = point_screen.screen(
                self._pairs_now, REACH_GROWTH * reach + REACH_PAD, REACH_GROWTH * drift
            )
            clear_points = self._pairs_now[:, s.keep] >= 0.0
            self._clear = np.concatenate([clear_points.reshape(-1), self._clear_extra])
        return s

    def _raw_extra(self, Q: np.ndarray) -> np.ndarray:
        """The extra pairs' clearances (m, k) [m]; (m, 0) without them."""
        return _raw_extra(self._extra, Q)
