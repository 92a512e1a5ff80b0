"""Backends register by name; optional ones by optional import (qpsolvers' pattern)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from cnmpc.errors import BackendUnavailableError, InputError
from cnmpc.ocp.transcription import Transcription
from cnmpc.solvers.base import Backend

Factory = Callable[[Transcription, Mapping[str, Any] | None], Backend]


def _ipopt(tr: Transcription, opts: Mapping[str, Any] | None) -> Backend:
    from cnmpc.solvers.ipopt import IpoptBackend

    return IpoptBackend(tr, opts)


BACKENDS: dict[str, Factory] = {"ipopt": _ipopt}


def available_backends() -> list[str]:
    """Names of the registered backends."""
    return sorted(BACKENDS)


def make_backend(
    name: str, transcription: Transcription, options: Mapping[str, Any] | None = None
) -> Backend:
    """Build the backend ``name`` for ``transcription``."""
    if not isinstance(name, str) or name not in BACKENDS:
        raise InputError(f"unknown solver {name!r}; available: {', '.join(available_backends())}")
    try:
        return BACKENDS[name](transcription, options)
    except ImportError as exc:  # an optional dependency is missing
        raise BackendUnavailableError(f"solver {name!r} needs a missing package: {exc}") from exc
