"""3-D viewer: live (``cnmpc run NAME --view``) and self-contained HTML replays
(``cnmpc replay DIR/log.npz --html out.html``), both drawn with viser (the ``viz`` extra).

:mod:`cnmpc.viz.scene` (with the bodies of :mod:`cnmpc.viz.bodies`) describes what is drawn without any 3-D library; the viser parts are
imported only when used.
"""

from cnmpc.viz.bodies import Box, Capsule, Mesh
from cnmpc.viz.scene import Frame, Replay, Scene, build_scene, replay_from_log

__all__ = ["Box", "Capsule", "Frame", "Mesh", "Replay", "Scene", "build_scene", "replay_from_log"]
