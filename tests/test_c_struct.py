"""A struct's ctypes fields read from its C typedef (``cnmpc/c_struct.py``): the types and
order of a written example, clear errors for what ctypes cannot mirror, and, for every struct
the package passes to C, the same size and field offsets as the C compiler gives them."""

from __future__ import annotations

import ctypes
import importlib
import shutil
import subprocess
from pathlib import Path

import pytest

from cnmpc.c_struct import struct_fields

EXAMPLE = """
typedef int (*call_fn)(const void *call);  /* a function-pointer type */
typedef struct {
  int n, m;                 /* two ints; a comment with ; and { in it */
  const double *a, b, **c;  // a pointer, a double, a pointer to pointers
  long long k;
  call_fn fn;
  void *buffer;
  double Ts;
} example_t;
typedef struct { int only; } other_t;
"""


def test_the_fields_of_a_written_typedef(tmp_path: Path):
    src = tmp_path / "example.c"
    src.write_text(EXAMPLE)
    P, Int, D = ctypes.c_void_p, ctypes.c_int, ctypes.c_double
    assert struct_fields(src, "example_t") == [
        ("n", Int), ("m", Int), ("a", P), ("b", D), ("c", P), ("k", ctypes.c_longlong),
        ("fn", P), ("buffer", P), ("Ts", D),
    ]  # fmt: skip
    assert struct_fields(src, "other_t") == [("only", Int)]


@pytest.mark.parametrize(
    ("body", "match"),
    [
        ("double res[4];", "cannot mirror"),  # an array
        ("float x;", "cannot mirror"),  # a scalar ctypes is not given here
        ("ramp_fun_t ramp;", "cannot mirror"),  # a type the file does not typedef
    ],
)
def test_what_ctypes_cannot_mirror_is_refused(tmp_path: Path, body: str, match: str):
    src = tmp_path / "bad.c"
    src.write_text(f"typedef struct {{\n  int n;\n  {body}\n}} bad_t;\n")
    with pytest.raises(ValueError, match=match):
        struct_fields(src, "bad_t")


def test_a_missing_typedef_is_named(tmp_path: Path):
    src = tmp_path / "none.c"
    src.write_text(EXAMPLE)
    with pytest.raises(ValueError, match=r"no 'typedef struct .* missing_t;' in .*none.c"):
        struct_fields(src, "missing_t")


#: Every struct the package passes to C: (module, its ctypes class, the C typedef).
STRUCTS = [
    ("cnmpc.control.kernels", "_ClampCall", "clamp_call_t"),
    ("cnmpc.control.kernels", "_RampBrakeCall", "ramp_brake_call_t"),
    ("cnmpc.control.kernels", "_BoundsCall", "bounds_call_t"),
    ("cnmpc.control.guard_first", "_Call", "guard_first_call_t"),
    ("cnmpc.control.reference_rows", "_RowsCall", "reference_rows_call_t"),
    ("cnmpc.control.usual_step", "_Call", "usual_step_t"),
    ("cnmpc.ocp.point_choice", "_Call", "point_choice_t"),
    ("cnmpc.ocp.slot_choice", "_Call", "slot_choice_t"),
    ("cnmpc.solvers.ocpqp.native", "FeedbackCall", "feedback_call_t"),
    ("cnmpc.solvers.rti.screen_kernel", "_ScreenCall", "screen_call_t"),
    ("cnmpc.solvers.rti.sqp_loop", "_Call", "sqp_t"),
]


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
@pytest.mark.parametrize(("module", "cls", "typedef"), STRUCTS)
def test_each_struct_is_laid_out_as_the_c_compiler_lays_it_out(
    tmp_path: Path, module: str, cls: str, typedef: str
):
    """A program that includes the C source prints ``sizeof`` and every field's
    ``offsetof``: the ctypes class has the same."""
    mod = importlib.import_module(module)
    struct = getattr(mod, cls)
    names = [name for name, _ in struct._fields_]
    prints = "".join(f'  printf("%zu\\n", offsetof({typedef}, {n}));\n' for n in names)
    program = tmp_path / "layout.c"
    program.write_text(
        f'#include <stddef.h>\n#include <stdio.h>\n#include "{mod.SOURCE}"\n'
        f'int main(void) {{\n  printf("%zu\\n", sizeof({typedef}));\n{prints}  return 0;\n}}\n'
    )
    exe = tmp_path / "layout"
    # a library of several files (the riccati QP solver) links the others' functions
    others = [str(s) for s in getattr(mod, "SOURCES", ()) if s != mod.SOURCE]
    subprocess.run(["gcc", str(program), *others, "-o", str(exe), "-lm"], check=True,
                   capture_output=True)  # fmt: skip
    out = [int(x) for x in subprocess.run([str(exe)], check=True, capture_output=True,
                                           text=True).stdout.split()]  # fmt: skip
    assert out[0] == ctypes.sizeof(struct)
    assert out[1:] == [getattr(struct, n).offset for n in names]
