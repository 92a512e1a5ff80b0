"""Zero-copy evaluation of CasADi Functions on preallocated NumPy arrays.

Below a millisecond, converting between NumPy and CasADi's DM costs more than the numerics
(30–50 ns per element each way, ~0.1 ms per step here). ``Function.buffer()`` evaluates on
memory we own instead: inputs and outputs are the nonzeros of each argument, in place.
"""

from __future__ import annotations

import ctypes

import casadi as cs
import numpy as np

from cnmpc.solvers.shared_arrays import check_shareable


class Evaluator:
    """A Function bound to NumPy arrays: ``ins[name]`` and ``outs[name]`` are the nonzeros of
    each input and output; ``__call__`` evaluates in place and returns CasADi's return code.

    Args:
        rebind: point the buffer at the output arrays again before every evaluation. CasADi's
            HPIPM interface (``casadi_hpipm_set_work``) uses the caller's array of output
            pointers as scratch for its block pointers; a FunctionBuffer keeps that array from
            one call to the next, so from the second call on the solution would be written
            into HPIPM's workspace instead of ``outs`` (what looked like "state carried
            between solves"). Re-pointing costs ~1 µs per output.
    """

    def __init__(self, fn: cs.Function, *, rebind: bool = False) -> None:
        self.fn = fn
        self.ins = {fn.name_in(i): np.zeros(fn.sparsity_in(i).nnz()) for i in range(fn.n_in())}
        self.outs = {fn.name_out(i): np.zeros(fn.sparsity_out(i).nnz()) for i in range(fn.n_out())}
        self._buf, self._eval = fn.buffer()
        for i in range(fn.n_in()):
            self._buf.set_arg(i, memoryview(self.ins[fn.name_in(i)]))
        self._res = [(i, memoryview(self.outs[fn.name_out(i)])) for i in range(fn.n_out())]
        self._bind_outputs()
        self._rebind = rebind

    def _bind_outputs(self) -> None:
        set_res = self._buf.set_res
        for i, view in self._res:
            set_res(i, view)

    def __call__(self) -> int:
        if self._rebind:
            self._bind_outputs()
        self._eval()
        return self._buf.ret()

    @property
    def buffer_address(self) -> int:
        """The ``casadi::FunctionBuffer`` this evaluates through [address], for a caller in C
        (``casadi::_function_buffer_eval`` on it, then ``FunctionBuffer::ret``)."""
        get = ctypes.pythonapi.PyCapsule_GetPointer
        get.restype, get.argtypes = ctypes.c_void_p, [ctypes.py_object, ctypes.c_char_p]
        return int(get(self._buf._self(), None))

    def stats(self) -> dict:
        return self._buf.stats()

    def share(self, name: str, array: np.ndarray) -> None:
        """Read input ``name`` from ``array`` (owned by the caller) instead of our copy."""
        check_shareable(name, array, self.ins[name])
        self.ins[name] = array
        self._buf.set_arg(self.fn.index_in(name), memoryview(array))
