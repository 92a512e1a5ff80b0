"""Rows of translucent sphere nodes in the viewer: test points, collision spheres."""

from __future__ import annotations

from typing import Any

import numpy as np

from cnmpc.viz import style


def add_spheres(
    api: Any, prefix: str, radii: np.ndarray, color: Any, opacity: float, visible: bool = True
) -> list[Any]:
    """One sphere node per radius [m], named ``<prefix>/<i>``, without shadows."""
    return [
        api.add_icosphere(
            f"{prefix}/{i}",
            radius=float(r),
            color=color,
            opacity=opacity,
            subdivisions=2,
            visible=visible,
            **style.NO_SHADOW,
        )
        for i, r in enumerate(radii)
    ]
