"""What the clearance guard checks beyond the obstacle points: the robot's sphere pairs and its
spheres against the scene's primitives, at a configuration."""

from __future__ import annotations

import numpy as np

from cnmpc.control.clearance_guard import Clearances
from cnmpc.native_clock import NativeClock
from cnmpc.ocp.collision_bodies import ClearanceMap
from cnmpc.ocp.transcription import Transcription
from cnmpc.solvers.codegen import CodegenOptions, compile_library
from cnmpc.solvers.codegen_entry import CodegenEntry, codegen_entry


def sphere_clearances(tr: Transcription, codegen: CodegenOptions | None) -> ClearanceMap | None:
    """The map of every sphere pair's and sphere's clearance that a control step evaluates
    (to choose the collision slots along the plan, and in the guard): on generated C of
    ``Bodies.clearances_fun`` when ``codegen`` is given (compiled once, cached on disk: ~0.6 s
    the first time; then 5× faster per call on panda-self-collision, the same values), else
    interpreted. ``None`` when the step needs no sphere clearances."""
    return compiled_sphere_clearances(tr, codegen)[0]


def compiled_sphere_clearances(
    tr: Transcription, codegen: CodegenOptions | None, clock: NativeClock | None = None
) -> tuple[ClearanceMap | None, CodegenEntry | None]:
    """:func:`sphere_clearances` and, when compiled, its generated function's C entry point
    (for the guard's first check in C, ``control/guard_first.py``); ``clock`` (optional) times
    the evaluations."""
    col = tr.collision
    if col is None or not (col.needs_prediction or col.has_constraints):
        return None, None
    fun = col.bodies.clearances_fun
    if codegen is None:
        return ClearanceMap(col.bodies, fun, clock), None
    lib = compile_library(fun.name(), [fun], codegen)
    compiled = ClearanceMap(col.bodies, lib.functions[fun.name()], clock)
    return compiled, codegen_entry(lib.path, fun.name())


def checked_columns(tr: Transcription) -> np.ndarray | None:
    """Which of the sphere clearances (``Bodies.clearances_fun``'s result) the guard checks,
    in the order :func:`collision_clearances` gives them; ``None`` if none."""
    col = tr.collision
    if col is None or not col.has_constraints:
        return None
    n_pairs = len(col.bodies.pairs)
    n_all = col.bodies.clearances_fun.nnz_out(0)
    parts = []
    if col.self_constraint and col.n_self:
        parts.append(np.arange(n_pairs))
    if col.scene_constraint and col.n_prims:
        parts.append(np.arange(n_pairs, n_all))
    return np.concatenate(parts) if parts else np.zeros(0, dtype=int)


def collision_clearances(tr: Transcription, along: ClearanceMap | None = None) -> Clearances | None:
    """``Q (m, n) -> (m, k)`` clearances [m] at m configurations of every pair the OCP
    constrains (all sphere pairs, not only the slotted ones; every sphere against every
    primitive), or ``None`` if there are none.

    Args:
        tr: the transcription, with its collision slots.
        along: the map that evaluates them (:func:`sphere_clearances`); default the bodies'
            interpreted one.
    """
    col = tr.collision
    if col is None or not col.has_constraints:
        return None
    along = along or col.bodies.clearances_along
    use_self = bool(col.self_constraint and col.n_self)
    use_scene = bool(col.scene_constraint and col.n_prims)

    def clearances(Q: np.ndarray) -> np.ndarray:
        own, scene = along(np.atleast_2d(Q))  # one CasADi call
        parts = []
        if use_self:
            parts.append(own)
        if use_scene:
            parts.append(scene.reshape(len(scene), -1))
        return np.concatenate(parts, axis=1)

    return clearances
