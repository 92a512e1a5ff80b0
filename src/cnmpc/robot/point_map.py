"""Functions of the configuration (world positions of link-fixed points, clearances) at many
configurations in one CasADi call."""

from __future__ import annotations

import casadi as cs
import numpy as np

from cnmpc.native_clock import NativeClock, timed


class _Mapped:
    """``fun`` mapped over m configurations, evaluated on NumPy arrays it owns (CasADi's
    ``Function.buffer``): no DM conversion, ~1 µs of call overhead instead of ~20 µs.
    ``clock`` (optional) times the evaluations."""

    def __init__(self, fun: cs.Function, m: int, clock: NativeClock | None = None) -> None:
        self.fn = fun.map(m)
        self.q = np.zeros(self.fn.sparsity_in(0).nnz())  # Q (m, n) row-major = n × m by column
        self.out = np.zeros(self.fn.sparsity_out(0).nnz())
        if self.fn.sparsity_out(0).nnz() != self.fn.numel_out(0):
            raise ValueError(f"{fun.name()}: the point map's output must be dense")
        self._buf, evaluate = self.fn.buffer()
        self._eval = timed(evaluate, clock)
        self._buf.set_arg(0, memoryview(self.q))
        self._buf.set_res(0, memoryview(self.out))

    def __call__(self, Q: np.ndarray) -> np.ndarray:
        self.q[:] = Q.ravel()
        self._eval()
        if self._buf.ret() != 0:
            raise RuntimeError(f"evaluating {self.fn.name()} failed")
        return self.out


class _Maps:
    """``fun`` mapped over m configurations, built once per m and kept; ``clock`` (optional)
    times the evaluations."""

    def __init__(self, fun: cs.Function, clock: NativeClock | None = None) -> None:
        self.fun = fun
        self._clock = clock
        self._maps: dict[int, _Mapped] = {}

    def _evaluate(self, Q: np.ndarray) -> tuple[int, np.ndarray]:
        """The number of configurations m and the mapped output's nonzeros (by column)."""
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        m = len(Q)
        mapped = self._maps.get(m)
        if mapped is None:
            mapped = self._maps[m] = _Mapped(self.fun, m, self._clock)
        return m, mapped(Q)


class PointMap(_Maps):
    """``Q (m, n) -> (m, k, 3)``: the world positions [m] of k link-fixed points at m
    configurations, from ``fun: q -> 3 × k``.

    One call of the function mapped over the m configurations (built once per m and kept):
    a Python loop of numeric forward kinematics costs ~1.5 ms per step with 10 points, the
    mapped call ~0.05 ms, and on preallocated buffers a few µs more than the numerics.
    """

    def __init__(self, fun: cs.Function, clock: NativeClock | None = None) -> None:
        super().__init__(fun, clock)
        self.k = fun.size2_out(0)

    def __call__(self, Q: np.ndarray) -> np.ndarray:
        m, P = self._evaluate(Q)  # 3 × m·k by column: (m·k, 3) row-major
        return P.reshape(m, self.k, 3).copy()  # a copy: the buffer is overwritten next call


class ColumnMap(_Maps):
    """``Q (m, n) -> (m, k)``: a function ``q -> k × 1`` at m configurations, in one call of
    the function mapped over them (built once per m and kept), on preallocated buffers."""

    def __init__(self, fun: cs.Function, clock: NativeClock | None = None) -> None:
        if fun.size2_out(0) != 1:
            raise ValueError(f"{fun.name()}: a column map needs a k × 1 output")
        super().__init__(fun, clock)
        self.k = fun.size1_out(0)

    def __call__(self, Q: np.ndarray) -> np.ndarray:
        m, C = self._evaluate(Q)  # k × m by column: (m, k) row-major
        return C.reshape(m, self.k).copy()
