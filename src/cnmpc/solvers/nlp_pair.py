"""A cold and a warm ``nlpsol`` of one interior-point plugin on one NLP, interpreted or
compiled: what the ipopt and fatrop backends share."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import casadi as cs

from cnmpc.solvers.codegen import as_codegen_options, compiled_nlpsol


@dataclass(frozen=True, eq=False)
class SolverPair:
    """Two solvers of the same NLP: ``cold`` for a first guess, ``warm`` for a guess shifted
    from the last solution; ``build_time_s`` and ``load_time_s`` of their compiled code [s]
    (0.0 without code generation or on a cache hit)."""

    cold: cs.Function
    warm: cs.Function
    build_time_s: float
    load_time_s: float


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
    user = dict(options or {})
    codegen = as_codegen_options(user.pop("codegen", False))
    warm = {**defaults, **user, **{k: v for k, v in warm_defaults.items() if k not in user}}
    cold = {k: v for k, v in {**defaults, **user}.items() if k not in warm_only}
    solvers, build_s, load_s = [], 0.0, 0.0
    own = {"cold": {}, "warm": dict(warm_casadi_options or {})}
    for kind, plugin_options in (("cold", cold), ("warm", warm)):
        name = f"{plugin}_{kind}"
        opts = {**casadi_options, **own[kind], plugin: plugin_options}
        if codegen is None:
            solvers.append(cs.nlpsol(name, plugin, nlp, opts))
            continue
        # Both share one library: the plugin's own options are not part of its key.
        built = compiled_nlpsol(name, plugin, nlp, opts, codegen)
        solvers.append(built.solver)
        build_s += built.build_time_s
        load_s += built.load_time_s
    return SolverPair(solvers[0], solvers[1], build_s, load_s)
