"""The closed-loop record of a run, saved as ``log.npz``."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np


@dataclass(frozen=True, eq=False)
class RunLog:
    """Per-step arrays of a closed-loop run (K steps, n joints).

    Attributes:
        t: time (K,) [s].
        q: measured joint positions (K, n).
        v: commanded joint velocities (K, n).
        ee_p, ee_R: end-effector position (K, 3) [m] and rotation (K, 3, 3).
        ref_p, ref_R: reference pose at t, same shapes.
        solve_ms: wall time of each controller step (K,) [ms].
        iterations: solver iterations (K,).
        status: step status (K,) as text (``solved``, ``fallback``, ``stopping``).
        solver_status: the solver's status text (K,).
        q_pred: predicted joint trajectories (K, Np+1, n).
        theta, v_theta: path parameter and its speed (K,), NaN for other tasks.
        clearance: min over test points and obstacles of d − d_min per step (K,) [m],
            +inf without obstacles.
        obstacles: obstacle points per step, padded with NaN (K, m_max, 3) [m].
        scenario: where the scenario came from, for ``cnmpc replay``: a built-in name or the
            absolute path of its TOML file; "" if unknown (logs written before it was stored).
        t_servo: instants of the servo stream (S,) [s], from ``t[0]`` (the stream at rest)
            to ``t[-1] + Ts`` every servo period; S = K·Ts·rate + 1.
        v_servo: the stream's velocity set points as sent (S, n) [rad/s or m/s].
        a_servo: the stream's accelerations (S, n) [rad/s² or m/s²].
        a_max, j_max: the stream's acceleration and jerk limits (n,) [rad/s², rad/s³ or
            m/s², m/s³]. All five are empty for a run without a stream (velocities held over
            each sample) and for logs written before the stream existed.
        q_end: measured joint positions (n,) after the last command, at ``t[-1] + Ts``, the end
            of the run (row k holds the state *before* command k); ``None`` in older logs.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    ee_p: np.ndarray
    ee_R: np.ndarray
    ref_p: np.ndarray
    ref_R: np.ndarray
    solve_ms: np.ndarray
    iterations: np.ndarray
    status: np.ndarray
    solver_status: np.ndarray
    q_pred: np.ndarray
    theta: np.ndarray
    v_theta: np.ndarray
    clearance: np.ndarray
    obstacles: np.ndarray
    scenario: str = ""
    t_servo: np.ndarray = field(default_factory=lambda: np.zeros(0))
    v_servo: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    a_servo: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    a_max: np.ndarray = field(default_factory=lambda: np.zeros(0))
    j_max: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def has_stream(self) -> bool:
        """Whether the run sent its commands through a servo stream."""
        return len(self.t_servo) > 0

    q_end: np.ndarray | None = None

    def save(self, path: str | Path) -> None:
        """Write every array to one ``.npz`` file."""
        np.savez_compressed(path, **{k: v for k, v in asdict(self).items() if v is not None})

    @classmethod
    def load(cls, path: str | Path) -> RunLog:
        """Read a file written by :meth:`save` (older files lack the later fields)."""
        with np.load(path, allow_pickle=False) as data:
            arrays = {
                f.name: data[f.name]
                for f in fields(cls)
                if f.name not in ("scenario", "q_end") and f.name in data
            }
            scenario = str(data["scenario"]) if "scenario" in data else ""
            q_end = data.get("q_end")
        n = arrays["q"].shape[1]
        for name in ("v_servo", "a_servo"):
            if name not in arrays or arrays[name].size == 0:
                arrays[name] = np.zeros((0, n))
        return cls(**arrays, scenario=scenario, q_end=q_end)
