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


def _fatrop(tr: Transcription, opts: Mapping[str, Any] | None) -> Backend:
    from cnmpc.solvers.fatrop import FatropBackend

    return FatropBackend(tr, opts)


def _rti(tr: Transcription, opts: Mapping[str, Any] | None) -> Backend:
    from cnmpc.solvers.rti import RtiBackend

    return RtiBackend(tr, opts)


BACKENDS: dict[str, Factory] = {"ipopt": _ipopt, "fatrop": _fatrop, "rti": _rti}


def available_backends() -> list[str]:
    """Names of the registered backends."""
    return sorted(BACKENDS)


def make_backend(
    name: str, transcription: Transcription, options: Mapping[str, Any] | None = None
) -> Backend:
    """Build the backend ``name`` for ``transcription``."""
    if not isinstance(name, str) or name not in BACKENDS:
        raise InputError(f"unknown solver {name!r}; available: {', '.join(available_backends())}")
    if options is not None and not isinstance(options, Mapping):
        raise InputError(
            f"solver_options must be a mapping of option names to values or None, "
            f"got {type(options).__name__}"
        )
    try:
        return BACKENDS[name](transcription, options)
    except ImportError as exc:  # an optional dependency is missing
        raise BackendUnavailableError(f"solver {name!r} needs a missing package: {exc}") from exc
    except RuntimeError as exc:  # CasADi rejects an option while building the solver
        detail = str(exc).strip().splitlines()[-1][:300]
        raise InputError(
            f"solver {name!r} rejected solver_options {dict(options or {})}: {detail}"
        ) from None
