"""A generated function's C entry point evaluates as the CasADi function does (called here
through ctypes, as the package's C code calls it), with work arrays of the sizes it asks for;
a missing function is named."""

from __future__ import annotations

import ctypes
from pathlib import Path

import casadi as cs
import numpy as np
import pytest

from cnmpc.errors import CnmpcError
from cnmpc.solvers.codegen import CodegenOptions, compile_library
from cnmpc.solvers.codegen_entry import codegen_entry
from cnmpc.toolchain import compiler_works

pytestmark = pytest.mark.skipif(not compiler_works("gcc"), reason="needs a C compiler")

_FUN = ctypes.CFUNCTYPE(ctypes.c_int, *(ctypes.c_void_p,) * 4, ctypes.c_int)


def _function() -> cs.Function:
    """A function with work to do (a Jacobian's temporaries) and a 3 × 2 result."""
    q = cs.SX.sym("q", 3)
    p = cs.vertcat(cs.sin(q[0]) * q[1], cs.cos(q[1] + q[2]), q[0] * q[2] ** 2)
    return cs.Function("points", [q], [cs.horzcat(p, cs.jacobian(p, q) @ q)])


def test_the_entry_point_evaluates_as_the_function(tmp_path: Path) -> None:
    fun = _function()
    lib = compile_library("entry", [fun], CodegenOptions(cache_dir=tmp_path))
    entry = codegen_entry(lib.path, "points")
    fn, arg, res, iw, w = entry.addresses
    call = _FUN(fn)
    rng = np.random.default_rng(0)
    out = np.zeros(6)
    for _ in range(20):
        q = rng.normal(size=3)
        entry.arg[0], entry.res[0] = q.ctypes.data, out.ctypes.data
        assert call(arg, res, iw, w, 0) == 0
        # Column by column: the 3 × 2 result's nonzeros, as CasADi stores them.
        ref = np.array(fun(q)).ravel(order="F")
        np.testing.assert_allclose(out, ref, rtol=1e-14, atol=1e-14)
        np.testing.assert_array_equal(out, np.array(lib.functions["points"](q)).ravel(order="F"))


def test_a_missing_function_is_named(tmp_path: Path) -> None:
    lib = compile_library("entry", [_function()], CodegenOptions(cache_dir=tmp_path))
    with pytest.raises(CnmpcError, match="no generated function 'other'"):
        codegen_entry(lib.path, "other")
