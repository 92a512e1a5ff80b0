"""SQP real-time iteration: one structured QP per control step (see ``docs/solvers.md``)."""

from cnmpc.solvers.rti.backend import RtiBackend
from cnmpc.solvers.rti.options import RtiOptions

__all__ = ["RtiBackend", "RtiOptions"]
