"""The riccati QP solver (``cnmpc.solvers.ocpqp``, C) against CasADi's qpOASES on random
stage-structured QPs, its KKT conditions, its statuses, and its errors."""

from __future__ import annotations

import copy
import dataclasses

import casadi as cs
import numpy as np
import pytest

from cnmpc.errors import InputError
from cnmpc.solvers.ocpqp import OcpQp, OcpQpSettings, riccati_available
from cnmpc.solvers.ocpqp.solver import RETRYABLE, stage_maps

pytestmark = pytest.mark.skipif(not riccati_available(), reason="needs a C compiler")
INF = np.inf


class RandomQp:
    """A feasible OCP QP in CasADi's conic form, rows ``[gap_0, lincon_0, …, lincon_N]``:
    stage Hessians positive definite, dense dynamics, boxes with some infinite sides, general
    rows feasible at a known trajectory, ``x_0`` pinned."""

    def __init__(self, seed: int, N: int = 5, nx: int = 4, nu: int = 2, ng: int = 3) -> None:
        rng = np.random.default_rng(seed)
        self.N, self.nx, self.nu = N, nx, nu
        self.ng = [0] + [ng] * N
        nz = [nx + nu] * N + [nx]
        off = np.concatenate([[0], np.cumsum(nz)])
        n = int(off[-1])
        H = np.zeros((n, n))
        for k in range(N + 1):
            M = rng.normal(size=(nz[k], nz[k]))
            H[off[k] : off[k + 1], off[k] : off[k + 1]] = M @ M.T + 0.1 * np.eye(nz[k])
        # A feasible trajectory z: the constraints are built around it.
        z = rng.normal(size=n)
        rows, lb_a, ub_a = [], [], []
        for k in range(N + 1):
            if k < N:
                AB = rng.normal(scale=0.5, size=(nx, nx + nu)) + np.hstack(
                    [np.eye(nx), np.zeros((nx, nu))]
                )
                R = np.zeros((nx, n))
                R[:, off[k] : off[k + 1]] = AB
                R[:, off[k + 1] : off[k + 1] + nx] = -np.eye(nx)
                val = R @ z
                rows.append(R)
                lb_a += list(val)
                ub_a += list(val)
            if self.ng[k]:
                C = np.zeros((self.ng[k], n))
                C[:, off[k] : off[k + 1]] = rng.normal(size=(self.ng[k], nz[k]))
                val = C @ z
                lo = val - rng.uniform(0.0, 0.5, self.ng[k])
                hi = val + rng.uniform(0.0, 0.5, self.ng[k])
                lo[0], hi[-1] = -INF, INF  # one-sided rows too
                rows.append(C)
                lb_a += list(lo)
                ub_a += list(hi)
        A = np.vstack(rows)
        lbx = z - rng.uniform(0.0, 1.0, n)
        ubx = z + rng.uniform(0.0, 1.0, n)
        lbx[rng.random(n) < 0.3] = -INF
        ubx[rng.random(n) < 0.3] = INF
        lbx[:nx] = ubx[:nx] = z[:nx]  # x_0 pinned
        g = rng.normal(scale=5.0, size=n)
        self.H, self.A, self.g = H, A, g
        self.lba, self.uba, self.lbx, self.ubx = np.array(lb_a), np.array(ub_a), lbx, ubx
        self.sp_h = _sparsity(H)
        self.sp_a = _sparsity(A)

    def solver(self, settings: OcpQpSettings | None = None) -> OcpQp:
        qp = OcpQp(self.sp_h, self.sp_a, self.N, self.nx, self.nu, self.ng, settings)
        qp.ins["h"][:] = cs.DM(self.H)[self.sp_h].nonzeros()
        qp.ins["a"][:] = cs.DM(self.A)[self.sp_a].nonzeros()
        for name in ("g", "lba", "uba", "lbx", "ubx"):
            qp.ins[name][:] = getattr(self, name)
        return qp

    def reference(self) -> dict[str, np.ndarray]:
        """qpOASES (dense active set) on the same QP."""
        ref = cs.conic("ref", "qpoases", {"h": self.sp_h, "a": self.sp_a}, {"printLevel": "none"})
        sol = ref(
            h=self.H, g=self.g, a=self.A, lba=self.lba, uba=self.uba, lbx=self.lbx, ubx=self.ubx
        )
        return {k: np.asarray(v).ravel() for k, v in sol.items()}


def _sparsity(M: np.ndarray) -> cs.Sparsity:
    return cs.sparsify(cs.DM(M)).sparsity()


TIGHT = OcpQpSettings(
    tol_stat=1e-10,
    tol_eq=1e-10,
    tol_ineq=1e-10,
    tol_comp=1e-10,
    acceptable_stat=1e-10,
    acceptable_comp=1e-10,
)


SIZES = ({}, {"N": 8, "nx": 6, "nu": 3, "ng": 4})
SEEDS = range(12)


@pytest.fixture(scope="module")
def solved() -> list[tuple[RandomQp, OcpQp]]:
    """24 random QPs, each solved at tight tolerances, with its status."""
    out = []
    for size in SIZES:
        for seed in SEEDS:
            p = RandomQp(seed, **size)
            qp = p.solver(TIGHT)
            qp()
            out.append((p, qp))
    return out


def test_most_random_qps_are_solved(solved: list) -> None:
    """The start (the linearisation point) suits the closed loop, where it is near the
    solution; from these random starts, at tolerances of 1e-10, 18 of 24 converge and the others
    report a failure, which the RTI backend hands to HPIPM."""
    statuses = [qp.status for _, qp in solved]
    assert sum(s == 0 for s in statuses) >= 16, statuses
    assert set(statuses) <= {0} | RETRYABLE


def test_every_solved_qp_matches_an_active_set_solver(solved: list) -> None:
    """No wrong answer is reported as solved: each status-0 solution and its multipliers are
    qpOASES's."""
    for p, qp in solved:
        if qp.status != 0:
            continue
        ref = p.reference()
        np.testing.assert_allclose(qp.outs["x"], ref["x"], atol=1e-7)
        np.testing.assert_allclose(qp.outs["lam_a"], ref["lam_a"], atol=1e-6)
        np.testing.assert_allclose(qp.outs["lam_x"], ref["lam_x"], atol=1e-6)


def test_solved_qps_satisfy_the_kkt_conditions(solved: list) -> None:
    """CasADi's sign convention: ``H x + g + Aᵀλ_a + λ_x = 0``, λ > 0 on upper bounds."""
    for p, qp in solved:
        if qp.status != 0:
            continue
        x, la, lx = qp.outs["x"], qp.outs["lam_a"], qp.outs["lam_x"]
        np.testing.assert_allclose(p.H @ x + p.g + p.A.T @ la + lx, 0.0, atol=1e-7)
        ax = p.A @ x
        assert np.all(ax >= p.lba - 1e-8) and np.all(ax <= p.uba + 1e-8)
        assert np.all(x >= p.lbx - 1e-8) and np.all(x <= p.ubx + 1e-8)
        ineq = p.lba < p.uba
        assert np.all(la[ineq][ax[ineq] > p.lba[ineq] + 1e-6] >= -1e-6)  # none pulls off a bound
        assert np.all(la[ineq][ax[ineq] < p.uba[ineq] - 1e-6] <= 1e-6)
        free = (x > p.lbx + 1e-6) & (x < p.ubx - 1e-6)
        np.testing.assert_allclose(lx[free], 0.0, atol=1e-6)
        assert qp.residuals()[0] <= 1e-10


def test_a_second_solve_reuses_the_workspace() -> None:
    p = RandomQp(0)
    qp = p.solver(TIGHT)
    qp()
    first = qp.outs["x"].copy()
    qp.ins["g"][:] *= 2.0
    qp()
    qp.ins["g"][:] /= 2.0
    qp()
    np.testing.assert_allclose(qp.outs["x"], first, atol=1e-12)


def test_statuses() -> None:
    p = RandomQp(5)
    qp = p.solver(OcpQpSettings(iter_max=1))
    assert qp() == 1 and qp.stats()["return_status"] == "iteration limit"
    assert not qp.stats()["success"] and qp.iterations == 1
    qp = p.solver()
    qp.ins["ubx"][0] += 1.0  # x_0 not pinned
    assert qp() == 2
    qp = p.solver()
    qp.ins["g"][3] = np.nan
    assert qp() == 4 and qp.stats()["return_status"].startswith("not finite")
    assert not qp.stats()["retryable"]
    qp = p.solver()
    qp.ins["lbx"][p.nx + 1] = qp.ins["ubx"][p.nx + 1] + 1.0
    assert qp() == 6 and "lower bound above its upper" in qp.stats()["return_status"]


def test_a_stopped_solve_keeps_an_iterate_within_the_acceptable_tolerances() -> None:
    """Stopped by the iteration limit, a solve whose iterate meets ``acceptable_*`` returns
    it as solved (status 7); with the acceptable tolerances at the final ones it fails."""
    p = RandomQp(1)
    exact = p.solver(TIGHT)
    assert exact() == 0
    loose = dataclasses.replace(TIGHT, acceptable_stat=1e-3, acceptable_comp=1e-3)
    for limit in range(1, TIGHT.iter_max):
        qp = p.solver(dataclasses.replace(loose, iter_max=limit))
        if qp() == 7:
            break
    else:
        pytest.fail("no iteration limit stopped at an acceptable iterate")
    assert qp.stats()["success"] and "acceptable" in qp.stats()["return_status"]
    res = qp.residuals()
    assert res[0] <= 1e-3 and res[3] <= 1e-3 and max(res[0], res[3]) > 1e-10
    assert np.abs(qp.outs["x"] - exact.outs["x"]).max() < 0.1 * np.abs(exact.outs["x"]).max()
    strict = p.solver(dataclasses.replace(TIGHT, iter_max=limit))
    assert strict() == 1 and not strict.stats()["success"]


def test_shared_inputs_are_read_in_place() -> None:
    p = RandomQp(0)
    qp = p.solver(TIGHT)
    g = p.g.copy()
    qp.share("g", g)
    qp()
    ref = qp.outs["x"].copy()
    g *= 0.0
    qp()
    assert np.abs(qp.outs["x"] - ref).max() > 1e-3
    with pytest.raises(ValueError, match="expected"):
        qp.share("g", np.zeros(3))


def test_structure_errors_name_the_entry() -> None:
    p = RandomQp(7, N=3)
    H = p.H.copy()
    H[0, -1] = H[-1, 0] = 1.0  # couples stage 0 with stage N
    with pytest.raises(InputError, match="couples stages 3 and 0"):
        stage_maps(_sparsity(H), p.sp_a, p.N, p.nx, p.nu, p.ng)
    A = p.A.copy()
    A[0, -1] = 1.0  # a gap row of stage 0 on x_N
    with pytest.raises(InputError, match="outside the stage structure"):
        stage_maps(p.sp_h, _sparsity(A), p.N, p.nx, p.nu, p.ng)
    with pytest.raises(InputError, match="rows"):
        stage_maps(p.sp_h, p.sp_a, p.N, p.nx, p.nu, [0, 1, 1, 1])


def test_settings_are_validated() -> None:
    with pytest.raises(InputError, match=r"unknown \['tol'\]"):
        OcpQpSettings.from_mapping({"tol": 1e-6})
    with pytest.raises(InputError, match="tol_stat must be a positive number, got -1"):
        OcpQpSettings.from_mapping({"tol_stat": -1.0})
    with pytest.raises(InputError, match="iter_max must be an integer ≥ 1, got 0"):
        OcpQpSettings.from_mapping({"iter_max": 0})
    with pytest.raises(InputError, match="guess_active_set must be True or False, got 1"):
        OcpQpSettings.from_mapping({"guess_active_set": 1})


def _widened(p: RandomQp) -> RandomQp:
    """``p`` with every bound and row (but x_0's and the gaps') 1000 away: none is active."""
    wide = copy.copy(p)
    wide.lbx, wide.ubx = p.lbx.copy(), p.ubx.copy()
    wide.lbx[p.nx :], wide.ubx[p.nx :] = -1e3, 1e3
    rows = p.lba < p.uba
    wide.lba, wide.uba = p.lba.copy(), p.uba.copy()
    wide.lba[rows], wide.uba[rows] = -1e3, 1e3
    return wide


def test_a_qp_with_no_active_inequality_takes_one_riccati_step() -> None:
    """Its solution is the equality-constrained one: one factorisation and solve, the same as
    the interior point's (and qpOASES's), and within every bound."""
    p = _widened(RandomQp(3))
    qp = p.solver(TIGHT)
    assert qp() == 0 and qp.iterations == 1
    ipm = p.solver(dataclasses.replace(TIGHT, guess_active_set=False))
    assert ipm() == 0 and ipm.iterations > 1
    ref = p.reference()
    for name, tol in (("x", 1e-9), ("lam_a", 1e-8), ("lam_x", 1e-8)):
        np.testing.assert_allclose(qp.outs[name], ref[name], atol=tol)
        np.testing.assert_allclose(qp.outs[name], ipm.outs[name], atol=1e-7)
    np.testing.assert_array_equal(qp.outs["lam_x"][p.nx :], 0.0)  # no bound holds it
    assert qp.residuals()[0] <= 1e-10


def test_a_qp_no_guess_solves_is_left_to_the_interior_point() -> None:
    """The first solve: the QP without its inequalities breaks a bound, and no exchange of
    the next two finds the active set: the solve is the interior point's, bit for bit."""
    p = RandomQp(5)
    ref = p.reference()
    active = np.abs(ref["lam_x"][p.nx :]).max() > 1e-3 or np.abs(ref["lam_a"]).max() > 1e-3
    assert active
    qp, ipm = p.solver(), p.solver(OcpQpSettings(guess_active_set=False))
    assert qp() == ipm() == 0
    assert qp.iterations == ipm.iterations > 1
    for name in ("x", "lam_a", "lam_x"):
        np.testing.assert_array_equal(qp.outs[name], ipm.outs[name])


def test_a_qp_like_the_last_is_solved_by_its_active_set_in_one_step() -> None:
    """The last solution's active bounds and rows as equalities: one factorisation instead of
    the interior point's several, and qpOASES's solution to the inequalities' tolerance (1e-8),
    its multipliers to the stationarity's."""
    for seed in (5, 7, 9):
        p = RandomQp(seed)
        qp, ipm = p.solver(), p.solver(OcpQpSettings(guess_active_set=False))
        assert qp() == 0 and qp.iterations > 1  # the first solve: nothing to guess from
        for solver in (qp, ipm):
            solver.ins["g"][:] += 1e-3 * np.random.default_rng(seed).normal(size=p.g.size)
        assert qp() == 0 == ipm() and qp.iterations == 1 < ipm.iterations
        p.g = qp.ins["g"].copy()
        ref = p.reference()
        np.testing.assert_allclose(qp.outs["x"], ref["x"], atol=1e-8)
        np.testing.assert_allclose(qp.outs["x"], ipm.outs["x"], atol=1e-6)
        for name in ("lam_a", "lam_x"):
            np.testing.assert_allclose(qp.outs[name], ref[name], atol=1e-6)
        # Stationarity a tenth of tol_stat (1e-5): these seeds end at 0.7-3e-7 from the last
        # solution's multiplier estimates (4-7e-8 from estimates of 0), with x 10-100x
        # closer to qpOASES's.
        stat, dyn, ineq, comp = qp.residuals()
        assert stat <= 1e-6 and dyn <= 1e-12 and ineq <= 1e-8 and comp <= 1e-8


def test_a_changed_active_set_is_found_by_exchanges() -> None:
    """A gradient moved far enough to change the active set: the first guess breaks a sign or
    a bound, and one or two primal-dual exchanges find qpOASES's solution."""
    for seed in (1, 5, 6, 8, 11):
        p = RandomQp(seed)
        qp = p.solver()
        assert qp() == 0
        ref = p.reference()
        before = (np.abs(ref["lam_x"][p.nx :]) > 1e-6, np.abs(ref["lam_a"]) > 1e-6)
        qp.ins["g"][:] += np.random.default_rng(seed).normal(size=p.g.size)
        assert qp() == 0 and qp.iterations in (2, 3)
        p.g = qp.ins["g"].copy()
        ref = p.reference()
        after = (np.abs(ref["lam_x"][p.nx :]) > 1e-6, np.abs(ref["lam_a"]) > 1e-6)
        assert any(np.any(b != a) for b, a in zip(before, after, strict=True))
        np.testing.assert_allclose(qp.outs["x"], ref["x"], atol=1e-8)
        for name in ("lam_a", "lam_x"):
            np.testing.assert_allclose(qp.outs[name], ref[name], atol=1e-6)


def test_qps_that_alternate_are_each_solved_by_their_own_active_set() -> None:
    """Two QPs in turn (two gradients, two active sets), as a held arm's plan alternates: the
    set before last is the one, so after two alternations each QP is solved at its first
    set, where the last solution's set alone took exchanges every time; every solution is
    qpOASES's."""
    p = RandomQp(5)
    g_a = p.g.copy()
    g_b = g_a + np.random.default_rng(5).normal(size=g_a.size)
    refs = []
    for g in (g_a, g_b):
        p.g = g
        refs.append(p.reference())
    active = [np.abs(r["lam_x"][p.nx :]) > 1e-6 for r in refs]
    assert np.any(active[0] != active[1])  # the two sets differ
    qp = p.solver()
    iterations = []
    for i in range(8):
        qp.ins["g"][:] = (g_a, g_b)[i % 2]
        assert qp() == 0
        iterations.append(qp.iterations)
        # the first solve is the interior point's, within its tolerances
        np.testing.assert_allclose(qp.outs["x"], refs[i % 2]["x"], atol=1e-8 if i else 1e-6)
        for name in ("lam_a", "lam_x"):
            np.testing.assert_allclose(qp.outs[name], refs[i % 2][name], atol=1e-6)
    assert min(iterations[2:4]) > 1  # the last set is the other QP's: it takes exchanges
    assert iterations[4:] == [1, 1, 1, 1], iterations


def test_every_solve_of_a_drifting_sequence_is_right() -> None:
    """Closed loop in miniature: each QP a small random change of the last (gradient, bounds
    and rows), solved with the last one's active set as the guess. Each solve is either the
    interior point's, bit for bit (the guess failed), or a guessed one with qpOASES's
    solution to 1e-8 (the interior point's own is within its tolerances, ~1e-4 here)."""
    kinds = {"guessed": 0, "interior point": 0}
    for seed in range(8):
        rng = np.random.default_rng(100 + seed)
        p = RandomQp(seed, **SIZES[seed % 2])
        qp, ipm = p.solver(), p.solver(OcpQpSettings(guess_active_set=False))
        for _ in range(6):
            status = qp()
            assert status == ipm() or status == 0
            if all(np.array_equal(qp.outs[n], ipm.outs[n]) for n in ("x", "lam_a", "lam_x")):
                kinds["interior point"] += 1
            else:
                assert status == 0
                ref = p.reference()
                np.testing.assert_allclose(qp.outs["x"], ref["x"], atol=1e-8)
                for name in ("lam_a", "lam_x"):
                    np.testing.assert_allclose(qp.outs[name], ref[name], atol=1e-6)
                kinds["guessed"] += 1
            p.g = p.g + rng.normal(scale=0.3, size=p.g.size)
            shift = rng.normal(scale=0.05, size=p.lba.size) * (p.lba < p.uba)
            p.lba, p.uba = p.lba + shift, p.uba + shift
            p.lbx = np.concatenate([p.lbx[: p.nx], p.lbx[p.nx :] - 0.02])
            for solver in (qp, ipm):
                for name in ("g", "lba", "uba", "lbx"):
                    solver.ins[name][:] = getattr(p, name)
    assert min(kinds.values()) >= 5, kinds  # both paths are exercised


def test_a_wrong_guess_leaves_the_qp_to_the_interior_point() -> None:
    """After a solve with active rows, a QP with none active (every bound 1000 away) breaks
    the guess's multiplier signs: the interior point solves it, bit for bit as without the
    guess; the next such QP is guessed right (nothing active)."""
    p = RandomQp(5)
    wide = _widened(p)
    qp, cold = p.solver(TIGHT), wide.solver(dataclasses.replace(TIGHT, guess_active_set=False))
    qp()  # rows active
    for name in ("lbx", "ubx", "lba", "uba"):
        qp.ins[name][:] = getattr(wide, name)
    assert qp() == 0 == cold() and qp.iterations == cold.iterations > 1
    for name in ("x", "lam_a", "lam_x"):
        np.testing.assert_array_equal(qp.outs[name], cold.outs[name])
    assert qp() == 0 and qp.iterations == 1


@pytest.mark.parametrize("seed", range(8))
def test_the_feedback_is_the_bounds_the_solve_and_the_clip_bit_for_bit(seed: int) -> None:
    """``feedback(lbw, ubw)`` at a point w: the bounds ``lbw − w``, ``ubw − w`` written into
    the QP's inputs, the QP solved, and ``clip(w + Δw, lbw, ubw)``, the same bits as those
    steps in NumPy with ``__call__``; a QP it cannot solve gives ``None`` and its status."""
    p = RandomQp(seed, **SIZES[seed % 2])
    rng = np.random.default_rng(seed)
    w = rng.normal(size=len(p.g))
    # Variable bounds of the NLP whose QP bounds are p's (infinite sides stay infinite).
    lbw, ubw = p.lbx + w, p.ubx + w
    lbw[: p.nx] = ubw[: p.nx]  # x_0 pinned exactly
    two_calls = p.solver()
    np.subtract(lbw, w, out=two_calls.ins["lbx"])
    np.subtract(ubw, w, out=two_calls.ins["ubx"])
    status = two_calls()
    want = np.minimum(np.maximum(w + two_calls.outs["x"], lbw), ubw)
    fused = p.solver()
    fused.ins["lbx"][:] = fused.ins["ubx"][:] = np.nan  # the feedback writes them
    point = w.copy()
    fused.bind_point(point)
    got = fused.feedback(lbw, ubw)
    assert fused.status == status and two_calls.stats()["success"]
    np.testing.assert_array_equal(got, want)
    for name in ("lbx", "ubx"):
        np.testing.assert_array_equal(fused.ins[name], two_calls.ins[name])
    for name in ("x", "lam_x", "lam_a"):
        np.testing.assert_array_equal(fused.outs[name], two_calls.outs[name])
    # The point is read in place (the bounds are written before the solve, whatever its
    # outcome); a QP the solver cannot solve gives no step.
    point[p.nx] += 1e-3
    fused.feedback(lbw, ubw)
    np.testing.assert_array_equal(fused.ins["lbx"], lbw - point)
    failing = p.solver(OcpQpSettings(iter_max=1, guess_active_set=False))
    failing.bind_point(w)
    assert failing.feedback(lbw, ubw) is None and failing.status == 1
    with pytest.raises(ValueError, match="expected"):
        failing.bind_point(np.zeros(3))
