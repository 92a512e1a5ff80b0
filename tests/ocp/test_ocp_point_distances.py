"""Point distances (``ocp.point_distances``): the C kernels and both NumPy forms (differences
for few pairs, products for many) against ‖p − o‖ computed directly."""

from __future__ import annotations

import numpy as np
import pytest

from cnmpc.ocp import point_distances as pd
from cnmpc.ocp.obstacles import Obstacles
from cnmpc.toolchain import compiler_works

needs_c = pytest.mark.skipif(pd.library() is None, reason="needs a C compiler")


@pytest.fixture(params=["c", "numpy"])
def path(request, monkeypatch) -> str:
    """Each test runs on the C kernels and on the NumPy code."""
    if request.param == "c" and pd.library() is None:
        pytest.skip("needs a C compiler")
    if request.param == "numpy":
        monkeypatch.setattr(pd, "library", lambda compiler="gcc": None)
    return request.param


def _reference(P: np.ndarray, cloud: np.ndarray, d_min: np.ndarray) -> np.ndarray:
    per_config = cloud if cloud.ndim == 3 else np.broadcast_to(cloud, (len(P), *cloud.shape))
    return np.linalg.norm(P[:, :, None, :] - per_config[:, None, :, :], axis=-1) - d_min[:, None]


def test_the_kernels_are_built_where_a_compiler_works() -> None:
    assert (pd.library() is not None) == compiler_works("gcc")


@pytest.mark.parametrize("moving", [False, True])
def test_pair_clearances_match_the_differenced_distances(path: str, moving: bool) -> None:
    """Many pairs (C, or NumPy's products) for points on one metre scale, with a pair 1 µm
    apart and one coincident (the products' rounding there is at most ~3e-8 m)."""
    rng = np.random.default_rng(7)
    P = rng.uniform(-1.5, 1.5, size=(9, 10, 3))
    cloud = rng.uniform(-1.5, 1.5, size=(9, 400, 3) if moving else (400, 3))
    if moving:
        cloud[2, 17], cloud[5, 3] = P[2, 4] + 1e-6, P[5, 0]
    else:  # the same points at every configuration
        cloud[17], cloud[3] = P[2, 4] + 1e-6, P[5, 0]
    d_min = rng.uniform(0.05, 0.3, size=10)
    ref = _reference(P, cloud, d_min)
    got = pd.pair_clearances(P, d_min, cloud)
    assert got.shape == ref.shape
    far = ref > -0.04  # every pair but those within 1 cm of contact
    assert np.abs(got - ref)[far].max() < 1e-12
    assert np.abs(got - ref).max() < (1e-14 if path == "c" else 1e-7)  # C: differenced


def test_pair_clearances_of_one_configuration(path: str) -> None:
    """Test points (nR, 3) against a cloud (m, 3): the (nR, m) clearances now."""
    rng = np.random.default_rng(3)
    P, cloud = rng.uniform(-1, 1, size=(12, 3)), rng.uniform(-1, 1, size=(500, 3))
    d_min = rng.uniform(0.05, 0.3, size=12)
    got = pd.pair_clearances(P, d_min, cloud)
    assert got.shape == (12, 500)
    np.testing.assert_allclose(got, _reference(P[None], cloud, d_min)[0], rtol=0, atol=1e-12)


@pytest.mark.parametrize("moving", [False, True])
def test_few_pairs_are_differenced_as_many_are_multiplied(moving: bool, monkeypatch) -> None:
    """NumPy's two forms (differences for few pairs, products for many) agree on the same
    pairs to the products' rounding."""
    monkeypatch.setattr(pd, "library", lambda compiler="gcc": None)
    rng = np.random.default_rng(8)
    P = rng.uniform(-1.5, 1.5, size=(3, 8, 3))
    cloud = rng.uniform(-1.5, 1.5, size=(3, 5, 3) if moving else (5, 3))
    d_min = rng.uniform(0.05, 0.3, size=8)
    few = pd.pair_clearances(P, d_min, cloud)
    assert pd.DIFFERENCE_PAIRS >= 3 * 8 * 5
    monkeypatch.setattr(pd, "DIFFERENCE_PAIRS", 0)
    many = pd.pair_clearances(P, d_min, cloud)
    assert few.shape == many.shape == (3, 8, 5)
    np.testing.assert_allclose(few, many, rtol=0, atol=1e-12)


@pytest.mark.parametrize("moving", [False, True])
def test_min_squared_distances_over_the_stages(path: str, moving: bool) -> None:
    """The smallest squared distance of each pair over the stages, the obstacle points moved
    by s·dt times their velocities, against a loop over the stages."""
    rng = np.random.default_rng(11)
    h, n_r, m, dt = 11, 10, 1006, 0.1
    robot = rng.uniform(-1.5, 1.5, size=(h, n_r, 3))
    pts = rng.uniform(-1.5, 1.5, size=(m, 3))
    vel = rng.normal(scale=0.3, size=(m, 3)) if moving else None
    ref = np.full((n_r, m), np.inf)
    for s in range(h):
        o = pts if vel is None else pts + s * dt * vel
        d2 = ((robot[s][:, None, :] - o[None]) ** 2).sum(-1)
        ref = np.minimum(ref, d2)
    got = pd.min_squared_distances(robot, Obstacles(pts, vel), dt)
    assert got.shape == (n_r, m)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-13)


def test_min_squared_distances_without_time_step_ignore_velocities(path: str) -> None:
    """dt = 0: the positions now, whatever the velocities."""
    rng = np.random.default_rng(12)
    robot = rng.uniform(-1, 1, size=(5, 6, 3))
    pts, vel = rng.uniform(-1, 1, size=(400, 3)), rng.normal(size=(400, 3))
    still = pd.min_squared_distances(robot, Obstacles(pts), 0.1)
    np.testing.assert_allclose(
        pd.min_squared_distances(robot, Obstacles(pts, vel), 0.0), still, rtol=0, atol=1e-13
    )


def test_no_stages_leave_every_point_far(path: str) -> None:
    got = pd.min_squared_distances(np.zeros((0, 4, 3)), Obstacles(np.ones((3000, 3))), 0.1)
    assert got.shape == (4, 3000) and np.all(np.isinf(got))


@needs_c
def test_the_c_kernels_agree_with_numpy(monkeypatch) -> None:
    """The same clearances and distances from both, on a cloud the size of the bench's."""
    rng = np.random.default_rng(5)
    robot = rng.uniform(-1.5, 1.5, size=(11, 10, 3))
    obs = Obstacles(rng.uniform(-1.5, 1.5, size=(1006, 3)), rng.normal(size=(1006, 3)))
    d_min = rng.uniform(0.05, 0.3, size=10)
    c_d2 = pd.min_squared_distances(robot, obs, 0.1)
    c_pairs = pd.pair_clearances(robot, d_min, obs.points)
    monkeypatch.setattr(pd, "library", lambda compiler="gcc": None)
    np.testing.assert_allclose(pd.min_squared_distances(robot, obs, 0.1), c_d2, atol=1e-12)
    np.testing.assert_allclose(pd.pair_clearances(robot, d_min, obs.points), c_pairs, atol=1e-12)


@pytest.mark.parametrize(
    ("rows", "m", "k"), [(10, 1000, 4), (3, 5000, 1), (4, 800, 800), (2, 7, 3)]
)
def test_smallest_k_is_a_stable_sorts_first_k(path: str, rows: int, m: int, k: int) -> None:
    """The k smallest of each row, in order of value and ties by index (values rounded to
    make ties, and the k-th often tied), as ``np.argsort(kind="stable")`` gives them."""
    values = np.round(np.random.default_rng(m + k).uniform(0.0, 2.0, (rows, m)), 2)
    got = pd.smallest_k(values, k)
    assert got.shape == (rows, k)
    np.testing.assert_array_equal(got, np.argsort(values, axis=1, kind="stable")[:, :k])


def _clustered_case(rng: np.random.Generator) -> tuple[np.ndarray, Obstacles, float, int]:
    """Test points moving a little over h stages and a cloud of m points: uniform, clustered
    (as the bench's) or on a 0.1 m grid with the test points on it too (ties), static or
    moving."""
    h, n_r, m = int(rng.integers(1, 30)), int(rng.integers(1, 15)), int(rng.integers(200, 1500))
    k = int(rng.integers(1, min(m, 12) + 1))
    kind = int(rng.integers(0, 3))
    if kind == 0:
        pts = rng.uniform(-1.5, 1.5, (m, 3))
    else:
        centres = rng.uniform(-1.5, 1.5, (int(rng.integers(1, 8)), 3))
        pts = centres[rng.integers(0, len(centres), m)] + 0.03 * rng.normal(size=(m, 3))
    step = rng.choice([0.0, 0.01, 0.1])
    P = rng.uniform(-1, 1, (1, n_r, 3)) + np.cumsum(step * rng.normal(size=(h, n_r, 3)), axis=0)
    if kind == 2:
        pts, P = np.round(pts, 1), np.round(P, 1)
    vel = rng.normal(size=(m, 3)) * rng.choice([0.0, 0.1, 1.0]) if rng.random() < 0.7 else None
    return P, Obstacles(pts, vel), float(rng.choice([0.0, 0.05, 0.1])), k


@needs_c
def test_nearest_k_chooses_what_all_the_distances_choose() -> None:
    """The C pruning (bounds from the balls of the motions) leaves the choice as it was: the
    same indices as the k smallest of every pair's distance, on 300 random clouds, ties
    included."""
    rng = np.random.default_rng(11)
    for _ in range(300):
        P, obs, dt, k = _clustered_case(rng)
        want = pd.smallest_k(pd.min_squared_distances(P, obs, dt), k)
        np.testing.assert_array_equal(pd.nearest_k(P, obs, dt, k), want)


def test_nearest_k_without_the_c_kernels_or_stages(monkeypatch) -> None:
    """NumPy's choice (no compiler) and no stages (every point as far: the first k)."""
    rng = np.random.default_rng(12)
    P, obs, dt, k = _clustered_case(rng)
    monkeypatch.setattr(pd, "library", lambda compiler="gcc": None)
    want = np.argsort(pd.min_squared_distances(P, obs, dt), axis=1, kind="stable")[:, :k]
    np.testing.assert_array_equal(pd.nearest_k(P, obs, dt, k), want)
    none = pd.nearest_k(np.zeros((0, 3, 3)), obs, dt, k)
    np.testing.assert_array_equal(none, np.tile(np.arange(k), (3, 1)))


def test_nearest_k_names_a_bad_k() -> None:
    with pytest.raises(ValueError, match="0 < k ≤ 4, got k = 0"):
        pd.nearest_k(np.zeros((2, 3, 3)), Obstacles(np.ones((4, 3))), 0.1, 0)


def test_smallest_k_names_a_bad_k() -> None:
    with pytest.raises(ValueError, match="0 < k ≤ 5, got k = 6"):
        pd.smallest_k(np.zeros((2, 5)), 6)
