"""The compiled rti step (generated C: linearisation, HPIPM QP, step) against the interpreted
one; its cache; and the interpreted fallback without a C compiler.

Horizon-2 problems keep the first builds to seconds (the full paper problems take minutes).
"""

from __future__ import annotations

import dataclasses
import logging
import math
from pathlib import Path

import numpy as np
import pytest

from cnmpc.control.controller import Controller
from cnmpc.errors import BackendUnavailableError, CnmpcError, InputError
from cnmpc.ocp.transcription import Transcription, transcribe
from cnmpc.scenarios import get_scenario
from cnmpc.solvers.base import Guess
from cnmpc.solvers.codegen import (
    CODEGEN_ENV,
    CodegenOptions,
    NativeDeps,
    codegen_default_on,
    compiler_works,
)
from cnmpc.solvers.ocpqp import riccati_available
from cnmpc.solvers.rti import RtiBackend, compiled
from cnmpc.solvers.rti.compiled import small_enough_to_compile
from cnmpc.solvers.rti.layout import qp_layout
from cnmpc.solvers.rti.linearise import gauss_newton_qp
from cnmpc.solvers.rti.stage_map import map_stages
from cnmpc.solvers.rti.stage_split import split_by_stage

H = 2  # horizon of the compiled test problems


@pytest.fixture(scope="module")
def cg(tmp_path_factory: pytest.TempPathFactory) -> CodegenOptions:
    """One cache for the module: each problem is compiled once."""
    return CodegenOptions(cache_dir=tmp_path_factory.mktemp("rti-cache"))


def _problem(name: str, **weights: float) -> Transcription:
    pb = dataclasses.replace(get_scenario(name).problem, horizon=H)
    if weights:
        pb = dataclasses.replace(pb, weights=dataclasses.replace(pb.weights, **weights))
    return transcribe(pb)


def _close(a: np.ndarray, b: np.ndarray, tol: float = 1e-9) -> bool:
    return bool(np.abs(a - b).max() <= tol * max(1.0, np.abs(b).max()))


@pytest.mark.parametrize("name", ["fixed-pose", "fixed-pose-obstacles", "mobile-trajectory"])
def test_compiled_step_equals_the_interpreted_one(
    first_step_of, name: str, cg: CodegenOptions
) -> None:
    """Six real-time iterations, each from the last one's result: the same iterate and
    multipliers to 1e-9 (relative to their size); the obstacle rows screened (8 of 48 per
    stage), the others not."""
    tr = _problem(name)
    fast = RtiBackend(tr, {"codegen": cg})
    slow = RtiBackend(tr, {"codegen": False})
    assert fast.compiled and not slow.compiled
    assert (fast._screen is not None) == (name == "fixed-pose-obstacles")
    fs = first_step_of(name, tr)
    p, lbw, ubw, guess = fs.p, fs.lbw, fs.ubw, Guess(fs.w0)
    steps = []
    for _ in range(6):
        a, b = fast.solve(p, lbw, ubw, guess), slow.solve(p, lbw, ubw, guess)
        assert a.success and b.success and a.status == b.status
        steps.append(np.abs(b.w - guess.w).max())
        assert _close(a.w, b.w) and _close(a.lam_w, b.lam_w) and _close(a.lam_g, b.lam_g)
        guess = Guess(b.w, b.lam_w, b.lam_g)
    assert steps[0] > 1e-4  # real QPs, not trivial ones


def test_compiled_sqp_iterations_equal_the_interpreted_ones(
    first_step_of, cg: CodegenOptions
) -> None:
    """With SQP iterations after the first QP (:mod:`cnmpc.solvers.rti.sqp`) each of them runs
    the compiled prepare and feedback: the same result as interpreted, to 1e-9."""
    tr = _problem("fixed-pose-obstacles")
    opts = {"max_iterations": 3, "tol": 1e-9, "max_first_step": math.inf}  # iterate the cold start
    fast = RtiBackend(tr, {**opts, "codegen": cg})
    slow = RtiBackend(tr, {**opts, "codegen": False})
    fs = first_step_of("fixed-pose-obstacles", tr)
    p, lbw, ubw, guess = fs.p, fs.lbw, fs.ubw, Guess(fs.w0)
    a, b = fast.solve(p, lbw, ubw, guess), slow.solve(p, lbw, ubw, guess)
    ra, rb = fast.last_sqp, slow.last_sqp
    assert a.success and b.success and ra is not None and rb is not None
    assert (ra.iterations, ra.reason) == (rb.iterations, rb.reason) and ra.iterations > 1
    assert _close(a.w, b.w) and _close(a.lam_w, b.lam_w) and _close(a.lam_g, b.lam_g)


def test_compiled_controller_sends_the_same_commands(cg: CodegenOptions) -> None:
    """Closed loop on fixed-pose-obstacles (horizon 2, the robot moved as commanded): the
    compiled controller's commands equal the interpreted one's to 1e-9 rad/s, guard included."""
    sc = get_scenario("fixed-pose-obstacles")
    pb = dataclasses.replace(sc.problem, horizon=H)
    fast = Controller(pb, "rti", {"codegen": cg})
    slow = Controller(pb, "rti", {"codegen": False})
    assert fast.backend.compiled and not slow.backend.compiled
    q, moved = sc.q0.copy(), 0.0
    for k in range(15):
        t = k * pb.Ts
        a = fast.step(q, t, sc.obstacles(t))
        b = slow.step(q, t, sc.obstacles(t))
        assert a.status == b.status and a.solver_status == b.solver_status
        np.testing.assert_allclose(a.v, b.v, rtol=0, atol=1e-9)
        moved += float(np.abs(b.v).max())
        q = b.q_next
    assert moved > 0.1  # the robot did move


def test_compiled_feedback_needs_prepare_and_reports_a_failed_qp(
    first_step_of, cg: CodegenOptions
) -> None:
    """Crossed bounds make HPIPM fail: the compiled feedback returns a failed result at the
    linearisation point (the interpreted QP raises, which the controller also counts as a
    failed solve; riccati reports them); a second feedback needs a new prepare."""
    tr = _problem("fixed-pose")
    fs = first_step_of("fixed-pose", tr)
    p, lbw, ubw, guess = fs.p, fs.lbw, fs.ubw, Guess(fs.w0)
    fast = RtiBackend(tr, {"codegen": cg, "qp_solver": "hpipm"})
    with pytest.raises(RuntimeError, match="prepare"):
        fast.feedback(lbw, ubw)
    bad_lb = lbw.copy()
    free = np.nonzero(ubw - lbw > 1.0)[0][0]
    bad_lb[free] = ubw[free] + 1.0
    fast.prepare(p, guess)
    res = fast.feedback(bad_lb, ubw)
    assert not res.success and res.status.startswith("qp_failed")
    np.testing.assert_array_equal(res.w, guess.w)
    with pytest.raises(RuntimeError, match="prepare"):
        fast.feedback(lbw, ubw)
    with pytest.raises(RuntimeError, match="LBX"):
        RtiBackend(tr, {"codegen": False, "qp_solver": "hpipm"}).solve(p, bad_lb, ubw, guess)
    if riccati_available():
        res = RtiBackend(tr, {"codegen": cg, "qp_solver": "riccati"}).solve(p, bad_lb, ubw, guess)
        assert not res.success and "lower bound above its upper" in res.status


def test_a_changed_problem_is_rebuilt_and_a_same_one_is_not(cg: CodegenOptions) -> None:
    first = RtiBackend(_problem("fixed-pose"), {"codegen": cg})
    again = RtiBackend(_problem("fixed-pose"), {"codegen": cg})
    other = RtiBackend(_problem("fixed-pose", Re=2000.0), {"codegen": cg})
    assert again.build_time_s == 0.0  # same problem: from the cache (first may be too)
    assert other.build_time_s > 0.0 and first.compiled and other.compiled
    assert first.library_path == again.library_path != other.library_path


def test_without_a_compiler_the_default_falls_back_with_one_line(
    first_step_of, no_compiler: None, caplog: pytest.LogCaptureFixture
) -> None:
    tr = _problem("fixed-pose")
    fs = first_step_of("fixed-pose", tr)
    p, lbw, ubw, guess = fs.p, fs.lbw, fs.ubw, Guess(fs.w0)
    with caplog.at_level(logging.WARNING, logger="cnmpc"):
        backends = [RtiBackend(tr), RtiBackend(tr)]
    assert [r.levelname for r in caplog.records] == ["WARNING"]  # one line, once per process
    assert "C compiler" in caplog.records[0].getMessage()
    ref = RtiBackend(tr, {"codegen": False}).solve(p, lbw, ubw, guess)
    for be in backends:
        assert not be.compiled and be.build_time_s == 0.0
        res = be.solve(p, lbw, ubw, guess)
        assert res.success
        np.testing.assert_array_equal(res.w, ref.w)


def test_an_explicit_codegen_without_a_compiler_is_an_error(no_compiler: None) -> None:
    with pytest.raises(BackendUnavailableError, match="gcc"):
        RtiBackend(_problem("fixed-pose"), {"codegen": True})
    with pytest.raises(BackendUnavailableError, match="nonexistent"):
        RtiBackend(_problem("fixed-pose"), {"codegen": CodegenOptions(compiler="/nonexistent")})


def test_the_default_switch_and_bad_values(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(CODEGEN_ENV, "0")
    assert not codegen_default_on() and not RtiBackend(_problem("fixed-pose")).compiled
    monkeypatch.setenv(CODEGEN_ENV, "yes")
    with pytest.raises(InputError, match="yes"):
        codegen_default_on()
    with pytest.raises(InputError, match="codegen"):
        RtiBackend(_problem("fixed-pose"), {"codegen": "on"})


def test_source_fixes_apply_or_fail_loudly(tmp_path: Path) -> None:
    src = tmp_path / "f.c"
    src.write_text("int old(void);\n")
    deps = NativeDeps(fixes=(("old", "fixed"),))
    deps.fix([src])
    assert src.read_text() == "int fixed(void);\n"
    with pytest.raises(CnmpcError, match="no longer applies"):  # CasADi changed its code
        deps.fix([src])


def test_the_default_compiles_long_horizons_and_leaves_a_large_step_with_one_line(
    monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    """mobile-trajectory-constrained at Np = 40 (753 k operations in one Function) is three
    distinct stage Functions of 44 k operations: compiled by default. A step over the limit
    is left interpreted, and one line says how to compile it. (Nothing is compiled here: the
    decision comes before any C is written.)"""
    pb = dataclasses.replace(get_scenario("mobile-trajectory-constrained").problem, horizon=40)
    tr = transcribe(pb)
    lin, _ = gauss_newton_qp(tr, qp_layout(tr), 1e-6, compiled=True)
    staged = map_stages(split_by_stage(lin, tr))
    with caplog.at_level(logging.WARNING, logger="cnmpc"):
        assert small_enough_to_compile(lin, staged)
        assert not small_enough_to_compile(lin)  # as one Function it would take minutes
    assert len(caplog.records) == 1
    caplog.clear()
    monkeypatch.setenv(CODEGEN_ENV, "1")
    if not compiler_works():
        pytest.skip("no C compiler: the default is interpreted anyway")
    monkeypatch.setattr(compiled, "AUTO_CODEGEN_STAGED_LIMIT", sum(staged.operations) - 1)
    with caplog.at_level(logging.WARNING, logger="cnmpc"):
        backend = RtiBackend(tr)
    assert not backend.compiled and backend.library_path is None
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 1 and "not compiled by default" in lines[0]
    assert "'codegen': True" in lines[0]


def test_every_horizon_shares_one_library(first_step_of, cg: CodegenOptions) -> None:
    """The distinct stages do not depend on the horizon: Np = 3 and Np = 8 load the same
    library, and the compiled step at Np = 8 (its merit function compiled too) still equals
    the interpreted one."""
    name = "fixed-pose-obstacles"
    trs = [transcribe(dataclasses.replace(get_scenario(name).problem, horizon=n)) for n in (3, 8)]
    opts = {"codegen": cg, "max_iterations": 3, "tol": 1e-9, "max_first_step": math.inf}
    short, long = (RtiBackend(tr, opts) for tr in trs)
    assert short.compiled and long.compiled
    assert short.library_path == long.library_path
    slow = RtiBackend(trs[1], {**opts, "codegen": False})
    fs = first_step_of(name, trs[1])
    guess = Guess(fs.w0)
    a, b = (be.solve(fs.p, fs.lbw, fs.ubw, guess) for be in (long, slow))
    ra, rb = long.last_sqp, slow.last_sqp
    assert a.success and b.success and ra is not None and rb is not None
    assert ra.iterations == rb.iterations > 1
    assert _close(a.w, b.w) and _close(a.lam_g, b.lam_g)


def test_the_default_builds_the_stages_at_o2_and_options_keep_their_flags(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``codegen=True`` (and the default) compiles the stage Functions with
    :data:`~cnmpc.solvers.rti.backend.STAGE_FLAGS`; a ``CodegenOptions`` keeps its own."""
    import json

    from cnmpc.solvers.rti.backend import STAGE_FLAGS

    if not compiler_works():
        pytest.skip("no C compiler")
    monkeypatch.setenv("CNMPC_CACHE_DIR", str(tmp_path / "default"))
    tr = _problem("fixed-pose")
    default = RtiBackend(tr, {"codegen": True})
    given = RtiBackend(tr, {"codegen": CodegenOptions(cache_dir=tmp_path / "given")})

    def flags(backend: RtiBackend) -> tuple[str, ...]:
        meta = json.loads((backend.library_path.parent / "meta.json").read_text())
        return tuple(meta["flags"])

    assert flags(default) == STAGE_FLAGS
    assert flags(given) == CodegenOptions().flags != STAGE_FLAGS
