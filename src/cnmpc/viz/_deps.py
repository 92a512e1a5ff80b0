"""The optional viewer dependency (viser), imported lazily."""

from __future__ import annotations

import contextlib
import io
import socket
from types import ModuleType
from typing import Any

from cnmpc.errors import CnmpcError

#: The message of every viewer call without the ``viz`` extra.
MISSING = "the viewer needs 'pip install cnmpc[viz]'"


def require_viser() -> ModuleType:
    """The ``viser`` module, or a :class:`CnmpcError` naming the extra to install."""
    try:
        import trimesh  # noqa: F401  (a viser dependency, used for the link meshes)
        import viser
    except ImportError:
        raise CnmpcError(MISSING) from None
    return viser


def free_port(host: str) -> int:
    """A TCP port that is free on ``host`` now (the OS's choice)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def start_server(host: str, port: int | None, quiet: bool) -> Any:
    """A viser server on ``host``:``port`` (a free port if None); ``quiet`` hides its banner."""
    viser = require_viser()
    port = free_port(host) if port is None else port
    out = io.StringIO() if quiet else None
    with contextlib.redirect_stdout(out) if out is not None else contextlib.nullcontext():
        return viser.ViserServer(host=host, port=port, verbose=not quiet)


def stop_server(server: Any, quiet: bool) -> None:
    """Stop a server from :func:`start_server`; ``quiet`` hides viser's goodbye line."""
    out = io.StringIO() if quiet else None
    with contextlib.redirect_stdout(out) if out is not None else contextlib.nullcontext():
        server.stop()
