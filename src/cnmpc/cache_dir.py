"""Where cnmpc keeps what is slow to compute: compiled solver code, fitted collision spheres."""

from __future__ import annotations

import os
from pathlib import Path

#: The environment variable that moves the cache.
CACHE_ENV = "CNMPC_CACHE_DIR"


def cache_dir() -> Path:
    """``$CNMPC_CACHE_DIR``, or ``~/.cache/cnmpc``."""
    env = os.environ.get(CACHE_ENV)
    return Path(env) if env else Path.home() / ".cache" / "cnmpc"
