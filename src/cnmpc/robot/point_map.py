"""World positions of points fixed on links, at many configurations in one CasADi call."""

from __future__ import annotations

import casadi as cs
import numpy as np


class PointMap:
    """``Q (m, n) -> (m, k, 3)``: the world positions [m] of k link-fixed points at m
    configurations, from ``fun: q -> 3 × k``.

    One call of the function mapped over the m configurations (built once per m and kept):
    a Python loop of numeric forward kinematics costs ~1.5 ms per step with 10 points, the
    mapped call ~0.05 ms.
    """

    def __init__(self, fun: cs.Function) -> None:
        self.fun = fun
        self._maps: dict[int, cs.Function] = {}

    def __call__(self, Q: np.ndarray) -> np.ndarray:
        Q = np.atleast_2d(Q)
        m = len(Q)
        mapped = self._maps.get(m)
        if mapped is None:
            mapped = self._maps[m] = self.fun.map(m)
        P = np.asarray(mapped(Q.T))  # 3 × m·k, configuration-major
        return P.reshape(3, m, -1).transpose(1, 2, 0)
