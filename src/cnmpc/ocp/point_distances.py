"""Distances between test points and obstacle points, in C for dense clouds (``point_distances.c``).

Two questions are asked of every obstacle point each step: which are nearest over the predicted
motion (the OCP's slots, :func:`nearest_k`) and how far each is from each test point
now and along the guard's checked motions (:func:`pair_clearances`). With a 1000-point cloud
NumPy answers them through matrix products at 0.2–0.35 ms a call (docs/solvers-history.md); the C
kernels difference each pair in registers, exactly to rounding, at a third to a sixth of that.
Built on first use with the C compiler (cached, :mod:`cnmpc.native_build`); without one the
NumPy code runs, with the same answers to the products' rounding (~1e-15 m² in a squared
distance, up to ~3e-8 m in a clearance at contact).
"""

from __future__ import annotations

import ctypes
import functools
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from cnmpc import native_build

if TYPE_CHECKING:
    from cnmpc.ocp.obstacles import Obstacles

SOURCE = Path(__file__).with_name("point_distances.c")
#: Vectorised for this CPU; ``-fno-math-errno`` lets ``sqrt`` vectorise (it sets no errno,
#: its values are the same).
FLAGS: tuple[str, ...] = ("-O3", "-march=native", "-fno-math-errno", "-fPIC", "-shared")
#: Up to this many pairs NumPy (without a compiler) differences them itself rather than take
#: the products (whose dozen NumPy calls cost more: 68 → 20 µs for 8 test points and 2
#: obstacle points); and up to this many the slots' squared distances and their selection
#: stay in NumPy (the pair clearances go to C from :data:`C_PAIRS`).
DIFFERENCE_PAIRS = 2048
#: From this many pairs a clearance goes to C: its call costs ~9 µs (the arrays' addresses),
#: NumPy's differences 8 µs at 16 pairs, 12 at 160 and 27 at 608 (the guard's 38 configurations,
#: 8 test points, 2 obstacle points), where C takes 10.
C_PAIRS = 128
_CHUNK = 1 << 21  # NumPy: distance-matrix entries per chunk of stages (16 MB of float64)

_P = ctypes.c_void_p
_I = ctypes.c_int
_SIGNATURES: native_build.Signatures = {
    "cnmpc_min_sq_distances": (_I, [_I, _I, _I, _P, _P, _P, ctypes.c_double, _P]),
    "cnmpc_pair_clearances": (_I, [_I, _I, _I, _P, _P, _P, _I, _P]),
    "cnmpc_smallest_k": (None, [_I, _I, _I, _P, _P]),
    "cnmpc_nearest_k": (_I, [_I, _I, _I, _I, _P, _P, _P, ctypes.c_double, _P]),
    "cnmpc_guard_first": (
        _I,
        [_I, _I, _I, _I, _P, _P, _P, _P, _I, ctypes.c_double, ctypes.POINTER(ctypes.c_double)],
    ),
    "cnmpc_guard_first_moving": (
        _I,
        [_I, _I, _I, _I, *(_P,) * 6, _I, ctypes.c_double, ctypes.POINTER(ctypes.c_double)],
    ),
}


@functools.cache
def library(compiler: str = "gcc") -> ctypes.CDLL | None:
    """The compiled kernels, or ``None`` without a working C compiler (NumPy then)."""
    return native_build.optional_library(
        SOURCE,
        "point_distances",
        FLAGS,
        _SIGNATURES,
        compiler=compiler,
        what="the point-distance kernels",
    )


def min_squared_distances(robot_points: np.ndarray, obstacles: Obstacles, dt: float) -> np.ndarray:
    """``min_s ‖p_i(s) − o_j(s)‖²`` (nR, m) [m²] over the stages s of ``robot_points`` (h, nR, 3)
    [m], the obstacle points moved by ``s·dt`` [s] times their velocities."""
    h, n_r, _ = robot_points.shape
    m = len(obstacles)
    lib = library() if h * n_r * m > DIFFERENCE_PAIRS else None
    if lib is None:
        return _numpy_min_squared_distances(robot_points, obstacles, dt)
    P = np.ascontiguousarray(robot_points, dtype=float)
    pts = np.ascontiguousarray(obstacles.points, dtype=float)
    moving = obstacles.velocities is not None and dt != 0.0
    vel = np.ascontiguousarray(obstacles.velocities, dtype=float) if moving else None
    out = np.empty((n_r, m))
    vp = None if vel is None else vel.ctypes.data
    if lib.cnmpc_min_sq_distances(
        h, n_r, m, P.ctypes.data, pts.ctypes.data, vp, dt, out.ctypes.data
    ):
        raise MemoryError("point distances: out of memory")
    return out


def nearest_k(robot_points: np.ndarray, obstacles: Obstacles, dt: float, k: int) -> np.ndarray:
    """The indices (nR, k) of each test point's k obstacle points of smallest
    :func:`min_squared_distances`, nearest first, ties by index: ``smallest_k`` of those
    distances, the same indices.

    In C (for many pairs) only the points that can be among the k are differenced at every
    stage: the others are ruled out by a bound from the balls that hold the test point's
    stages and each point's motion (``cnmpc_nearest_k``). On the bench's 1000-point loop that
    leaves 2 % of the points at the median call and 6 % on average.

    Args:
        robot_points: test-point positions (h, nR, 3) [m] over the stages, h ≥ 1.
        obstacles: the points, moved by ``s·dt`` times their velocities at stage s.
        dt: time between stages [s].
        k: points per test point, 0 < k ≤ m.
    """
    h, n_r, _ = robot_points.shape
    m = len(obstacles)
    if not 0 < k <= m:
        raise ValueError(f"nearest_k needs 0 < k ≤ {m}, got k = {k}")
    lib = library() if h * n_r * m > DIFFERENCE_PAIRS and h > 0 else None
    if lib is None:
        return smallest_k(min_squared_distances(robot_points, obstacles, dt), k)
    P = np.ascontiguousarray(robot_points, dtype=float)
    pts = np.ascontiguousarray(obstacles.points, dtype=float)
    moving = obstacles.velocities is not None and dt != 0.0
    vel = np.ascontiguousarray(obstacles.velocities, dtype=float) if moving else None
    out = np.empty((n_r, k), dtype=np.int64)
    vp = None if vel is None else vel.ctypes.data
    if lib.cnmpc_nearest_k(h, n_r, m, k, P.ctypes.data, pts.ctypes.data, vp, dt, out.ctypes.data):
        raise MemoryError("point distances: out of memory")
    return out


def smallest_k(values: np.ndarray, k: int) -> np.ndarray:
    """The column indices (rows, k) of each row's k smallest ``values`` (rows, m), in order of
    value, ties by index: the first k of a stable sort, in C for large rows (one pass, where
    ``argpartition`` took 41 µs for 10 rows of 1000) and in NumPy otherwise, the same indices.
    Needs 0 < k ≤ m."""
    rows, m = values.shape
    if not 0 < k <= m:
        raise ValueError(f"smallest_k needs 0 < k ≤ {m}, got k = {k}")
    lib = library() if rows * m > DIFFERENCE_PAIRS else None
    if lib is None:
        return np.argsort(values, axis=1, kind="stable")[:, :k]
    v = np.ascontiguousarray(values, dtype=float)
    out = np.empty((rows, k), dtype=np.int64)
    lib.cnmpc_smallest_k(rows, m, k, v.ctypes.data, out.ctypes.data)
    return out


def pair_clearances(
    P: np.ndarray, d_min: np.ndarray, obstacle_points: np.ndarray, c_from: int = C_PAIRS
) -> np.ndarray:
    """``d_ij − d_min,i`` (..., nR, m) [m] for test points at ``P`` (..., nR, 3) [m] with minimum
    distances ``d_min`` (nR,) [m] and obstacle points (..., m, 3) [m] (broadcast over leading
    axes).

    Below ``c_from`` pairs (default :data:`C_PAIRS`), and for leading axes other than one of
    configurations, NumPy; else C. The two round differently in the last bits (C's sums of
    squares fuse their multiply-adds): the clearance guard takes C for any number of pairs
    (``c_from=0``), as its checks in C do. NumPy's many pairs go as ``‖p − o‖² = ‖p‖² + ‖o‖² − 2p·o``, one matrix
    product about the test points' centre: its rounding (~1e-15 m² at metre scale) moves a
    distance by ~1e-14 m at the minimum distances (d ≥ 0.05 m) and by at most ~3e-8 m at
    d → 0, where a pair is centimetres inside anyway; both are far below the guard's tolerance.
    """
    pairs = P.size // 3 * obstacle_points.shape[-2]
    lib = library() if pairs >= c_from else None
    if lib is not None and P.ndim in (2, 3) and obstacle_points.ndim in (2, P.ndim):
        return _c_pair_clearances(lib, P, d_min, obstacle_points)
    return _numpy_pair_clearances(P, d_min, obstacle_points, pairs)


def guard_first_clear(
    P: np.ndarray | None,
    d_min: np.ndarray,
    obstacle_points: np.ndarray,
    E: np.ndarray,
    h: int,
    tol: float,
    margin: float,
) -> float | None:
    """The clearance guard's usual step in C (``cnmpc_guard_first``): the margin, raised to the
    tracking shortfall when ``h = 2``, if every clearance less it is ≥ 0 now and ≥ −``tol``
    along the motion; else ``None`` (also without a compiler).

    Args:
        P: test points (c, nR, 3) [m] at the c configurations (now, where expected if
            ``h = 2``, the motion's), or ``None`` without obstacle points.
        d_min: their minimum distances (nR,) [m].
        obstacle_points: static points (m, 3) [m].
        E: extra clearances (c, k) [m].
        h: rows before the motion's (1, or 2 with the expected configuration).
        tol: what the motion may go inside by [m].
        margin: the room kept for the plant's tracking [m].
    """
    lib = library()
    if lib is None:
        return None
    E = np.ascontiguousarray(E, dtype=float)
    c, k = E.shape
    out = ctypes.c_double(margin)
    if P is None:
        args = (c, 0, 0, k, None, None, None)
    else:
        P = np.ascontiguousarray(P, dtype=float)
        d = np.ascontiguousarray(d_min, dtype=float)
        pts = np.ascontiguousarray(obstacle_points, dtype=float)
        args = (c, P.shape[1], len(pts), k, P.ctypes.data, d.ctypes.data, pts.ctypes.data)
    ok = lib.cnmpc_guard_first(*args, E.ctypes.data, h, tol, ctypes.byref(out))
    if ok < 0:
        raise MemoryError("point distances: out of memory")
    return out.value if ok else None


def _c_pair_clearances(
    lib: ctypes.CDLL, P: np.ndarray, d_min: np.ndarray, obstacle_points: np.ndarray
) -> np.ndarray:
    c = 1 if P.ndim == 2 else P.shape[0]
    per_config = obstacle_points.ndim == 3
    if per_config and obstacle_points.shape[0] != c:
        raise ValueError(f"{obstacle_points.shape[0]} obstacle point sets for {c} configurations")
    n_r, m = P.shape[-2], obstacle_points.shape[-2]
    Pc = np.ascontiguousarray(P, dtype=float)
    Oc = np.ascontiguousarray(obstacle_points, dtype=float)
    dm = np.ascontiguousarray(d_min, dtype=float)
    out = np.empty((*P.shape[:-1], m))
    args = (Pc.ctypes.data, dm.ctypes.data, Oc.ctypes.data, int(per_config), out.ctypes.data)
    if lib.cnmpc_pair_clearances(c, n_r, m, *args):
        raise MemoryError("point distances: out of memory")
    return out


def _numpy_pair_clearances(
    P: np.ndarray, d_min: np.ndarray, obstacle_points: np.ndarray, pairs: int
) -> np.ndarray:
    if pairs <= DIFFERENCE_PAIRS:  # few pairs: the products' dozen NumPy calls cost more
        diff = P[..., :, None, :] - obstacle_points[..., None, :, :]
        d = np.sqrt(np.einsum("...k,...k->...", diff, diff))
        d -= d_min[:, None]
        return d
    centre = P.reshape(-1, 3).mean(axis=0)
    p, o = P - centre, obstacle_points - centre
    p2 = np.einsum("...i,...i->...", p, p)[..., None]  # (..., nR, 1)
    if o.ndim == 2:  # the same points for every configuration: one 2-D product (BLAS)
        # Of the augmented rows [−2p, ‖p‖², 1]·[o, 1, ‖o‖²]: the product is the squared
        # distance, and each pass over (…, nR, m) saved costs as much as the product.
        left = np.concatenate([-2.0 * p, p2, np.ones_like(p2)], axis=-1)
        right = np.concatenate([o, np.ones((len(o), 1)), np.einsum("ij,ij->i", o, o)[:, None]], 1)
        d = (left.reshape(-1, 5) @ right.T).reshape(*p.shape[:-1], len(o))
    else:  # stacked products with an inner size of 3 are 5× slower than that
        d = p @ np.swapaxes(o, -1, -2)
        # In place from here: each pass over (…, nR, m) costs as much as the product.
        d *= -2.0
        d += p2
        d += np.einsum("...i,...i->...", o, o)[..., None, :]
    np.maximum(d, 0.0, out=d)
    np.sqrt(d, out=d)
    d -= d_min[:, None]
    return d


def _numpy_min_squared_distances(
    robot_points: np.ndarray, obstacles: Obstacles, dt: float
) -> np.ndarray:
    """:func:`min_squared_distances` in NumPy.

    Uses ``‖a − b‖² = ‖a‖² + ‖b‖² − 2a·b`` about the robot points' centre, to keep the rounding
    error far below any distance that matters (~1e-15 m² at metre scale). At 1000 points each
    pass over the (stages, nR, m) block costs as much as the product, so static points take
    one 2-D product of augmented rows, ``[−2a, ‖a‖², 1]·[b, 1, ‖b‖²]``, and moving ones (a
    stacked product per stage, which is slow with a short inner size) keep it at 3.
    """
    h, n_r, _ = robot_points.shape
    if h == 0:  # no stages: nothing is near
        return np.full((n_r, len(obstacles)), np.inf)
    centre = robot_points.reshape(-1, 3).mean(axis=0)
    P = robot_points - centre
    p2 = np.einsum("sij,sij->si", P, P)[..., None]  # (h, nR, 1)
    o = obstacles.points - centre
    moving = obstacles.velocities is not None and dt != 0.0
    if not moving:
        left = np.concatenate([-2.0 * P, p2, np.ones_like(p2)], axis=-1).reshape(-1, 5)
        right = np.concatenate([o, np.ones((len(o), 1)), np.einsum("ij,ij->i", o, o)[:, None]], 1)
    best = None
    step = max(1, _CHUNK // max(1, n_r * len(o)))
    for s0 in range(0, h, step):
        c = min(step, h - s0)
        if moving:
            shift = dt * np.arange(s0, s0 + c)[:, None, None]
            oc = o[None] + shift * obstacles.velocities[None]  # (c, m, 3)
            d2 = P[s0 : s0 + c] @ oc.transpose(0, 2, 1)
            d2 *= -2.0
            d2 += np.einsum("cmj,cmj->cm", oc, oc)[:, None, :]
            d2 += p2[s0 : s0 + c]
        else:
            d2 = (left[s0 * n_r : (s0 + c) * n_r] @ right.T).reshape(c, n_r, len(o))
        chunk_min = d2.min(axis=0)
        best = chunk_min if best is None else np.minimum(best, chunk_min, out=best)
    return best
