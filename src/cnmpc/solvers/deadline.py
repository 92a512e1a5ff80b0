"""Stop an interior-point solve before an iteration that would end after its time limit.

IPOPT's own ``max_wall_time`` is checked after each iteration, so a solve overruns its limit by
up to one iteration: 20–30 ms on the Panda scenes with obstacles on a loaded 2-core machine,
a quarter of a 100 ms period. This callback (CasADi's ``iteration_callback``, called after every
iteration) predicts the next iteration's duration from the ones before it and stops the
solver when that would overrun; IPOPT then returns its iterate with ``User_Requested_Stop``.
"""

from __future__ import annotations

import time

import casadi as cs
import numpy as np

from cnmpc.ocp.transcription import Transcription

#: A solve stopped for time returns its iterate; it is used when it satisfies every constraint
#: and bound to this tolerance [rad, m, m²: the constraint rows' units; a warm start alone moves
#: a solution ~2e-6 off its constraints]. The dynamics then hold, the clamp and the clearance
#: guard check the command as always, and the next step continues from it: an unconverged,
#: real-time iterate, as one RTI step is.
TIMED_OUT_PRIMAL = 1e-4
#: Weight of the newest iteration in the running estimate of an iteration's duration.
SMOOTHING = 0.3
#: The estimate is scaled by this before it is compared with the time left: iteration times
#: vary by ±30 % from one to the next under load.
SAFETY = 1.5


class IterationDeadline(cs.Callback):
    """``iteration_callback`` that stops a solve that would overrun ``limit_s``.

    Args:
        n_x, n_g, n_p: sizes of the NLP's variables, constraints and parameters.
        limit_s: wall-time limit of each solve [s] (from the call of :meth:`start`).
    """

    def __init__(self, n_x: int, n_g: int, n_p: int, limit_s: float) -> None:
        cs.Callback.__init__(self)
        self._sizes = {"x": n_x, "lam_x": n_x, "g": n_g, "lam_g": n_g, "lam_p": n_p, "f": 1}
        self.limit_s = limit_s
        self._t0 = self._last = time.perf_counter()
        self._estimate_s = 0.0  # [s] one iteration, kept across solves
        self.stopped = False
        self.construct("iteration_deadline", {})

    def start(self) -> None:
        """Call right before a solve: its limit counts from now."""
        self._t0 = self._last = time.perf_counter()
        self.stopped = False

    # -- casadi.Callback ----------------------------------------------------------------------
    def get_n_in(self) -> int:
        return cs.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return cs.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        return "stop"

    def get_sparsity_in(self, i: int) -> cs.Sparsity:
        n = self._sizes[cs.nlpsol_out(i)]
        return cs.Sparsity.dense(n) if n else cs.Sparsity(0, 0)

    def eval(self, arg: list) -> list:
        now = time.perf_counter()
        step = now - self._last
        self._last = now
        if now > self._t0 and step > 0:
            old = self._estimate_s
            self._estimate_s = step if old == 0.0 else (1 - SMOOTHING) * old + SMOOTHING * step
        left = self.limit_s - (now - self._t0)
        self.stopped = left < SAFETY * self._estimate_s
        return [1 if self.stopped else 0]


def slack_indices(tr: Transcription) -> np.ndarray:
    """Indices in ``w`` of the obstacle slacks (σ_k of every stage, s_k of every input)."""
    st = tr.stage
    if not tr.has_slack:
        return np.zeros(0, dtype=int)
    sig = [tr.x_idx[k][st.slack] for k in range(tr.N + 1)]
    inp = [tr.u_idx[k][st.slack_input] for k in range(tr.N)]
    return np.array(sig + inp, dtype=int)


def primal_feasible(
    w: np.ndarray,
    g: np.ndarray,
    bounds_w: tuple[np.ndarray, np.ndarray],
    bounds_g: tuple[np.ndarray, np.ndarray],
    tol: float = TIMED_OUT_PRIMAL,
    slacks: np.ndarray | None = None,
) -> bool:
    """Whether ``w`` (with constraint values ``g``) is within ``bounds_w`` and ``bounds_g``
    (lower, upper) to ``tol``, and finite; with ``slacks`` (indices in ``w``), also whether
    those are at most ``tol``: the obstacle constraints hold without their slack (an
    unconverged iterate may cut into an obstacle and pay for it in slack)."""
    if not (np.all(np.isfinite(w)) and np.all(np.isfinite(g))):
        return False
    if slacks is not None and len(slacks) and np.any(w[slacks] > tol):
        return False
    (lbw, ubw), (lbg, ubg) = bounds_w, bounds_g
    rows = np.all(g >= lbg - tol) and np.all(g <= ubg + tol)
    return bool(rows and np.all(w >= lbw - tol) and np.all(w <= ubw + tol))
