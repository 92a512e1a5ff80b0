"""Draw a :class:`~cnmpc.viz.scene.Scene` with viser and move it to a :class:`Frame`.

Used by the live viewer (a running server) and by the HTML export (a recording of the same
server's scene messages), so both show the same picture.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from cnmpc.viz import style
from cnmpc.viz.bodies import Box, Capsule, Mesh
from cnmpc.viz.collision_draw import add_collision_spheres, add_primitive, sphere_centres
from cnmpc.viz.scene import Frame, Scene
from cnmpc.viz.spheres import add_spheres

if TYPE_CHECKING:
    import viser

_FOV = np.deg2rad(45.0)  # vertical field of view of the initial camera


def _wxyz(R: np.ndarray) -> np.ndarray:
    """Quaternion (w, x, y, z) of a rotation matrix."""
    from viser import transforms

    return transforms.SO3.from_matrix(R).wxyz


def _polyline(api: Any, name: str, points: np.ndarray, color: Any, width: float) -> Any:
    """A line through ``points`` (m, 3) [m], ``width`` in screen pixels."""
    return api.add_line_segments(
        name, _segments(points), colors=color, thickness=width, thickness_units="screen"
    )


def _segments(points: np.ndarray) -> np.ndarray:
    """A polyline (k, 3) as k − 1 segments (k − 1, 2, 3); one degenerate segment if k < 2."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(p) < 2:
        p = np.vstack([p, p]) if len(p) else np.zeros((2, 3))
    return np.stack([p[:-1], p[1:]], axis=1)


def _add_body(api: Any, body: Capsule | Box | Mesh) -> Any:
    """One robot shape as a scene node named ``/robot/<name>``."""
    import trimesh

    name = f"/robot/{body.name}"
    if isinstance(body, Capsule):
        m = trimesh.creation.capsule(height=body.length, radius=body.radius, count=[12, 12])
        return api.add_mesh_simple(name, m.vertices, m.faces, color=style.ROBOT, **style.NO_SHADOW)
    if isinstance(body, Box):
        return api.add_box(name, color=body.color, dimensions=body.size, **style.NO_SHADOW)
    return api.add_mesh_simple(
        name, body.vertices, body.faces, color=body.color, opacity=body.opacity, **style.NO_SHADOW
    )


def camera_view(scene: Scene, frames: list[Frame]) -> tuple[np.ndarray, np.ndarray]:
    """A camera position and look-at point [m] that show the whole run, seen from −x and −y (a long run: from +x)
    (the arm reaches towards −x): the bounding sphere of everything drawn fills the view."""
    parts = [scene.reference.reshape(-1, 3)]
    if scene.trace is not None:
        parts.append(scene.trace.reshape(-1, 3))
    for f in frames[:: max(1, len(frames) // 20)] + frames[-1:]:
        parts += [f.links[:, :3, 3], f.obstacles, f.points]
    allp = np.vstack([p for p in parts if len(p)])
    margin = float(scene.radii.max()) if len(scene.radii) else 0.0  # the test-point spheres
    lo, hi = allp.min(axis=0) - margin, allp.max(axis=0) + margin
    lo[2] = min(lo[2], 0.0)
    centre = (lo + hi) / 2.0
    radius = max(float(np.linalg.norm(hi - lo)) / 2.0, 0.3)
    long = (hi - lo)[1] > 1.8 * (hi - lo)[0]
    azim, elev = np.deg2rad(-25.0 if long else -120.0), np.deg2rad(25.0)
    direction = np.array([np.cos(elev) * np.cos(azim), np.cos(elev) * np.sin(azim), np.sin(elev)])
    dist = radius / np.sin(_FOV / 2.0) * (0.8 if long else 1.0)
    return centre + dist * direction, centre


class ViserScene:
    """The nodes of one scene on a viser server, moved with :meth:`show`."""

    def __init__(self, server: viser.ViserServer, scene: Scene) -> None:
        api = server.scene
        self._server = server
        self._scene = scene
        server.scene.set_up_direction("+z")
        # Shadows cost a render pass per light; software WebGL (CI, laptops) needs the frames.
        api.configure_default_lights(cast_shadow=False)
        self._floor(scene)
        self._bodies = [(b, _add_body(api, b)) for b in scene.bodies]
        self._spheres = add_spheres(
            api, "/test_points", scene.radii, style.TEST_POINT, style.TEST_POINT_OPACITY
        )
        self._obstacles: list[Any] = []
        self._collision = (
            add_collision_spheres(api, scene.sphere_radii, visible=False)
            if scene.sphere_radii is not None
            else []
        )
        for i, prim in enumerate(scene.primitives):
            add_primitive(api, f"/scene/{i}", prim)
        if len(scene.reference) > 1:
            _polyline(api, "/reference", scene.reference, style.REFERENCE, style.REFERENCE_WIDTH)
        else:
            api.add_icosphere(
                "/reference",
                radius=style.TARGET_RADIUS,
                color=style.REFERENCE,
                position=scene.reference[0],
                **style.NO_SHADOW,
            )
        if scene.target is not None:
            api.add_frame(
                "/target",
                axes_length=0.12,
                axes_radius=0.006,
                position=scene.target[:3, 3],
                wxyz=_wxyz(scene.target[:3, :3]),
            )
        if scene.trace is not None and len(scene.trace) > 1:
            _polyline(api, "/trace", scene.trace, style.TRACE, style.TRACE_WIDTH)
        self._prediction = _polyline(
            api, "/prediction", np.zeros((2, 3)), style.PREDICTION, style.PREDICTION_WIDTH
        )
        self._last_obstacles: np.ndarray | None = None

    def _floor(self, scene: Scene) -> None:
        """A light floor grid under the reference and the robot's start, on 0.5 m cells."""
        pts = np.vstack([scene.reference.reshape(-1, 3), np.zeros((1, 3))])
        lo, hi = pts[:, :2].min(axis=0) - 1.0, pts[:, :2].max(axis=0) + 1.0
        size = np.ceil((hi - lo) / 0.5) * 0.5
        self._server.scene.add_grid(
            "/floor",
            width=float(size[0]),
            height=float(size[1]),
            plane="xy",
            cell_size=0.5,
            section_size=1.0,
            cell_color=style.GRID,
            section_color=style.GRID_SECTION,
            position=(float(lo[0] + size[0] / 2), float(lo[1] + size[1] / 2), 0.0),
        )

    def look_at(self, frames: list[Frame]) -> None:
        """Point the initial camera of new clients (and of a recording) at the whole run."""
        position, target = camera_view(self._scene, frames)
        self._server.initial_camera.position = tuple(position)
        self._server.initial_camera.look_at = tuple(target)
        self._server.initial_camera.up = (0.0, 0.0, 1.0)
        self._server.initial_camera.fov = float(_FOV)

    def show(self, frame: Frame) -> None:
        """Move the robot, spheres, obstacles and prediction to ``frame``."""
        with self._server.atomic():
            for body, node in self._bodies:
                T = frame.links[body.link] @ body.pose
                node.position, node.wxyz = T[:3, 3], _wxyz(T[:3, :3])
            for node, p in zip(self._spheres, frame.points, strict=True):
                node.position = p
            self._show_obstacles(frame.obstacles)
            self._prediction.points = _segments(frame.predicted)
            if self._collision:
                sc = self._scene
                centres = sphere_centres(sc.sphere_links, sc.sphere_centres, frame.links)
                for node, c in zip(self._collision, centres, strict=True):
                    node.position = c

    def show_collision_spheres(self, visible: bool) -> None:
        """Show or hide the robot's collision spheres (the live viewer's checkbox)."""
        with self._server.atomic():
            for node in self._collision:
                node.visible = visible

    def _show_obstacles(self, obstacles: np.ndarray) -> None:
        """Obstacle spheres, added as needed and hidden when unused; unchanged ones are not
        re-sent (most scenes have static obstacles)."""
        last = self._last_obstacles
        if last is not None and last.shape == obstacles.shape and np.array_equal(last, obstacles):
            return
        api = self._server.scene
        while len(self._obstacles) < len(obstacles):
            self._obstacles.append(
                api.add_icosphere(
                    f"/obstacles/{len(self._obstacles)}",
                    radius=style.OBSTACLE_RADIUS,
                    color=style.OBSTACLE,
                    subdivisions=2,
                    **style.NO_SHADOW,
                )
            )
        for i, node in enumerate(self._obstacles):
            if i < len(obstacles):
                node.position, node.visible = obstacles[i], True
            else:
                node.visible = False
        self._last_obstacles = obstacles.copy()
