"""The cnmpc error hierarchy.

Every error that cnmpc raises on purpose derives from :class:`CnmpcError`, so a caller can catch
one type. Errors about the caller's input also derive from :class:`ValueError`.
"""

from __future__ import annotations


class CnmpcError(Exception):
    """Base class of every error that cnmpc raises on purpose."""


class InputError(CnmpcError, ValueError):
    """An argument has the wrong shape, type or value. The message names it and what is allowed."""


class RobotModelError(InputError):
    """A robot description (DH table, URDF, link name) is invalid."""


class ScenarioError(InputError):
    """A scenario name or scenario file is invalid."""


class BackendUnavailableError(CnmpcError):
    """A solver backend is unknown or needs an optional dependency that is not installed."""


class ServoError(CnmpcError):
    """The servo-rate stream could not be planned (the trajectory generator failed)."""
