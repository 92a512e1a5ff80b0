"""Solver backends behind one interface (:class:`Backend`), all on the same transcription."""

from cnmpc.solvers.base import Backend, Guess, SolveResult
from cnmpc.solvers.registry import available_backends, make_backend

__all__ = ["Backend", "Guess", "SolveResult", "available_backends", "make_backend"]
