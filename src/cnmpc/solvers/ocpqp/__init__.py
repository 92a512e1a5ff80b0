"""A structure-exploiting interior-point QP solver for the RTI's stage-ordered QP, in C.

The solver is C (Riccati recursion, Mehrotra predictor-corrector; ``ocpqp.h`` lists its four
files), compiled once per machine with ``-O3 -march=native`` into one library in the cache
(:mod:`.native`); :mod:`.solver` maps CasADi's ``conic`` data onto its stage blocks.
"""

from cnmpc.solvers.ocpqp.solver import (
    OcpQp,
    OcpQpSettings,
    riccati_available,
    riccati_unavailable,
)

__all__ = ["OcpQp", "OcpQpSettings", "riccati_available", "riccati_unavailable"]
