"""How long choosing the obstacle slots takes for large clouds: ``nearest_slots`` (one BLAS
product over stages) against a ``scipy.spatial.cKDTree`` query, on the same random data."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from cnmpc.ocp.obstacles import Obstacles, nearest_slots

CLOUDS = (10, 100, 1000, 5000)
STAGES = (11, 81)  # Np + 1 for Np = 10 and 80


@dataclass(frozen=True)
class SlotTiming:
    """Median time [ms] of one choice of k slots for n_points test points over ``stages``."""

    obstacle_points: int
    stages: int
    n_points: int
    slots: int
    nearest_slots_ms: float
    kdtree_ms: float


def kdtree_slots(robot_points: np.ndarray, points: np.ndarray, k: int) -> np.ndarray:
    """The same choice with a k-d tree: the k nearest of each stage are candidates (a point
    among the k nearest by minimum over stages is among the k nearest at its closest stage),
    then the k of smallest minimum distance among them. Indices (nR, k)."""
    from scipy.spatial import cKDTree

    h, n_r, _ = robot_points.shape
    _, idx = cKDTree(points).query(robot_points.reshape(-1, 3), k=k)
    cand = idx.reshape(h, n_r, k).transpose(1, 0, 2).reshape(n_r, h * k)
    d2 = ((robot_points[:, :, None, :] - points[cand][None]) ** 2).sum(-1).min(axis=0)
    out = np.empty((n_r, k), dtype=int)
    for i in range(n_r):
        order = np.argsort(d2[i], kind="stable")
        _, first = np.unique(cand[i, order], return_index=True)
        out[i] = cand[i, order[np.sort(first)[:k]]]
    return out


def _median_ms(fn: Callable[[], object], repeats: int) -> float:
    fn()  # warm up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return float(np.median(times))


def time_slots(
    clouds: Sequence[int] = CLOUDS,
    stages: Sequence[int] = STAGES,
    n_points: int = 10,
    slots: int = 6,
    repeats: int = 15,
    seed: int = 0,
) -> list[SlotTiming]:
    """Time both methods on random test points (stages, n_points, 3) and clouds (m, 3) [m]."""
    rng = np.random.default_rng(seed)
    out = []
    for m in clouds:
        for h in stages:
            robot = rng.normal(size=(h, n_points, 3))
            pts = 2.0 * rng.normal(size=(m, 3))
            obs = Obstacles(pts)
            out.append(
                SlotTiming(
                    m,
                    h,
                    n_points,
                    slots,
                    _median_ms(lambda r=robot, o=obs: nearest_slots(r, o, slots), repeats),
                    _median_ms(lambda r=robot, p=pts: kdtree_slots(r, p, slots), repeats),
                )
            )
    return out


def markdown_slot_table(timings: Sequence[SlotTiming]) -> str:
    """The timings as a Markdown table."""
    lines = [
        "| obstacle points | stages | test points | slots | nearest_slots ms | cKDTree ms |",
        "|--:|--:|--:|--:|--:|--:|",
    ]
    lines += [
        f"| {t.obstacle_points} | {t.stages} | {t.n_points} | {t.slots} | "
        f"{t.nearest_slots_ms:.3f} | {t.kdtree_ms:.3f} |"
        for t in timings
    ]
    return "\n".join(lines)
