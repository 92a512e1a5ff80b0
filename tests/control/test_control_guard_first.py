"""The guard's usual step in C (every pair clear now and along the unscaled motion) decides as
the NumPy checks do, with the same margin to the bit: static points and extra clearances,
with and without the expected configuration, few points and clouds, near the boundaries; it
leaves moving points to the NumPy checks."""

from __future__ import annotations

import numpy as np
import pytest

from cnmpc.control import clearance_guard as guard
from cnmpc.control import point_screen
from cnmpc.ocp import point_distances
from cnmpc.ocp.obstacles import Obstacles

pytestmark = pytest.mark.skipif(point_distances.library() is None, reason="needs a C compiler")

N_JOINTS, N_POINTS = 3, 4


def _geometry(seed: int):
    """Test points linear in q (a stand-in for the kinematics), q, a motion and obstacle points
    placed about the test points' minimum distances, so that clearances lie near 0."""
    rng = np.random.default_rng(seed)
    A = rng.normal(scale=0.3, size=(N_JOINTS, 3 * N_POINTS))
    b = rng.normal(scale=0.5, size=3 * N_POINTS)

    def positions(Q: np.ndarray) -> np.ndarray:
        return (Q @ A + b).reshape(len(Q), N_POINTS, 3)

    q = rng.normal(size=N_JOINTS)
    Q_1 = q + np.cumsum(rng.normal(scale=0.01, size=(int(rng.integers(8, 30)), N_JOINTS)), 0)
    return rng, positions, q, Q_1


def _clear_first(positions, d_min, obstacles, extra, margin, q, Q_1, expected):
    """The C check on the guard's batch (``_batch``) of these configurations."""
    batch = guard._batch(positions, d_min, obstacles, extra, q, Q_1, expected)
    return guard._clear_first(batch, d_min, obstacles, margin)


def _reference(positions, d_min, obstacles, extra, margin, q, Q_1, expected):
    """The NumPy checks' decision on the usual step: clear now and along the motion, and the
    margin they keep; on configurations, test points and extra clearances made here."""
    tau = np.linspace(0.01, 0.1, len(Q_1))
    head = [q] if expected is None else [q, expected]
    Q = np.vstack([*head, Q_1])
    P = positions(Q) if len(obstacles) else None
    E = np.zeros((len(Q), 0)) if extra is None else extra(Q)
    batch = guard._Batch(Q, len(head), P, E)
    checks = guard._Checks(positions, d_min, obstacles, extra, margin, tau, batch)
    after, clear = checks.first
    ok = bool(clear.all()) and bool(after.min(initial=np.inf) >= -guard.TOLERANCE)
    return ok, checks.margin


def _case(seed: int) -> tuple[bool, float | None, tuple[bool, float], int]:
    """One random case: whether the C check applies, its result and the NumPy checks', and
    the number of obstacle points."""
    rng, positions, q, Q_1 = _geometry(seed)
    n_obstacles = int(rng.integers(1, 13) if rng.random() < 0.75 else rng.integers(64, 300))
    margin = float(rng.choice([0.0, 1e-4, 3e-3]))
    spread = float(rng.choice([0.0, 1e-3, 2e-2]))
    pts = positions(q[None])[0][rng.integers(0, N_POINTS, n_obstacles)]
    pts = pts + rng.normal(scale=0.1, size=pts.shape)
    # Minimum distances about the nearest point's distance now, some pairs just clear, some
    # just inside, by up to `spread`; or, with room, clear over the whole motion.
    room = float(rng.choice([0.0, 0.0, 0.2]))
    now = np.linalg.norm(positions(q[None])[0][:, None] - pts[None], axis=-1).min(axis=1)
    d_min = np.maximum(now + rng.uniform(-spread, spread, N_POINTS) - margin - room, 1e-3)
    obstacles = Obstacles(pts)
    expected = q + rng.normal(scale=1e-3, size=N_JOINTS) if rng.random() < 0.5 else None
    W = rng.normal(size=(N_JOINTS, 2))
    shift = rng.uniform(-spread, spread) - (q @ W).min() + room  # about 0 now, or room

    def clearances(Q: np.ndarray) -> np.ndarray:
        return Q @ W + shift

    extra = clearances if rng.random() < 0.5 else None
    got = _clear_first(positions, d_min, obstacles, extra, margin, q, Q_1, expected)
    ref = _reference(positions, d_min, obstacles, extra, margin, q, Q_1, expected)
    return got, ref, n_obstacles


def test_the_usual_step_decides_as_the_numpy_checks() -> None:
    """400 random cases near the boundaries, a quarter of them clouds that the NumPy checks
    screen, the others 1-12 points (few pairs: NumPy would take its own distances, the guard
    takes C's): the C check passes exactly when the NumPy checks find every pair clear, with
    their margin to the bit."""
    outcomes = {"clear": 0, "not clear": 0, "cloud clear": 0, "cloud not clear": 0}
    for seed in range(400):
        got, (ok, kept), n_obstacles = _case(seed)
        cloud = "cloud " if n_obstacles >= point_screen.SCREEN_FROM else ""
        if ok:
            assert got is not None and got == kept
            outcomes[cloud + "clear"] += 1
        else:
            assert got is None
            outcomes[cloud + "not clear"] += 1
    assert min(outcomes.values()) >= 20, outcomes  # every branch is exercised


def test_extra_clearances_alone_and_what_is_left_to_numpy() -> None:
    """Without obstacle points the extra clearances alone decide; moving points are left to
    the NumPy checks; a point, a few pairs and a cloud far away are clear."""
    _, positions, q, Q_1 = _geometry(7)
    d_min = np.full(N_POINTS, 0.05)
    none = Obstacles(np.zeros((0, 3)))
    for offset, want in [(0.01, True), (-1e-7, False)]:

        def extra(Q: np.ndarray, offset: float = offset) -> np.ndarray:
            return np.abs(Q[:, :2] - q[:2]) + offset

        got = _clear_first(positions, d_min, none, extra, 0.0, q, Q_1, None)
        ok, kept = _reference(positions, d_min, none, extra, 0.0, q, Q_1, None)
        assert ok is want and (got is not None) is want
        assert got is None or got == kept
    far = positions(q[None])[0] + 10.0
    moving = Obstacles(far, velocities=np.zeros_like(far))
    cloud = Obstacles(np.repeat(far, 20, axis=0))
    few = Obstacles(far[:1])
    assert _clear_first(positions, d_min, moving, None, 0.0, q, Q_1, None) is None
    assert _clear_first(positions, d_min, few, None, 0.0, q, Q_1[:2], None) == 0.0
    for static in (Obstacles(far), cloud):
        assert _clear_first(positions, d_min, static, None, 0.0, q, Q_1, None) == 0.0


def _scaling_case(seed: int) -> tuple[guard.Guarded, guard.Guarded, bool]:
    """One random case for the bisection: every pair clear now, obstacle points ahead along
    the command's motion. Returns ``guard_velocity`` with the NumPy checks, with the C check
    as ``check``, and whether the points are a cloud that the NumPy checks screen."""
    Ts, instants = 0.1, np.linspace(0.02, 0.1, 5)
    rng, positions, q, _ = _geometry(seed)
    n_obstacles = int(rng.integers(1, 13) if rng.random() < 0.7 else rng.integers(64, 200))
    margin = float(rng.choice([0.0, 1e-4, 3e-3]))
    v = rng.normal(scale=1.0, size=N_JOINTS)
    P_now = positions(q[None])[0]
    ahead = positions((q + Ts * v)[None])[0]
    pts = ahead[rng.integers(0, N_POINTS, n_obstacles)] + rng.normal(
        scale=0.02, size=(n_obstacles, 3)
    )
    now = np.linalg.norm(P_now[:, None] - pts[None], axis=-1).min(axis=1)
    d_min = np.maximum(now - margin - rng.uniform(1e-3, 1e-2, N_POINTS), 1e-3)
    obstacles = Obstacles(pts)
    expected = q + rng.normal(scale=1e-4, size=N_JOINTS) if rng.random() < 0.5 else None
    W = rng.normal(size=(N_JOINTS, 2))
    shift = 0.05 - (q @ W).min()  # the extra pairs clear now by 5 cm

    def clearances(Q: np.ndarray) -> np.ndarray:
        return Q @ W + shift

    extra = clearances if rng.random() < 0.5 else None

    def motion(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return instants, q + instants[:, None] * u[None]

    def check(u: np.ndarray) -> bool:  # what the controller's compiled chain decides
        batch = guard._batch(positions, d_min, obstacles, extra, q, motion(u)[1], expected)
        return guard._clear_first(batch, d_min, obstacles, margin) is not None

    common = {"motion": motion, "extra": extra, "margin": margin, "expected": expected}
    ref = guard.guard_velocity(positions, d_min, obstacles, q, v, Ts, **common)
    got = guard.guard_velocity(positions, d_min, obstacles, q, v, Ts, check=check, **common)
    # The controller's way where every pair is clear now (its compiled check says so) and the
    # command is scaled: the bisection by the check alone, or None where even braking breaks
    # the rule (then guard_velocity takes the last resort).
    batch = guard._batch(positions, d_min, obstacles, extra, q, motion(v)[1], expected)
    checks = guard._Checks(positions, d_min, obstacles, extra, margin, instants, batch)
    if bool((checks.now >= 0.0).all()) and ref.scale < 1.0:
        alone = guard.scale_by_check(lambda a: a * v, check, checks.margin)
        if alone is None:
            assert not check(0.0 * v) and ref.scale in guard.LAST_RESORT
        else:
            assert alone.scale == ref.scale and alone.margin == ref.margin
            np.testing.assert_array_equal(alone.v, ref.v)
    return ref, got, n_obstacles >= point_screen.SCREEN_FROM


def test_the_bisection_scales_as_with_the_numpy_checks() -> None:
    """``guard_velocity``'s bisection asking the C check (``check``) for each scale, and
    ``scale_by_check`` alone, as the controller does with its compiled chain, end at the same
    command, scale and margin, to the bit, as with the NumPy checks: 120 random cases with every pair clear now and a
    command whose motion would go inside, few points and clouds, extra clearances or not."""
    scaled = clouds = 0
    for seed in range(120):
        ref, got, cloud = _scaling_case(seed)
        assert got.scale == ref.scale and got.margin == ref.margin
        np.testing.assert_array_equal(got.v, ref.v)
        if 0.0 < ref.scale < 1.0:
            scaled += 1
            clouds += cloud
    assert scaled >= 40 and clouds >= 10, (scaled, clouds)  # the bisection ran, on clouds too
