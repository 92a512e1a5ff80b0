"""The reliability campaign: random scenes, run in parallel, summarised."""

from cnmpc.campaign.runner import SceneResult, run_local, run_ray, run_scene
from cnmpc.campaign.scenes import SceneSpec, build_scenario, draw_scene
from cnmpc.campaign.summary import summarize, write_outputs

__all__ = [
    "SceneResult",
    "SceneSpec",
    "build_scenario",
    "draw_scene",
    "run_local",
    "run_ray",
    "run_scene",
    "summarize",
    "write_outputs",
]
