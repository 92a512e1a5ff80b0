"""The solver-backend interface: every backend solves the same :class:`Transcription`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from cnmpc.ocp.transcription import Transcription


@dataclass(frozen=True, eq=False)
class Guess:
    """A primal-dual starting point (dual parts may be ``None``)."""

    w: np.ndarray
    lam_w: np.ndarray | None = None
    lam_g: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class SolveResult:
    """What a backend returns for one solve.

    Attributes:
        w, lam_w, lam_g: primal solution and multipliers.
        success: the solver reports a usable solution.
        status: the solver's own status text.
        iterations: iterations (QPs for RTI).
        solve_time_ms: wall time of the solver call [ms].
    """

    w: np.ndarray
    lam_w: np.ndarray
    lam_g: np.ndarray
    success: bool
    status: str
    iterations: int
    solve_time_ms: float


class Backend(Protocol):
    """A solver for one transcription, built once and called every control step.

    Attributes:
        build_time_s: generating and compiling C code while building [s]; 0.0 when the
            compiled library came from the cache or without code generation.
        load_time_s: loading compiled code into the solver [s]; 0.0 without code generation.
    """

    name: str
    transcription: Transcription
    build_time_s: float
    load_time_s: float

    def solve(self, p: np.ndarray, lbw: np.ndarray, ubw: np.ndarray, guess: Guess) -> SolveResult:
        """Solve for parameters ``p`` and variable bounds, from ``guess``."""
        ...


@runtime_checkable
class SplitBackend(Backend, Protocol):
    """A backend whose step splits into a preparation that does not need the measured state
    and a short feedback that does (real-time iteration). ``solve`` = ``prepare`` +
    ``feedback``."""

    def prepare(self, p: np.ndarray, guess: Guess) -> None:
        """Everything that needs only the parameters and the (shifted) guess."""
        ...

    def feedback(self, lbw: np.ndarray, ubw: np.ndarray) -> SolveResult:
        """The rest, for the variable bounds that pin ``x_0`` to the measurement. Raises
        ``RuntimeError`` without a ``prepare`` first."""
        ...
