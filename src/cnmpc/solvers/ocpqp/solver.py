"""``OcpQp``: the C interior-point solver (``ipm.c``, ``ocpqp.h``) on CasADi ``conic`` data.

The QP is CasADi's: ``min ½ xᵀHx + gᵀx  s.t.  lba ≤ A x ≤ uba,  lbx ≤ x ≤ ubx``, with the
variables and rows in HPIPM's stage order (:mod:`cnmpc.solvers.rti.layout`): ``[x_0, u_0, …,
x_N]`` and rows ``[gap_0, lincon_0, …, lincon_N]``, gaps ``A_k x_k + B_k u_k − x_{k+1}``
(equal bounds) and ``x_0`` pinned by equal bounds. Index maps from the nonzeros of ``H`` and
``A`` to dense stage blocks are made once here; the C code gathers through them each call.

It mirrors :class:`cnmpc.solvers.rti.buffers.Evaluator` (``ins``, ``outs``, ``share``,
``__call__``, ``stats``), so the RTI backend calls it as it calls CasADi's HPIPM.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from typing import Any

import casadi as cs
import numpy as np

from cnmpc import native_build
from cnmpc.errors import BackendUnavailableError, CnmpcError, InputError
from cnmpc.solvers.ocpqp import native
from cnmpc.solvers.shared_arrays import check_shareable

INPUTS = ("h", "g", "a", "lba", "uba", "lbx", "ubx")
OUTPUTS = ("x", "lam_x", "lam_a")
#: Statuses another QP solver may still solve (the RTI backend's rescue): not those of bad data.
RETRYABLE = frozenset({1, 3, 5})
STATUS = {
    0: "solved",
    1: "iteration limit",
    2: "data outside the stage structure (x_0 not pinned, gap rows not equalities or x_{k+1} ≠ −I)",
    3: "Hessian not positive definite on the inputs",
    4: "not finite (an input is NaN, or g infinite)",
    5: "diverged (an iterate not finite)",
    6: "infeasible bounds (a lower bound above its upper)",
    7: "solved to the acceptable tolerances (stopped by the iteration limit or a lost pivot)",
}
#: Statuses whose solution is returned as solved.
SOLVED = frozenset({0, 7})


@dataclass(frozen=True)
class OcpQpSettings:
    """Termination of the interior-point iterations (inf-norms, as HPIPM's ``res_*_max``).

    Attributes:
        iter_max: iterations at most.
        tol_stat: stationarity.
        tol_eq: dynamics (gap) rows.
        tol_ineq: inequalities.
        tol_comp: complementarity, largest ``t·λ``.
        mu0: initial ``t·λ`` of each inequality, relative to the largest ``|g|``.
        t0: smallest initial slack ``t`` of an inequality satisfied at the start (in closed
            loop the start, the linearisation point, is near the solution; a violated one
            starts at ``max(|violation|, 1)``). With ``mu0``, chosen on the QPs the active-set
            guess leaves to the interior point, those of the loops' first steps and
            active-set changes (captured closed loops of 8 built-in scenarios,
            docs/solvers.md): 0.1 and 0.1 against 0.01 and 0.01 took fewer iterations at
            the worst QP on 7 and as many on xarm7-urdf-obstacles (fixed-pose-obstacles
            20 → 15, mobile-lwr4-platform 24 → 15, mobile-trajectory-constrained 19 → 13)
            and about as many on average.
        acceptable_stat, acceptable_comp: stationarity and complementarity at which a solve
            that cannot go on (the iteration limit, or the Riccati recursion losing positive
            definiteness next to the solution) still returns its iterate as solved (status
            7), as IPOPT's ``acceptable_tol``; at the defaults, equal to ``tol_stat`` and
            ``tol_comp``, they never apply.
        guess_active_set: first solve the QP by its active set, guessed: the last
            solution's active inequalities as equalities and the others dropped (one
            Riccati factorisation and two or three solves), then up to nine primal-dual
            active-set exchanges of at most 16 inequalities each (the equalities of negative
            multiplier dropped, the broken inequalities added). A set whose solution satisfies the dropped inequalities,
            has multipliers of the right signs and meets the tolerances gives the QP's
            solution. On the first solve nothing is active: the QP without its
            inequalities. Captured closed-loop QPs (docs/solvers.md), mean per QP without →
            with: fixed-pose 0.14 → 0.07 ms (94 of 101 guessed), fixed-pose-obstacles
            0.49 → 0.28 ms (74 of 101), mobile-trajectory-constrained 0.50 → 0.18 ms
            (304 of 321). When no guess holds, they have cost one to three factorisations,
            and the interior point solves the QP as without them, bit for bit. The set
            before last is kept as well, for loops whose solutions alternate between two
            sets (fixed-pose-obstacles once the arm is held: in the bench's loop 52 → 70 of
            its 101 QPs at one set, step median 0.43 → 0.40 ms; ``active_set.c``,
            ``guessed_solution``).
    """

    iter_max: int = 50
    tol_stat: float = 1e-5
    tol_eq: float = 1e-8
    tol_ineq: float = 1e-8
    tol_comp: float = 1e-5
    mu0: float = 0.1
    t0: float = 0.1
    acceptable_stat: float = 1e-5
    acceptable_comp: float = 1e-5
    guess_active_set: bool = True

    @classmethod
    def from_mapping(cls, opts: dict[str, Any]) -> OcpQpSettings:
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(opts) - known)
        if unknown:
            raise InputError(f"riccati QP options: unknown {unknown}; allowed {sorted(known)}")
        s = cls(**opts)
        if not isinstance(s.iter_max, int) or s.iter_max < 1:
            raise InputError(f"riccati iter_max must be an integer ≥ 1, got {s.iter_max!r}")
        for name in ("tol_stat", "tol_eq", "tol_ineq", "tol_comp", "mu0", "t0",
                     "acceptable_stat", "acceptable_comp"):  # fmt: skip
            value = getattr(s, name)
            if not isinstance(value, (int, float)) or not np.isfinite(value) or value <= 0:
                raise InputError(f"riccati {name} must be a positive number, got {value!r}")
        if not isinstance(s.guess_active_set, bool):
            raise InputError(
                f"riccati guess_active_set must be True or False, got {s.guess_active_set!r}"
            )
        return s


def riccati_unavailable() -> str | None:
    """Why the solver does not build or load here (no working C compiler, no writable
    cache), or ``None`` when it does."""
    try:
        native.load()
    except (BackendUnavailableError, CnmpcError, OSError) as exc:
        return str(exc)
    return None


def riccati_available() -> bool:
    """Whether the solver builds and loads here."""
    return riccati_unavailable() is None


@dataclass(frozen=True)
class _Maps:
    """Index maps of one QP shape (int32 arrays the C code keeps a copy of)."""

    hsrc: np.ndarray
    absrc: np.ndarray
    csrc: np.ndarray
    negi: np.ndarray
    gap_row: np.ndarray
    con_row: np.ndarray


def stage_maps(
    sp_h: cs.Sparsity, sp_a: cs.Sparsity, N: int, nx: int, nu: int, ng: list[int]
) -> _Maps:
    """Dense stage positions of the nonzeros of ``H`` and ``A``; an :class:`InputError` names
    the first nonzero outside the stage structure."""
    nz = [nx + (nu if k < N else 0) for k in range(N + 1)]
    zoff = np.concatenate([[0], np.cumsum(nz)])
    n_w = int(zoff[-1])
    if sp_h.size() != (n_w, n_w) or sp_a.size2() != n_w:
        raise InputError(f"QP of {sp_h.size()} / {sp_a.size()} does not match stages {nz}")
    stage = np.repeat(np.arange(N + 1), nz)
    local = np.arange(n_w) - zoff[stage]
    hoff = np.concatenate([[0], np.cumsum(np.square(nz))])
    hsrc = -np.ones(int(hoff[-1]), dtype=np.int32)
    rows, cols = sp_h.get_triplet()
    for e, (i, j) in enumerate(zip(rows, cols, strict=True)):
        k = stage[i]
        if stage[j] != k:
            raise InputError(f"H couples stages {stage[i]} and {stage[j]} (entry {i}, {j})")
        hsrc[hoff[k] + local[i] * nz[k] + local[j]] = e
    for e, (i, j) in enumerate(zip(rows, cols, strict=True)):  # a triangle given: mirror it
        pos = hoff[stage[i]] + local[j] * nz[stage[i]] + local[i]
        if hsrc[pos] < 0:
            hsrc[pos] = e
    # Rows: [gap_0, lincon_0, gap_1, lincon_1, …, lincon_N].
    gap_row, con_row, r = [], [], 0
    for k in range(N + 1):
        if k < N:
            gap_row.append(r)
            r += nx
        con_row.append(r)
        r += ng[k]
    if sp_a.size1() != r:
        raise InputError(f"A has {sp_a.size1()} rows, the stages {r}")
    nzx = nx + nu
    coff = np.concatenate([[0], np.cumsum([ng[k] * nz[k] for k in range(N + 1)])])
    absrc = -np.ones(N * nx * nzx, dtype=np.int32)
    csrc = -np.ones(int(coff[-1]), dtype=np.int32)
    negi = -np.ones(N * nx, dtype=np.int32)
    row_stage, row_gap, row_local = np.empty(r, int), np.zeros(r, bool), np.empty(r, int)
    for k in range(N + 1):
        if k < N:
            sl = slice(gap_row[k], gap_row[k] + nx)
            row_stage[sl], row_gap[sl], row_local[sl] = k, True, np.arange(nx)
        sl = slice(con_row[k], con_row[k] + ng[k])
        row_stage[sl], row_local[sl] = k, np.arange(ng[k])
    rows, cols = sp_a.get_triplet()
    for e, (i, j) in enumerate(zip(rows, cols, strict=True)):
        k, kv, lv, li = row_stage[i], stage[j], local[j], row_local[i]
        if row_gap[i] and kv == k:
            absrc[(k * nx + li) * nzx + lv] = e
        elif row_gap[i] and kv == k + 1 and lv == li:
            negi[k * nx + li] = e
        elif not row_gap[i] and kv == k:
            csrc[coff[k] + li * nz[k] + lv] = e
        else:
            raise InputError(f"A's entry ({i}, {j}) is outside the stage structure")
    if np.any(negi < 0):
        raise InputError("a gap row has no −x_{k+1} entry")
    i32 = np.int32
    return _Maps(hsrc, absrc, csrc, negi, np.array(gap_row, i32), np.array(con_row, i32))


class OcpQp:
    """The QP on preallocated arrays: ``ins`` (as ``conic``'s inputs: nonzeros of H and A,
    g, bounds), ``outs`` (``x``, ``lam_x``, ``lam_a``), ``__call__`` returns the status (0:
    solved; :data:`STATUS`) and ``stats()`` reports it as CasADi does.

    Args:
        sp_h, sp_a: sparsity of ``H`` (stage blocks) and ``A`` (stage rows).
        N, nx, nu, ng: stage sizes (``ng`` per stage, N+1 of them; ``ng[0]`` usually 0).
        settings: termination (:class:`OcpQpSettings`).
    """

    def __init__(
        self,
        sp_h: cs.Sparsity,
        sp_a: cs.Sparsity,
        N: int,
        nx: int,
        nu: int,
        ng: list[int],
        settings: OcpQpSettings | None = None,
    ) -> None:
        self._lib = native.load(shape=(nx, nu))
        maps = stage_maps(sp_h, sp_a, N, nx, nu, ng)
        self.settings = s = settings or OcpQpSettings()
        n_w, n_a = sp_h.size1(), sp_a.size1()
        sizes = {"h": sp_h.nnz(), "g": n_w, "a": sp_a.nnz(), "lba": n_a, "uba": n_a}
        sizes |= {"lbx": n_w, "ubx": n_w}
        self.ins = {name: np.zeros(sizes[name]) for name in INPUTS}
        self.outs = {"x": np.zeros(n_w), "lam_x": np.zeros(n_w), "lam_a": np.zeros(n_a)}
        ng32 = np.asarray(ng, dtype=np.int32)
        ptr = _ptr
        handle = self._lib.cnmpc_ocpqp_new(
            N, nx, nu, ptr(ng32), n_w, n_a, ptr(maps.hsrc), ptr(maps.absrc), ptr(maps.csrc),
            ptr(maps.negi), ptr(maps.gap_row), ptr(maps.con_row),
        )  # fmt: skip
        if not handle:
            raise MemoryError(
                "riccati QP: workspace allocation failed (or a build for another shape)"
            )
        self._handle = ctypes.c_void_p(handle)
        self._lib.cnmpc_ocpqp_set(
            self._handle, s.iter_max, s.tol_stat, s.tol_eq, s.tol_ineq, s.tol_comp, s.mu0, s.t0,
            s.acceptable_stat, s.acceptable_comp, int(s.guess_active_set),
        )  # fmt: skip
        self._solve = self._lib.cnmpc_ocpqp_solve
        self._feedback = self._lib.cnmpc_ocpqp_feedback_call
        self._args: tuple[int, ...] = ()
        # feedback(): the linearisation point, the variable bounds and the step (n_w each),
        # and whether the step is finite; w is the caller's (bind_point), the rest ours.
        self._point = np.zeros(n_w)
        self._bounds = np.zeros((2, n_w))
        self._w_next = np.zeros(n_w)
        self._finite = ctypes.c_int(0)
        self._bind()
        self.status = -1

    def _bind(self) -> None:
        self._args = tuple(_ptr(self.ins[n]) for n in INPUTS) + tuple(
            _ptr(self.outs[n]) for n in OUTPUTS
        )
        data = tuple(_ptr(self.ins[n]) for n in INPUTS)
        b = _ptr(self._bounds)
        outs = tuple(_ptr(self.outs[n]) for n in OUTPUTS)
        self._feedback_call = native.FeedbackCall(
            self._handle.value, *data, _ptr(self._point), b, b + 8 * self._bounds.shape[1],
            *outs, _ptr(self._w_next), ctypes.addressof(self._finite),
        )  # fmt: skip
        self._feedback_ref = ctypes.byref(self._feedback_call)

    def feedback_entry(self, bounds: np.ndarray) -> tuple[native_build.KernelEntry, int, int]:
        """:meth:`feedback` for a caller in C that writes the variable bounds into ``bounds``
        (2, n_w) (``lbw``, ``ubw``; kept alive by the caller), once every array is bound
        (:meth:`bind_point`, :meth:`share`): the entry (output: the step), and the addresses of
        the flag "solved with a finite step" (int) and of the status (int) it writes. After a
        call, :meth:`took` records its status as :meth:`feedback` does."""
        check_shareable("bounds", bounds, np.zeros((2, self._bounds.shape[1])))
        data = tuple(_ptr(self.ins[n]) for n in INPUTS)
        outs = tuple(_ptr(self.outs[n]) for n in OUTPUTS)
        b = _ptr(bounds)
        self._entry_call = native.FeedbackCall(
            self._handle.value, *data, _ptr(self._point), b, b + 8 * bounds.shape[1],
            *outs, _ptr(self._w_next), ctypes.addressof(self._finite),
        )  # fmt: skip
        self._entry_status = ctypes.c_int(-1)
        fn = native_build.address(self._feedback)
        entry = native_build.KernelEntry(
            fn, ctypes.addressof(self._entry_call), bounds, self._w_next
        )
        return entry, ctypes.addressof(self._finite), ctypes.addressof(self._entry_status)

    @property
    def step(self) -> np.ndarray:
        """The last :meth:`feedback`'s step (a buffer the next call overwrites)."""
        return self._w_next

    def took(self) -> None:
        """Record the status of the last call through :meth:`feedback_entry`."""
        self.status = int(self._entry_status.value)

    def bind_point(self, w: np.ndarray) -> None:
        """Read :meth:`feedback`'s linearisation point from ``w`` (owned by the caller)."""
        check_shareable("w", w, self._point)
        self._point = w
        self._bind()

    def share(self, name: str, array: np.ndarray) -> None:
        """Read input ``name`` from ``array`` (owned by the caller) instead of our copy."""
        check_shareable(name, array, self.ins[name])
        self.ins[name] = array
        self._bind()

    def __call__(self) -> int:
        self.status = int(self._solve(self._handle, *self._args))
        return self.status

    def feedback(self, lbw: np.ndarray, ubw: np.ndarray) -> np.ndarray | None:
        """A real-time iteration's feedback in one call into C: the QP at the linearisation
        point ``w`` (:meth:`bind_point`) for ``lbw − w ≤ Δw ≤ ubw − w`` (written into
        ``ins["lbx"]``, ``ins["ubx"]``), solved, and the step ``clip(w + Δw, lbw, ubw)``, the
        same bits as in NumPy. Returns it (a buffer the next call overwrites: copy to keep),
        or ``None`` if the QP was not solved or its step is not finite (then :meth:`stats`
        says which, and the QP's data and bounds are in place for another solver)."""
        self._bounds[0], self._bounds[1] = lbw, ubw
        self.status = int(self._feedback(self._feedback_ref))
        return self._w_next if self._finite.value else None

    @property
    def iterations(self) -> int:
        """The last solve's interior-point iterations, or the active sets it tried if a
        guess solved it."""
        return int(self._lib.cnmpc_ocpqp_iterations(self._handle))

    def residuals(self) -> np.ndarray:
        """Inf-norms of stationarity, dynamics, inequalities and complementarity."""
        out = np.zeros(4)
        self._lib.cnmpc_ocpqp_residuals(self._handle, _ptr(out))
        return out

    def stats(self) -> dict[str, Any]:
        return {
            "success": self.status in SOLVED,
            "retryable": self.status in RETRYABLE,
            "return_status": STATUS.get(self.status, f"status {self.status}"),
            "iter_count": self.iterations,
        }

    def __del__(self) -> None:
        handle = getattr(self, "_handle", None)
        if handle is not None and handle.value:
            self._lib.cnmpc_ocpqp_free(handle)
            self._handle = None


def _ptr(a: np.ndarray) -> int:
    return a.ctypes.data
