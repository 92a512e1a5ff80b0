"""Code generation: compiled functions equal the SX ones; the cache is reused and invalidated.

Everything compiles a horizon-2 problem into a temporary cache, a few seconds of gcc.
"""

from __future__ import annotations

from pathlib import Path

import casadi as cs
import numpy as np
import pytest

import cnmpc
from cnmpc import robots
from cnmpc.cache_dir import CACHE_ENV
from cnmpc.errors import BackendUnavailableError, InputError
from cnmpc.ocp.transcription import Transcription, transcribe
from cnmpc.scenarios.paper import FIXED_Q0
from cnmpc.solvers import codegen
from cnmpc.solvers.base import Guess
from cnmpc.solvers.codegen import CodegenOptions
from cnmpc.solvers.fatrop import FatropBackend


def _tiny(
    horizon: int = 2, robot: cnmpc.RobotModel | None = None, **weights: float
) -> Transcription:
    robot = robot or robots.lwr4()
    target = cnmpc.Pose(robot.fk(robot.home)[:3, 3] + 0.1, np.eye(3))
    pb = cnmpc.Problem(
        robot, cnmpc.PoseTarget(target), horizon=horizon, weights=cnmpc.Weights(**weights)
    )
    return transcribe(pb)


@pytest.fixture
def opts(tmp_path: Path) -> CodegenOptions:
    return CodegenOptions(cache_dir=tmp_path)


def _residual_function(tr: Transcription) -> cs.Function:
    r = tr.residual
    return cs.Function("resid_jac", [tr.w, tr.p], [r, cs.jacobian(r, tr.w)])


def test_compiled_functions_match_sx_and_are_reused(
    opts: CodegenOptions, monkeypatch: pytest.MonkeyPatch
) -> None:
    tr = _tiny()
    f = _residual_function(tr)
    g = cs.Function("cost", [tr.w, tr.p], [tr.cost()])
    lib = codegen.compile_library("tiny", [f, g], opts)
    assert not lib.cached and lib.build_time_s > 0 and lib.path.is_file()
    rng = np.random.default_rng(0)
    for _ in range(3):
        w, p = rng.normal(size=tr.n_w), rng.normal(size=tr.params.size)
        for ref in (f, g):
            got = lib.functions[ref.name()](w, p)
            want = ref(w, p)
            for a, b in zip(
                got if isinstance(got, tuple) else [got],
                want if isinstance(want, tuple) else [want],
                strict=True,
            ):
                np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-12, atol=1e-12)
    assert lib.functions["resid_jac"].class_name() == "External"

    mtime = lib.path.stat().st_mtime_ns
    monkeypatch.setattr(codegen, "_run", lambda cmd: pytest.fail(f"compiler called: {cmd}"))
    again = codegen.compile_library("tiny", [_residual_function(_tiny()), g], opts)
    assert again.cached and again.build_time_s == 0.0 and again.path == lib.path
    assert again.path.stat().st_mtime_ns == mtime
    assert again.load_time_s < 1.0


def test_compile_functions_entry_point(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(CACHE_ENV, str(tmp_path))
    x = cs.SX.sym("x", 3)
    f = cs.Function("poly", [x], [cs.sumsqr(x) * x[0] + cs.sin(x[1])])
    out = codegen.compile_functions("poly", [f])
    assert set(out) == {"poly"}
    assert float(out["poly"]([1.0, 2.0, 3.0])) == pytest.approx(14.0 + np.sin(2.0), rel=1e-14)
    assert list(tmp_path.glob("poly-*/lib.so"))


@pytest.mark.parametrize(
    "variant",
    [
        lambda: _tiny(horizon=3),
        lambda: _tiny(Qq=0.0),  # the posture term disappears
        lambda: _tiny(Qe=200.0),  # same structure, other constants
        lambda: _tiny(robot=robots.mobile_lwr4()),
    ],
    ids=["horizon", "weights-structure", "weights-value", "robot"],
)
def test_changed_problem_gets_a_new_library(variant, opts: CodegenOptions) -> None:
    nlp_opts = {"expand": True}
    base = codegen.nlpsol_library_path("fatrop", _tiny(), nlp_opts, opts)
    assert codegen.nlpsol_library_path("fatrop", _tiny(), nlp_opts, opts) == base
    assert codegen.nlpsol_library_path("fatrop", variant(), nlp_opts, opts) != base


def test_flags_and_plugin_are_part_of_the_key(opts: CodegenOptions) -> None:
    tr = _tiny()
    base = codegen.nlpsol_library_path("fatrop", tr, {}, opts)
    other_flags = CodegenOptions(flags=("-O2",), cache_dir=opts.cache_dir)
    assert codegen.nlpsol_library_path("fatrop", tr, {}, other_flags) != base
    assert codegen.nlpsol_library_path("ipopt", tr, {}, opts) != base
    # The plugin's own run-time options do not change the generated code.
    assert codegen.nlpsol_library_path("fatrop", tr, {"fatrop": {"tol": 1e-3}}, opts) == base


def test_compiled_fatrop_equals_symbolic_and_loads_from_cache(
    opts: CodegenOptions, monkeypatch: pytest.MonkeyPatch
) -> None:
    tr = _tiny()
    sym = FatropBackend(tr)
    comp = FatropBackend(tr, {"codegen": opts})
    assert comp.build_time_s > 0 and sym.build_time_s == sym.load_time_s == 0.0
    assert comp._warm.get_function("nlp_hess_l").class_name() == "External"
    p = np.zeros(tr.params.size)
    tr.pack_params(p, home=tr.problem.robot.home, refs=[tr.problem.task.target] * tr.N)
    q0 = FIXED_Q0
    lbw, ubw = tr.bounds(q0)
    w0 = tr.hold(q0)
    a, b = sym.solve(p, lbw, ubw, Guess(w0)), comp.solve(p, lbw, ubw, Guess(w0))
    assert a.success and b.success and a.iterations == b.iterations
    np.testing.assert_allclose(b.w, a.w, atol=1e-10)

    monkeypatch.setattr(codegen, "_run", lambda cmd: pytest.fail(f"compiler called: {cmd}"))
    cached = FatropBackend(_tiny(), {"codegen": opts})
    assert cached.build_time_s == 0.0 and cached.load_time_s < 1.0
    np.testing.assert_allclose(cached.solve(p, lbw, ubw, Guess(w0)).w, a.w, atol=1e-10)


def test_bad_codegen_option_is_an_input_error() -> None:
    with pytest.raises(InputError, match="codegen"):
        FatropBackend(_tiny(), {"codegen": "yes"})
    with pytest.raises(InputError, match="jobs"):
        CodegenOptions(jobs=0)


def test_missing_compiler_names_it(tmp_path: Path) -> None:
    x = cs.SX.sym("x")
    with pytest.raises(BackendUnavailableError, match="no-such-cc"):
        codegen.compile_library(
            "x",
            [cs.Function("f", [x], [x])],
            CodegenOptions(compiler="no-such-cc", cache_dir=tmp_path),
        )


def test_compiled_ipopt_shares_one_library_and_matches(opts: CodegenOptions) -> None:
    from cnmpc.solvers.ipopt import IpoptBackend

    tr = _tiny()
    comp = IpoptBackend(tr, {"codegen": opts, "sb": "yes"})
    assert comp.build_time_s > 0
    assert len(list(Path(opts.cache_dir).glob("nlpsol_ipopt-*/lib.so"))) == 1  # cold + warm
    sym = IpoptBackend(tr, {"sb": "yes"})
    p = np.zeros(tr.params.size)
    tr.pack_params(p, home=tr.problem.robot.home, refs=[tr.problem.task.target] * tr.N)
    lbw, ubw = tr.bounds(FIXED_Q0)
    w0 = tr.hold(FIXED_Q0)
    a, b = sym.solve(p, lbw, ubw, Guess(w0)), comp.solve(p, lbw, ubw, Guess(w0))
    assert a.success and b.success
    np.testing.assert_allclose(b.w, a.w, atol=1e-10)
