"""Colours and sizes of the 3-D viewer, after the paper's Fig. 1 and 2.

Colours are RGB 0–255. They are chosen far apart in hue so that a test can find each kind of
object in a screenshot by its colour: grey robot, translucent blue test-point spheres, green
obstacles, yellow reference, red predicted path, magenta collision spheres, teal scene
primitives.
"""

from __future__ import annotations

from typing import Final

RGB = tuple[int, int, int]

ROBOT: Final[RGB] = (96, 96, 104)
PLATFORM: Final[RGB] = (150, 150, 158)
TEST_POINT: Final[RGB] = (40, 90, 235)
TEST_POINT_OPACITY: Final = 0.22
OBSTACLE: Final[RGB] = (20, 170, 20)
REFERENCE: Final[RGB] = (240, 190, 0)
PREDICTION: Final[RGB] = (225, 30, 30)
TRACE: Final[RGB] = (40, 40, 40)
COLLISION_SPHERE: Final[RGB] = (200, 60, 200)
COLLISION_SPHERE_OPACITY: Final = 0.35
PRIMITIVE: Final[RGB] = (60, 170, 190)
PRIMITIVE_OPACITY: Final = 0.45
GRID: Final[RGB] = (226, 226, 226)
GRID_SECTION: Final[RGB] = (200, 200, 200)

LINK_RADIUS: Final = 0.06  # capsule radius of a link without a mesh [m]
OBSTACLE_RADIUS: Final = 0.04  # drawn radius of an obstacle point [m]
TARGET_RADIUS: Final = 0.05  # marker of a pose target [m]
REFERENCE_WIDTH: Final = 4.0  # line widths [px]
PREDICTION_WIDTH: Final = 3.0
TRACE_WIDTH: Final = 1.5
HALFSPACE_SIZE: Final = 3.0  # side of the square drawn for a half-space's plane [m]
HALFSPACE_THICKNESS: Final = 0.01  # [m], drawn on the solid side

#: Shadows cost a render pass per light; software WebGL (CI, laptops) needs the frames.
NO_SHADOW = {"cast_shadow": False, "receive_shadow": False}
