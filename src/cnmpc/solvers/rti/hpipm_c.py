"""HPIPM in generated C: CasADi's headers and libraries, and one fix to CasADi's code.

CasADi 3.8.2's ``conic('hpipm')`` generates C that calls the HPIPM and BLASFEO libraries the
casadi wheel ships (``libhpipm.so``, ``libblasfeo.so`` and their headers, in the package
directory). Its generated solver fills a ``struct d_ocp_qp_ipm_arg`` on the stack field by
field but misses five fields of this HPIPM version (``dual_gap_max``, ``lam0_min``,
``t0_min``, ``t0_init``, ``update_fact_exit``) and then copies the whole struct over HPIPM's
own: the IPM runs on stack garbage, returns a failure status and the call reports
"Evaluation failed". The fix lets HPIPM set its defaults for ``mode`` first and keeps them
for the fields CasADi does not set (``memsize`` included).
"""

from __future__ import annotations

from pathlib import Path

import casadi as cs

from cnmpc.solvers.codegen import NativeDeps

_COPY = "memcpy(&myarg, &p->hpipm_options, sizeof(struct d_ocp_qp_ipm_arg));"
_FIXED = """d_ocp_qp_ipm_arg_set_default((enum hpipm_mode) p->hpipm_options.mode, &myarg);
    {
      /* cnmpc: keep HPIPM's defaults for the fields CasADi's code leaves unset. */
      struct d_ocp_qp_ipm_arg def = myarg;
      memcpy(&myarg, &p->hpipm_options, sizeof(struct d_ocp_qp_ipm_arg));
      myarg.dual_gap_max = def.dual_gap_max;
      myarg.lam0_min = def.lam0_min;
      myarg.t0_min = def.t0_min;
      myarg.t0_init = def.t0_init;
      myarg.update_fact_exit = def.update_fact_exit;
      myarg.memsize = def.memsize;
    }"""


def hpipm_deps() -> NativeDeps:
    """Headers, libraries (with run-time path) and the source fix for generated HPIPM code."""
    casadi_dir = str(Path(cs.__file__).resolve().parent)
    return NativeDeps(
        include_dirs=(str(Path(casadi_dir) / "include"),),
        library_dirs=(casadi_dir,),
        libraries=("hpipm", "blasfeo"),
        fixes=((_COPY, _FIXED),),
    )
