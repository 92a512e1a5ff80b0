"""CasADi C code generation, compiled once and cached on disk.

Generated C for these NLPs is large (a 10-stage problem with obstacles is ~7 MB, mostly the
Lagrangian Hessian) and gcc needs minutes for it on a loaded 2-core machine, so the compiled
library is kept under ``$CNMPC_CACHE_DIR`` (default ``~/.cache/cnmpc``) and reused. The key
hashes everything the machine code depends on: the serialized CasADi functions (their whole
expression graphs), the CasADi version, the compiler and its version, the flags and, with
``-march=native``, the host CPU. A changed problem gets a new key; nothing is ever
overwritten, so a library path always holds the same code (``dlopen`` caches by path).

Each function goes into its own C file so that the files compile in parallel; they are linked
into one shared library per key. Generated code that calls a native library (CasADi's HPIPM QP
solver) names its headers, libraries and any source fixes in :class:`NativeDeps`, which is
part of the key.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import re
import subprocess
import tempfile
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import casadi as cs

from cnmpc.cache_dir import cache_dir
from cnmpc.errors import BackendUnavailableError, CnmpcError, InputError
from cnmpc.ocp.transcription import Transcription
from cnmpc.toolchain import compiler_version, compiler_works, host_cpu

#: The environment switch of the default (see :func:`codegen_default_on`).
CODEGEN_ENV = "CNMPC_CODEGEN"
#: Bump when the layout of the cache or of the generated files changes.
FORMAT_VERSION = 1
_log = logging.getLogger("cnmpc")
#: Measured on fixed-pose-obstacles (docs/solvers.md): -O1 compiles about as fast as -O0 and
#: gives most of -O3's speed; -O2/-O3 add compile time for little gain on this straight-line code.
DEFAULT_FLAGS: tuple[str, ...] = ("-O1", "-march=native")


@dataclass(frozen=True)
class CodegenOptions:
    """How to compile generated code.

    Attributes:
        compiler: C compiler executable.
        flags: optimisation flags (``-fPIC -shared`` are added).
        cache_dir: where libraries are kept; ``None``: ``$CNMPC_CACHE_DIR`` or
            ``~/.cache/cnmpc``.
        jobs: compiler processes run in parallel; ``None``: the CPU count.
    """

    compiler: str = "gcc"
    flags: tuple[str, ...] = DEFAULT_FLAGS
    cache_dir: Path | None = None
    jobs: int | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.compiler, str) or not self.compiler:
            raise InputError(f"codegen compiler must be a non-empty string, got {self.compiler!r}")
        if not isinstance(self.flags, tuple) or not all(isinstance(f, str) for f in self.flags):
            raise InputError(f"codegen flags must be a tuple of strings, got {self.flags!r}")
        if self.jobs is not None and (not isinstance(self.jobs, int) or self.jobs < 1):
            raise InputError(f"codegen jobs must be an integer ≥ 1 or None, got {self.jobs!r}")


@dataclass(frozen=True)
class NativeDeps:
    """What generated code needs beyond libc: headers, libraries, and fixes to its text.

    Attributes:
        include_dirs: ``-I`` directories.
        library_dirs: ``-L`` directories, also the run-time search path (``-Wl,-rpath``).
        libraries: ``-l`` names.
        fixes: ``(old, new)`` replacements in the generated C; each must match somewhere (a
            fix that no longer matches means CasADi changed its code: an error, not a silent
            build of unfixed code).
    """

    include_dirs: tuple[str, ...] = ()
    library_dirs: tuple[str, ...] = ()
    libraries: tuple[str, ...] = ()
    fixes: tuple[tuple[str, str], ...] = ()

    def key(self) -> str:
        return json.dumps(
            [self.include_dirs, self.library_dirs, self.libraries, self.fixes], sort_keys=True
        )

    def compile_flags(self) -> list[str]:
        return [f"-I{d}" for d in self.include_dirs]

    def link_flags(self) -> list[str]:
        dirs = [f for d in self.library_dirs for f in (f"-L{d}", f"-Wl,-rpath,{d}")]
        return dirs + [f"-l{lib}" for lib in self.libraries]

    def fix(self, sources: Sequence[Path]) -> None:
        """Apply :attr:`fixes` to ``sources`` in place."""
        texts = {src: src.read_text() for src in sources}
        for old, new in self.fixes:
            hits = [src for src, text in texts.items() if old in text]
            if not hits:
                raise CnmpcError(f"generated code: the fix for {old[:60]!r} no longer applies")
            for src in hits:
                texts[src] = texts[src].replace(old, new)
        for src, text in texts.items():
            src.write_text(text)


class Library(NamedTuple):
    """A loaded compiled library.

    Attributes:
        path: the shared library.
        functions: name → :func:`casadi.external` function.
        build_time_s: generating and compiling C [s]; 0.0 when it came from the cache.
        load_time_s: loading it [s].
        cached: it was already compiled (no compiler call).
    """

    path: Path
    functions: dict[str, cs.Function]
    build_time_s: float
    load_time_s: float
    cached: bool


class CompiledSolver(NamedTuple):
    """An ``nlpsol`` on compiled code, with the times of getting there [s]."""

    solver: cs.Function
    path: Path
    build_time_s: float
    load_time_s: float
    cached: bool


@dataclass(frozen=True)
class _Build:
    """What one library build needs: its key and its functions."""

    name: str
    key: str
    functions: tuple[cs.Function, ...] = field(default_factory=tuple)
    deps: NativeDeps = field(default_factory=NativeDeps)


def as_codegen_options(value: object) -> CodegenOptions | None:
    """The ``codegen`` backend option: ``False``/``None`` (off), ``True`` (defaults) or a
    :class:`CodegenOptions`."""
    if value is None or value is False:
        return None
    if value is True:
        return CodegenOptions()
    if isinstance(value, CodegenOptions):
        return value
    raise InputError(f"codegen must be True, False or a CodegenOptions, got {value!r}")


def codegen_default_on() -> bool:
    """``$CNMPC_CODEGEN``: ``"1"`` or unset (generated code by default), ``"0"`` (interpreted
    by default: no first build, which takes seconds to minutes per problem)."""
    value = os.environ.get(CODEGEN_ENV, "1")
    if value not in ("0", "1"):
        raise InputError(f"${CODEGEN_ENV} must be 0 or 1, got {value!r}")
    return value == "1"


def codegen_choice(value: bool | CodegenOptions | None) -> CodegenOptions | None:
    """The ``codegen`` option resolved: ``None`` (the default) compiles where the default C
    compiler works (probed once per process; one log line when it does not) unless
    ``$CNMPC_CODEGEN=0``, ``True`` or a :class:`CodegenOptions` always compiles (a missing
    compiler is an error), ``False`` never."""
    if value is None:
        default = CodegenOptions()
        return default if codegen_default_on() and compiler_works(default.compiler) else None
    return as_codegen_options(value)


def cache_root(opts: CodegenOptions | None = None) -> Path:
    """The cache directory: ``opts.cache_dir``, ``$CNMPC_CACHE_DIR`` or ``~/.cache/cnmpc``."""
    if opts is not None and opts.cache_dir is not None:
        return Path(opts.cache_dir)
    return cache_dir()


def cache_key(payload: Sequence[str], opts: CodegenOptions) -> str:
    """A hex digest of ``payload`` (serialized functions, solver settings) and the build
    environment."""
    h = hashlib.sha256()
    env = [
        f"format={FORMAT_VERSION}",
        f"casadi={cs.__version__}",
        f"compiler={compiler_version(opts.compiler)}",
        f"flags={' '.join(opts.flags)}",
        f"cpu={host_cpu() if any(f.startswith('-march=native') for f in opts.flags) else ''}",
    ]
    for part in (*env, *payload):
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]", "_", name)[:60] or "lib"


def _function_payload(functions: Sequence[cs.Function]) -> list[str]:
    return [f"{f.name()}:{f.serialize()}" for f in functions]


def _compile(build: _Build, so: Path, opts: CodegenOptions) -> None:
    """Generate one C file per function, compile them in parallel, link ``so`` atomically."""
    so.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=so.parent, prefix=".build-") as tmp:
        work = Path(tmp)
        sources = []
        for f in build.functions:
            cg = cs.CodeGenerator(f"{f.name()}.c", {"with_header": False})
            cg.add(f)
            cg.generate(str(work) + os.sep)
            sources.append(work / f"{f.name()}.c")
        build.deps.fix(sources)
        cc = [opts.compiler, "-fPIC", *opts.flags]

        def obj(src: Path) -> Path:
            out = src.with_suffix(".o")
            _run([*cc, *build.deps.compile_flags(), "-c", str(src), "-o", str(out)])
            return out

        jobs = min(len(sources), opts.jobs or os.cpu_count() or 1)
        with ThreadPoolExecutor(max_workers=jobs) as pool:
            objects = list(pool.map(obj, sources))
        tmp_so = work / so.name
        link = [*build.deps.link_flags(), "-lm"]
        _run([*cc, "-shared", *map(str, objects), "-o", str(tmp_so), *link])
        os.replace(tmp_so, so)  # atomic: a concurrent reader sees no half-written library


def _run(cmd: list[str]) -> None:
    try:
        res = subprocess.run(cmd, capture_output=True, text=True, check=False)
    except FileNotFoundError:  # gone from PATH since compiler_version() saw it
        raise BackendUnavailableError(
            f"code generation needs the C compiler {cmd[0]!r}, which is not on PATH"
        ) from None
    if res.returncode != 0:
        raise CnmpcError(f"compiling generated code failed ({' '.join(cmd[:3])} …): {res.stderr}")


def _library_path(build: _Build, opts: CodegenOptions) -> Path:
    return cache_root(opts) / f"{_safe(build.name)}-{build.key[:20]}" / "lib.so"


def _ensure_built(build: _Build, opts: CodegenOptions) -> tuple[Path, float, bool]:
    so = _library_path(build, opts)
    if so.exists():
        return so, 0.0, True
    # One line, so that a first run that waits minutes for gcc says why (once per problem).
    _log.warning("cnmpc: compiling generated C for %s, once: cached in %s", build.name, so.parent)
    t0 = time.perf_counter()
    _compile(build, so, opts)
    meta = {"name": build.name, "key": build.key, "flags": list(opts.flags)}
    (so.parent / "meta.json").write_text(json.dumps(meta, indent=2) + "\n")
    return so, time.perf_counter() - t0, False


def compile_library(
    name: str,
    functions: Sequence[cs.Function],
    opts: CodegenOptions | None = None,
    deps: NativeDeps | None = None,
) -> Library:
    """Compile ``functions`` into one cached shared library and load each of them.

    Args:
        name: a label for the cache directory (not part of the key).
        functions: CasADi functions with distinct names.
        opts: compiler settings; ``None``: :class:`CodegenOptions` defaults.
        deps: headers, libraries and source fixes the generated code needs (part of the key).
    """
    deps = deps or NativeDeps()
    opts = opts or CodegenOptions()
    funcs = tuple(functions)
    if not funcs or not all(isinstance(f, cs.Function) for f in funcs):
        raise InputError("compile_functions needs a non-empty sequence of casadi.Function")
    names = [f.name() for f in funcs]
    if len(set(names)) != len(names):
        raise InputError(f"functions to compile must have distinct names, got {names}")
    # Without deps the key is what it was before they existed: no needless rebuilds.
    extra = [f"deps={deps.key()}"] if deps != NativeDeps() else []
    payload = [*extra, *_function_payload(funcs)]
    build = _Build(name, cache_key(payload, opts), funcs, deps)
    so, build_s, cached = _ensure_built(build, opts)
    t0 = time.perf_counter()
    loaded = {n: cs.external(n, str(so)) for n in names}
    return Library(so, loaded, build_s, time.perf_counter() - t0, cached)


def compile_functions(name: str, functions: Sequence[cs.Function]) -> dict[str, cs.Function]:
    """Compiled (cached) versions of ``functions``, by function name; same inputs and outputs.

    The stable entry point for backends; :func:`compile_library` also reports times.
    """
    return compile_library(name, functions).functions


def _nlp_dict(nlp: Transcription | Mapping[str, cs.SX]) -> dict[str, cs.SX]:
    return nlp.nlp() if isinstance(nlp, Transcription) else dict(nlp)


def _key_options(plugin: str, opts: Mapping[str, Any]) -> str:
    """The solver options that shape the generated functions: all but the plugin's own
    option dict and printing (those only steer the solver at run time)."""
    skip = {plugin, "print_time", "error_on_fail", "verbose"}
    shaped = {k: v for k, v in opts.items() if k not in skip and not k.startswith(f"{plugin}.")}
    return json.dumps(shaped, sort_keys=True, default=repr)


def _nlpsol_build(
    plugin: str, nlp: Mapping[str, cs.SX], opts: Mapping[str, Any], codegen: CodegenOptions
) -> _Build:
    oracle = cs.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]])
    payload = [f"plugin={plugin}", _key_options(plugin, opts), *_function_payload([oracle])]
    # Labelled by plugin, not solver name: solvers differing only in run-time options share it.
    return _Build(f"nlpsol_{plugin}", cache_key(payload, codegen))


def nlpsol_library_path(
    plugin: str,
    transcription: Transcription | Mapping[str, cs.SX],
    opts: Mapping[str, Any],
    codegen: CodegenOptions | None = None,
) -> Path:
    """Where :func:`compiled_nlpsol` keeps (or will keep) the library of this NLP."""
    codegen = codegen or CodegenOptions()
    return _library_path(_nlpsol_build(plugin, _nlp_dict(transcription), opts, codegen), codegen)


def compiled_nlpsol(
    name: str,
    plugin: str,
    transcription: Transcription | Mapping[str, cs.SX],
    opts: Mapping[str, Any],
    codegen: CodegenOptions | None = None,
) -> CompiledSolver:
    """``nlpsol(name, plugin, nlp, opts)`` on compiled code, cached on disk.

    On a cache miss the solver is built symbolically, its oracle and derivative functions
    (what ``solver.generate_dependencies`` writes) are compiled into one library, and the
    solver is rebuilt on that library with ``nlpsol(name, plugin, "lib.so", opts)``. On a hit
    only the last step runs. ``expand`` is dropped for the compiled solver: it would turn
    the compiled oracle back into an SX graph.

    Args:
        name: solver name.
        plugin: ``"ipopt"``, ``"fatrop"``, … (an ``nlpsol`` plugin).
        transcription: a :class:`Transcription` or an ``nlpsol`` problem dict (``x, p, f, g``).
        opts: ``nlpsol`` options.
        codegen: compiler settings; ``None``: defaults.
    """
    codegen = codegen or CodegenOptions()
    nlp = _nlp_dict(transcription)
    build = _nlpsol_build(plugin, nlp, opts, codegen)
    so = _library_path(build, codegen)
    build_s, cached = 0.0, so.exists()
    if not cached:
        t0 = time.perf_counter()
        symbolic = cs.nlpsol(name, plugin, nlp, dict(opts))
        deps = [symbolic.oracle()] + [symbolic.get_function(n) for n in symbolic.get_function()]
        _, build_s, cached = _ensure_built(_Build(build.name, build.key, tuple(deps)), codegen)
        build_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    compiled_opts = {k: v for k, v in opts.items() if k != "expand"}
    solver = cs.nlpsol(name, plugin, str(so), compiled_opts)
    return CompiledSolver(solver, so, build_s, time.perf_counter() - t0, cached)
