"""The C toolchain as the package's compiled parts see it: whether a compiler works, its
version and the CPU ``-march=native`` builds for (both in the caches' keys).

Apart from :mod:`cnmpc.solvers.codegen` so that the lowest layers (the point distances under
``ocp/``, :mod:`cnmpc.native_build`) can build C without importing the solvers.
"""

from __future__ import annotations

import functools
import logging
import platform
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

from cnmpc.errors import BackendUnavailableError

_log = logging.getLogger("cnmpc")


@functools.cache
def host_cpu() -> str:
    """The CPU model and its instruction-set flags (what ``-march=native`` compiles for)."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return f"{platform.machine()} {platform.processor()}"
    model = re.search(r"^model name\s*:\s*(.*)$", text, re.M)
    flags = re.search(r"^(?:flags|Features)\s*:\s*(.*)$", text, re.M)
    return " ".join(m.group(1).strip() for m in (model, flags) if m) or platform.machine()


@functools.cache
def compiler_works(compiler: str = "gcc") -> bool:
    """Whether ``compiler`` builds a shared library (probed once per process). When it does
    not, one line says so on the ``cnmpc`` logger (stderr without logging configured)."""
    exe = shutil.which(compiler)
    ok = False
    if exe is not None:
        with tempfile.TemporaryDirectory(prefix="cnmpc-probe-") as tmp:
            src = Path(tmp) / "probe.c"
            src.write_text("int cnmpc_probe(void) { return 0; }\n")
            cmd = [exe, "-fPIC", "-shared", str(src), "-o", str(Path(tmp) / "probe.so")]
            try:
                res = subprocess.run(cmd, capture_output=True, check=False, timeout=60)
                ok = res.returncode == 0
            except (OSError, subprocess.TimeoutExpired):
                ok = False
    if not ok:
        _log.warning(
            "cnmpc: no working C compiler %r: generated code off, interpreted fallback "
            "(and rti's QP is CasADi's HPIPM)",
            compiler,
        )
    return ok


@functools.cache
def compiler_version(compiler: str) -> str:
    """``compiler --version``'s first line; raises if the compiler is missing."""
    exe = shutil.which(compiler)
    if exe is None:
        raise BackendUnavailableError(
            f"code generation needs the C compiler {compiler!r}, which is not on PATH "
            "(install gcc, or pass CodegenOptions(compiler=...))"
        )
    out = subprocess.run([exe, "--version"], capture_output=True, text=True, check=False)
    return (out.stdout.splitlines() or ["unknown"])[0]
