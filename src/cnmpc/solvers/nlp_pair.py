"""A cold and a warm ``nlpsol`` of one interior-point plugin on one NLP, interpreted or
compiled: what the ipopt and fatrop backends share."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import casadi as cs

from cnmpc.solvers.codegen import CodegenOptions, as_codegen_options, compiled_nlpsol


@dataclass(frozen=True, eq=False)
class SolverPair:
    """Two solvers of the same NLP: ``cold`` for a first guess, ``warm`` for a guess shifted
    from the last solution; ``build_time_s`` and ``load_time_s`` of their compiled code [s]
    (0.0 without code generation or on a cache hit)."""

    cold: cs.Function
    warm: cs.Function
    build_time_s: float
    load_time_s: float


@dataclass(frozen=True)
class PluginOptions:
    """The plugin's options of the cold and of the warm solver, and the code generation."""

    cold: dict[str, Any]
    warm: dict[str, Any]
    codegen: CodegenOptions | None


@dataclass(frozen=True, eq=False)
class BuiltSolver:
    """One ``nlpsol`` and the times of its compiled code [s] (0.0 without code generation)."""

    solver: cs.Function
    build_time_s: float
    load_time_s: float


def plugin_options(
    options: Mapping[str, Any] | None,
    defaults: Mapping[str, Any],
    warm_defaults: Mapping[str, Any],
    warm_only: tuple[str, ...] = (),
) -> PluginOptions:
    """Merge the caller's ``options`` (the plugin's own plus ``codegen``) over ``defaults``;
    the warm solver also gets ``warm_defaults`` where the caller set none; ``warm_only``
    options are left out of the cold solver (see :func:`cold_and_warm`)."""
    user = dict(options or {})
    codegen = as_codegen_options(user.pop("codegen", False))
    warm = {**defaults, **user, **{k: v for k, v in warm_defaults.items() if k not in user}}
    cold = {k: v for k, v in {**defaults, **user}.items() if k not in warm_only}
    return PluginOptions(cold, warm, codegen)


def build_solver(
    name: str,
    plugin: str,
    nlp: dict[str, cs.SX],
    casadi_options: Mapping[str, Any],
    plugin_opts: Mapping[str, Any],
    codegen: CodegenOptions | None,
) -> BuiltSolver:
    """``nlpsol(name, plugin, nlp, {**casadi_options, plugin: plugin_opts})``, on compiled
    code when ``codegen`` is given (one library per NLP: the plugin's own options are not part
    of its key, so solvers differing only in them share it)."""
    opts = {**casadi_options, plugin: dict(plugin_opts)}
    if codegen is None:
        return BuiltSolver(cs.nlpsol(name, plugin, nlp, opts), 0.0, 0.0)
    built = compiled_nlpsol(name, plugin, nlp, opts, codegen)
    return BuiltSolver(built.solver, built.build_time_s, built.load_time_s)


def cold_and_warm(
    plugin: str,
    nlp: dict[str, cs.SX],
    casadi_options: Mapping[str, Any],
    options: Mapping[str, Any] | None,
    defaults: Mapping[str, Any],
    warm_defaults: Mapping[str, Any],
    warm_only: tuple[str, ...] = (),
    warm_casadi_options: Mapping[str, Any] | None = None,
) -> SolverPair:
    """Build the pair.

    Args:
        plugin: ``"ipopt"`` or ``"fatrop"``.
        nlp: the NLP as ``nlpsol`` takes it.
        casadi_options: ``nlpsol``'s own options (not the plugin's).
        options: the caller's: the plugin's options, plus ``codegen`` (``True`` or a
            :class:`~cnmpc.solvers.codegen.CodegenOptions`) for compiled C.
        defaults: plugin options under the caller's.
        warm_defaults: plugin options the warm solver adds where the caller set none.
        warm_only: plugin options that only the warm solver gets (the cold solve is the
            controller's warm-up, run to convergence before the loop starts).
        warm_casadi_options: ``nlpsol`` options that only the warm solver gets.
    """
    merged = plugin_options(options, defaults, warm_defaults, warm_only)
    warm_casadi = {**casadi_options, **(warm_casadi_options or {})}
    cold, warm = (
        build_solver(f"{plugin}_{kind}", plugin, nlp, nlpsol_opts, opts, merged.codegen)
        for kind, nlpsol_opts, opts in (
            ("cold", casadi_options, merged.cold),
            ("warm", warm_casadi, merged.warm),
        )
    )
    return SolverPair(
        cold.solver,
        warm.solver,
        cold.build_time_s + warm.build_time_s,
        cold.load_time_s + warm.load_time_s,
    )
