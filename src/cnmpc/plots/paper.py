"""Comparison figures of several runs, laid out like the paper's Fig. 3 and Fig. 5."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from cnmpc.plots.run import CASE_COLORS, new_figure, save_figure
from cnmpc.plots.scene3d import OBSTACLE_COLOR
from cnmpc.sim.log import RunLog


def _color(i: int) -> str:
    return CASE_COLORS[i % len(CASE_COLORS)]


def _width(i: int) -> float:
    """Line width of case i: later cases thinner, so that coinciding paths stay visible."""
    return max(3.0 - 0.9 * i, 1.0)


def _obstacle_points(logs: Mapping[str, RunLog]) -> np.ndarray:
    """Every distinct obstacle point (m, 3) [m] seen in any of the runs."""
    pts = [log.obstacles.reshape(-1, 3) for log in logs.values() if log.obstacles.size]
    if not pts:
        return np.zeros((0, 3))
    allp = np.vstack(pts)
    allp = allp[np.all(np.isfinite(allp), axis=1)]
    return np.unique(np.round(allp, 6), axis=0)


def plot_yz(logs: Mapping[str, RunLog], out: str | Path, title: str = "") -> Path:
    """End-effector path in the y–z plane per case against the reference (Fig. 3(a)/5(a)).

    The reference (black dashed) is the first log's ``ref_p``; the cases are drawn in blue,
    green, magenta… with the dict keys as legend. Obstacle points, if any, are shown projected
    onto the y–z plane. Axes in [m].
    """
    if not logs:
        raise ValueError("plot_yz needs at least one run")
    fig, (ax,) = new_figure(1, height=4.4, width=8.0)
    first = next(iter(logs.values()))
    ax.plot(
        first.ref_p[:, 1],
        first.ref_p[:, 2],
        color="k",
        ls="--",
        lw=1.5,
        label="reference",
        zorder=5,
    )
    for i, (label, log) in enumerate(logs.items()):
        ax.plot(log.ee_p[:, 1], log.ee_p[:, 2], color=_color(i), lw=_width(i), label=label)
    obs = _obstacle_points(logs)
    if len(obs):
        ax.plot(
            obs[:, 1],
            obs[:, 2],
            "o",
            color=OBSTACLE_COLOR,
            ms=6,
            label="obstacle points (y–z projection)",
        )
    ax.set_xlabel("y [m]")
    ax.set_ylabel("z [m]")
    fig.legend(loc="outside lower center", ncol=min(len(logs) + 2, 3), fontsize=9)
    ax.set_title(title or "end-effector path, y–z plane")
    return save_figure(fig, out)


def plot_compute_times(logs: Mapping[str, RunLog], out: str | Path, title: str = "") -> Path:
    """Computation time per control step [ms] vs t [s] per case (Fig. 3(b)), log scale."""
    fig, (ax,) = new_figure(1, height=4.2, width=9.0)
    for i, (label, log) in enumerate(logs.items()):
        ms = log.solve_ms
        ax.semilogy(
            log.t,
            ms,
            color=_color(i),
            lw=1.1,
            marker=".",
            ms=2,
            label=f"{label} (median {np.median(ms):.1f} ms, max {ms.max():.0f} ms)",
        )
    Ts = [np.median(np.diff(log.t)) for log in logs.values() if len(log.t) > 1]
    if Ts:
        ms = Ts[0] * 1e3
        ax.axhline(ms, color="0.3", ls=":", lw=1.2, label=f"sample time {ms:.0f} ms")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("computation time [ms]")
    fig.legend(loc="outside lower center", ncol=2, fontsize=8)
    ax.set_title(title or "computation time per control step")
    return save_figure(fig, out)


def plot_path_velocity(logs: Mapping[str, RunLog], out: str | Path, title: str = "") -> Path:
    """Path speed v_θ [m/s] vs t [s] per case (Fig. 5); runs without a path are skipped."""
    fig, (ax,) = new_figure(1, height=3.6, width=8.0)
    for i, (label, log) in enumerate(logs.items()):
        if np.isfinite(log.v_theta).any():
            ax.plot(log.t, log.v_theta, color=_color(i), lw=_width(i), label=label)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("path speed $v_\\theta$ [m/s]")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best", fontsize=9)
    ax.set_title(title or "path speed")
    return save_figure(fig, out)
