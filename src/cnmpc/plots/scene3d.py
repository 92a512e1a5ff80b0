"""3-D views of the robot, its test-point spheres, obstacles and the reference (paper Fig. 1/2)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from mpl_toolkits.mplot3d import Axes3D
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from cnmpc.robot import RobotModel, TestPoint

DPI = 120
ROBOT_COLOR = "0.35"
SPHERE_COLOR = "tab:blue"
OBSTACLE_COLOR = "#1a9a1a"
REFERENCE_COLOR = "#e6b800"
OBSTACLE_RADIUS = 0.04  # drawn radius of an obstacle point [m]
_DOT = {"ls": "", "marker": "o"}
_STAR = {"marker": "*", "color": REFERENCE_COLOR, "mec": "k", "ls": ""}
_TP_LABEL = "test points (radius $d_\\mathrm{min}$)"

# Unit-sphere mesh shared by every sphere.
_U, _V = np.meshgrid(np.linspace(0.0, 2.0 * np.pi, 21), np.linspace(0.0, np.pi, 11))
_SPHERE = np.stack([np.cos(_U) * np.sin(_V), np.sin(_U) * np.sin(_V), np.cos(_V)])


def robot_polyline(robot: RobotModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points of the robot's skeleton (k, 3) and its joint positions (j, 3) [m] at ``q``.

    The skeleton runs through each arm joint (parent frame · placement) and each link frame
    origin up to the tool. Platform joints (the first ``n_platform``) are skipped, so a mobile
    robot's skeleton starts where the arm is mounted on the platform.
    """
    frames = robot.frames(q)
    joints = [
        (frames[i] @ robot.joints[i].placement)[:3, 3]
        for i in range(robot.n_platform, robot.n_joints)
    ]
    pts: list[np.ndarray] = []
    for i, jp in zip(range(robot.n_platform, robot.n_joints), joints, strict=True):
        pts += [jp, frames[i + 1][:3, 3]]
    pts.append(frames[-1][:3, 3])
    line = np.array(pts)
    moved = np.r_[True, np.linalg.norm(np.diff(line, axis=0), axis=1) > 1e-9]
    return line[moved], np.array(joints).reshape(-1, 3)


def platform_box(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    """The six faces (6, 4, 3) [m] of the platform box, centred at z = height/2 in ``platform``."""
    from cnmpc.robots import PLATFORM_SIZE

    T = robot.frames(q)[robot.link_index("platform")]
    hx, hy, hz = (s / 2.0 for s in PLATFORM_SIZE)
    signs = [(sx, sy, sz) for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
    c = np.array([[sx * hx, sy * hy, hz + sz * hz] for sx, sy, sz in signs])
    c = c @ T[:3, :3].T + T[:3, 3]
    # Corner index = 4·(x>0) + 2·(y>0) + (z>0).
    faces = [(0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5)]
    return np.array([[c[i] for i in f] for f in faces])


def _sphere(
    ax: Axes3D, centre: np.ndarray, r: float, color: str, alpha: float, zorder: int
) -> None:
    """A sphere of radius ``r`` [m] around ``centre`` (3,) [m]."""
    x, y, z = centre[:, None, None] + r * _SPHERE
    ax.plot_surface(x, y, z, color=color, alpha=alpha, linewidth=0, shade=True, zorder=zorder)


def _equal_box(ax: Axes3D, lo: np.ndarray, hi: np.ndarray, zoom: float = 1.0) -> None:
    """Axis limits around [lo, hi] [m] with equal scale on x, y and z."""
    span, mid = np.maximum(hi - lo, 0.05), (lo + hi) / 2.0
    a, b = mid - span / 2.0, mid + span / 2.0
    ax.set(xlim=(a[0], b[0]), ylim=(a[1], b[1]), zlim=(a[2], b[2]))
    ax.set_box_aspect(tuple(span), zoom=zoom)


def _legend_handles(obstacles: bool, ref: np.ndarray | None, trace: bool) -> list[Line2D]:
    h = [
        Line2D([], [], color=ROBOT_COLOR, lw=5, marker="o", mfc="k", mec="k", ms=4, label="robot"),
        Line2D([], [], **_DOT, ms=10, color=SPHERE_COLOR, alpha=0.35, label=_TP_LABEL),
    ]
    if obstacles:
        h.append(Line2D([], [], **_DOT, color=OBSTACLE_COLOR, label="obstacles"))
    if ref is not None and len(ref) > 1:
        h.append(Line2D([], [], color=REFERENCE_COLOR, lw=2.5, label="reference"))
    elif ref is not None:
        h.append(Line2D([], [], **_STAR, ms=12, label="reference"))
    if trace:
        h.append(Line2D([], [], color="k", lw=0.9, ls=":", label="end-effector path"))
    return h


def plot_scene(
    robot: RobotModel,
    q_list: Sequence[np.ndarray],
    labels: Sequence[str],
    test_points: Sequence[TestPoint],
    obstacles: np.ndarray,
    out: str | Path,
    reference: np.ndarray | None = None,
    *,
    trace: np.ndarray | None = None,
    title: str | None = None,
) -> Path:
    """Draw one 3-D subplot per configuration and write a PNG.

    Args:
        robot: the robot model.
        q_list: configurations to draw [rad or m], e.g. start and final.
        labels: a subplot title per configuration.
        test_points: spheres of radius ``d_min`` [m] drawn around each test point.
        obstacles: obstacle points (m, 3) [m], drawn as small green spheres.
        out: PNG file to write.
        reference: reference positions (k, 3) [m], drawn as a yellow line (a star if k = 1).
        trace: the end effector's actual path (k, 3) [m], drawn thin and dark.
        title: figure title.

    Returns:
        the path written.
    """
    obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 3)
    obstacles = obstacles[np.all(np.isfinite(obstacles), axis=1)]
    ref = None if reference is None else np.asarray(reference, dtype=float).reshape(-1, 3)
    scenes = []
    extent = [obstacles] + [np.asarray(a).reshape(-1, 3) for a in (ref, trace) if a is not None]
    for q in q_list:
        line, joints = robot_polyline(robot, q)
        tp = robot.test_point_positions(q, test_points)
        r = np.array([p.d_min for p in test_points]).reshape(-1, 1)
        box = platform_box(robot, q) if robot.n_platform == 3 else None
        scenes.append((line, joints, tp, r, box))
        extent += [line, tp - r, tp + r] + ([box.reshape(-1, 3)] if box is not None else [])
    allp = np.vstack([e for e in extent if e is not None and len(e)])
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    lo[2] = min(lo[2], 0.0)
    span = hi - lo

    n = max(len(q_list), 1)
    long = span[1] > 1.8 * span[0]  # a scene stretched along y: stack the views
    size, grid = ((10.0, 3.6 * n + 0.6), (n, 1)) if long else ((5.2 * n, 5.0), (1, n))
    fig = Figure(figsize=size, layout="constrained")
    for k, (line, joints, tp, r, box) in enumerate(scenes):
        ax = fig.add_subplot(*grid, k + 1, projection="3d", computed_zorder=False)
        if box is not None:
            ax.add_collection3d(
                Poly3DCollection(
                    box, facecolor="0.6", edgecolor="0.3", alpha=0.25, linewidth=0.6, zorder=1
                )
            )
        for c, rad in zip(tp, r[:, 0], strict=True):
            _sphere(ax, c, rad, SPHERE_COLOR, 0.15, zorder=2)
        if ref is not None and len(ref) > 1:
            ax.plot(*ref.T, color=REFERENCE_COLOR, lw=2.5, zorder=3)
        if trace is not None:
            ax.plot(*np.asarray(trace).T, color="k", lw=0.9, ls=":", zorder=3)
        ax.plot(*line.T, color=ROBOT_COLOR, lw=5, solid_capstyle="round", zorder=4)
        ax.scatter(*joints.T, color="k", s=18, depthshade=False, zorder=5)
        ax.scatter(*tp.T, color=SPHERE_COLOR, s=6, depthshade=False, zorder=5)
        ax.scatter(*line[-1], color="tab:red", s=30, depthshade=False, zorder=6)
        for c in obstacles:
            _sphere(ax, c, OBSTACLE_RADIUS, OBSTACLE_COLOR, 0.95, zorder=7)
        if ref is not None and len(ref) == 1:
            ax.plot(*ref.T, **_STAR, ms=16, zorder=8)
        _equal_box(ax, lo, hi, zoom=1.6 if long else 1.05)
        ax.view_init(elev=22, azim=-32 if long else -55)
        ax.set_proj_type("ortho")
        for artist in (*ax.collections, *ax.lines):  # zoomed views reach past the square axes
            artist.set_clip_on(False)
            artist.set_in_layout(False)
        ax.set(xlabel="x [m]", ylabel="y [m]", zlabel="z [m]")
        ax.tick_params(labelsize=8)
        ax.set_title(labels[k] if k < len(labels) else f"configuration {k + 1}")
    handles = _legend_handles(len(obstacles) > 0, ref, trace is not None)
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=9)
    if title:
        fig.suptitle(title)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=DPI)
    return out
