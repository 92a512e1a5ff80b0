"""Figures of one closed-loop run: tracking, errors, compute time, clearance, path speed, scene."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from cnmpc.plots.scene3d import DPI, plot_scene
from cnmpc.scenarios.scenario import Scenario
from cnmpc.servo.differences import stream_derivatives
from cnmpc.sim.log import RunLog
from cnmpc.tasks import Path as PathTask
from cnmpc.tasks.pose_error import orientation_error_angle

#: Colours of the paper's cases 1, 2, 3 (then more, for extra cases).
CASE_COLORS = ("tab:blue", "tab:green", "m", "tab:orange", "tab:red", "tab:brown")


def _positive(x: np.ndarray) -> np.ndarray:
    """``x`` with values ≤ 1e-9 (exact tracking, e.g. at t = 0) hidden from a log axis."""
    return np.where(x > 1e-9, x, np.nan)


def new_figure(rows: int = 1, height: float = 3.2, width: float = 7.0) -> tuple[Figure, list[Axes]]:
    """A constrained-layout figure with ``rows`` stacked axes sharing x, each with a grid."""
    fig = Figure(figsize=(width, height * rows), layout="constrained")
    axes = list(np.atleast_1d(fig.subplots(rows, 1, sharex=True)))
    for ax in axes:
        ax.grid(True, which="major", alpha=0.4)
        ax.grid(True, which="minor", alpha=0.15)
    return fig, axes


def save_figure(fig: Figure, out: str | Path) -> Path:
    """Write ``fig`` as a PNG at :data:`DPI`, creating the folder; returns the path."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=DPI)
    return out


def tracking_errors(log: RunLog) -> tuple[np.ndarray, np.ndarray]:
    """Position error ‖p − p_ref‖ (K,) [m] and orientation error angle (K,) [rad] per step."""
    pos = np.linalg.norm(log.ee_p - log.ref_p, axis=1)
    pairs = zip(log.ee_R, log.ref_R, strict=True)
    ori = np.array([orientation_error_angle(R, Rd) for R, Rd in pairs]).reshape(-1)
    return pos, ori


def _position(log: RunLog, name: str, out: Path) -> Path:
    fig, axes = new_figure(3, height=2.0)
    for i, (ax, axis) in enumerate(zip(axes, "xyz", strict=True)):
        ax.plot(log.t, log.ee_p[:, i], color="tab:blue", lw=1.6, label="end effector")
        ax.plot(log.t, log.ref_p[:, i], color="k", ls="--", lw=1.2, label="reference")
        ax.set_ylabel(f"{axis} [m]")
    axes[0].legend(loc="best", fontsize=9)
    axes[0].set_title(f"{name}: end-effector position")
    axes[-1].set_xlabel("t [s]")
    return save_figure(fig, out)


def _errors(log: RunLog, name: str, out: Path) -> Path:
    pos, ori = tracking_errors(log)
    fig, (a1, a2) = new_figure(2, height=2.6)
    a1.semilogy(log.t, _positive(pos * 1e3), color="tab:blue", lw=1.4)
    a1.set_ylabel("position error [mm]")
    a2.semilogy(log.t, _positive(np.rad2deg(ori)), color="tab:red", lw=1.4)
    a2.set_ylabel("orientation error [deg]")
    a2.set_xlabel("t [s]")
    a1.set_title(
        f"{name}: tracking error (max {pos.max() * 1e3:.1f} mm, "
        f"{np.rad2deg(ori.max()):.1f}°; final {pos[-1] * 1e3:.2g} mm)"
    )
    return save_figure(fig, out)


def _compute_time(log: RunLog, name: str, Ts: float, out: Path) -> Path:
    fig, (ax,) = new_figure(1, height=3.4)
    ax.plot(log.t, log.solve_ms, color="tab:blue", lw=1.2, marker=".", ms=3, label="per step")
    bad = log.status != "solved"
    if bad.any():
        ax.plot(log.t[bad], log.solve_ms[bad], "x", color="tab:red", ms=6, label="not solved")
    ax.axhline(Ts * 1e3, color="0.3", ls=":", lw=1.2, label=f"sample time {Ts * 1e3:.0f} ms")
    ax.axhline(
        np.median(log.solve_ms),
        color="tab:orange",
        ls="--",
        lw=1.0,
        label=f"median {np.median(log.solve_ms):.1f} ms",
    )
    ax.set_ylim(0.0, max(log.solve_ms.max(), Ts * 1e3) * 1.08)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("computation time [ms]")
    ax.set_title(f"{name}: computation time per step (max {log.solve_ms.max():.0f} ms)")
    ax.legend(loc="upper right", fontsize=9)
    return save_figure(fig, out)


def _clearance(log: RunLog, name: str, out: Path) -> Path:
    fig, (ax,) = new_figure(1, height=3.4)
    title = []
    if np.isfinite(log.clearance).any():
        ax.plot(
            log.t, log.clearance, color="tab:blue", lw=1.5, label="min over robot, obstacles, scene"
        )
        title.append(f"obstacles min {np.nanmin(log.clearance) * 1e3:.0f} mm")
    if np.isfinite(log.self_clearance).any():
        ax.plot(
            log.t,
            log.self_clearance,
            color="tab:green",
            lw=1.5,
            label="self: min over sphere pairs",
        )
        title.append(f"self min {np.nanmin(log.self_clearance) * 1e3:.0f} mm")
    ax.axhline(0.0, color="tab:red", lw=1.5, label="$d = d_\\mathrm{min}$")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("clearance $d - d_\\mathrm{min}$ [m]")
    ax.set_title(f"{name}: clearance ({', '.join(title)})")
    ax.legend(loc="best", fontsize=9)
    return save_figure(fig, out)


def _path_velocity(log: RunLog, name: str, out: Path) -> Path:
    fig, (a1, a2) = new_figure(2, height=2.6)
    a1.plot(log.t, log.v_theta, color="tab:blue", lw=1.5)
    a1.set_ylabel("path speed $v_\\theta$ [m/s]")
    a2.plot(log.t, log.theta, color="tab:blue", lw=1.5)
    a2.set_ylabel("path parameter θ [m]")
    a2.set_xlabel("t [s]")
    a1.set_title(f"{name}: path speed and progress")
    return save_figure(fig, out)


def _servo(log: RunLog, v_max: np.ndarray, Ts: float, name: str, out: Path) -> Path:
    d = stream_derivatives(log.t_servo, log.v_servo)
    fig, axes = new_figure(3, height=2.3)
    colors = [f"C{i % 10}" for i in range(log.v_servo.shape[1])]
    rows = (
        (log.v_servo / v_max, "$v / v_\\mathrm{max}$"),
        (d.acceleration / log.a_max, "$a / a_\\mathrm{max}$"),
        (d.jerk / log.j_max, "$j / j_\\mathrm{max}$"),
    )
    for ax, (ratio, label) in zip(axes, rows, strict=True):
        for i, c in enumerate(colors):
            ax.plot(log.t_servo, ratio[:, i], color=c, lw=1.0, label=f"joint {i + 1}")
        for lim in (-1.0, 1.0):
            ax.axhline(lim, color="tab:red", ls="--", lw=1.0)
        ax.set_ylabel(label)
        ax.set_ylim(-1.15, 1.15)
    # The controller's commands, reached one sample after each is sent (within the limits).
    for i, c in enumerate(colors):
        axes[0].plot(log.t + Ts, log.v[:, i] / v_max[i], ".", color=c, ms=3)
    axes[0].legend(loc="upper right", fontsize=7, ncol=min(len(colors), 5))
    axes[-1].set_xlabel("t [s]")
    a_ratio = np.abs(d.acceleration / log.a_max).max()
    j_ratio = np.abs(d.jerk / log.j_max).max()
    axes[0].set_title(
        f"{name}: servo stream at {1 / (log.t_servo[1] - log.t_servo[0]):.0f} Hz\n"
        f"dots: commands; max |a|/a_max {a_ratio:.2f}, |j|/j_max {j_ratio:.2f}"
    )
    return save_figure(fig, out)


def scene_reference(log: RunLog, scenario: Scenario) -> np.ndarray:
    """Reference positions (k, 3) [m] for the 3-D scene: the whole path, or the run's refs."""
    task = scenario.problem.task
    if isinstance(task, PathTask):
        return task.sample(200)[1]
    ref = log.ref_p
    if np.allclose(ref, ref[:1]):
        return ref[:1]
    return ref


def _scene(log: RunLog, scenario: Scenario, out: Path) -> Path:
    obs = log.obstacles[0] if log.obstacles.shape[1] else np.zeros((0, 3))
    pb = scenario.problem
    labels = ["start (t = 0 s)", f"end (t = {log.t[-1]:.1f} s)"]
    return plot_scene(
        pb.robot,
        [log.q[0], log.q[-1]],
        labels,
        pb.test_points,
        obs,
        out,
        reference=scene_reference(log, scenario),
        trace=log.ee_p,
        title=scenario.name,
    )


def plot_run(log: RunLog, scenario: Scenario, out_dir: str | Path) -> list[Path]:
    """Write the figures of one run into ``out_dir`` and return their paths.

    Always ``position.png`` (x, y, z [m] vs t [s], reference dashed), ``errors.png`` (position
    error [mm] and orientation error [deg], log scale), ``compute_time.png`` ([ms] per step,
    paper Fig. 3(b)) and ``scene.png`` (start and final configuration in 3-D); with obstacles
    (finite ``log.clearance`` or ``log.self_clearance``) ``clearance.png`` (min d − d_min
    [m], obstacles and self); for path following
    (finite ``log.theta``) ``path_velocity.png`` (v_θ [m/s] and θ [m]); for a run through a
    servo stream ``servo.png`` (its velocity, and its finite-difference acceleration and jerk,
    per joint as fractions of their limits, with the controller's commands as dots).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    name = scenario.name
    paths = [
        _position(log, name, out_dir / "position.png"),
        _errors(log, name, out_dir / "errors.png"),
        _compute_time(log, name, scenario.problem.Ts, out_dir / "compute_time.png"),
    ]
    if np.isfinite(log.clearance).any() or np.isfinite(log.self_clearance).any():
        paths.append(_clearance(log, name, out_dir / "clearance.png"))
    if np.isfinite(log.theta).any():
        paths.append(_path_velocity(log, name, out_dir / "path_velocity.png"))
    if log.has_stream:
        paths.append(
            _servo(
                log, scenario.problem.robot.v_max, scenario.problem.Ts, name, out_dir / "servo.png"
            )
        )
    paths.append(_scene(log, scenario, out_dir / "scene.png"))
    return paths
