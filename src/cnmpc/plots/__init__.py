"""PNG figures of runs (matplotlib ``Figure`` objects, Agg, no pyplot state)."""

from cnmpc.plots.paper import plot_compute_times, plot_path_velocity, plot_yz
from cnmpc.plots.run import plot_run
from cnmpc.plots.scene3d import plot_scene

__all__ = ["plot_compute_times", "plot_path_velocity", "plot_run", "plot_scene", "plot_yz"]
