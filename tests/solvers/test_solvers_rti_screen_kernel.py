"""The compiled obstacle-row screening against its NumPy code, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from cnmpc.solvers.rti.layout import qp_layout
from cnmpc.solvers.rti.linearise import gauss_newton_qp
from cnmpc.solvers.rti.screen_kernel import ScreenKernel, library
from cnmpc.solvers.rti.screening import Screen, screen


@pytest.fixture(scope="module")
def screened(first_step) -> tuple[Screen, int, int]:
    """fixed-pose-obstacles' screen of 4 rows a stage, its full rows and nonzeros."""
    tr = first_step("fixed-pose-obstacles")[0]
    lay = qp_layout(tr)
    _, sp_a = gauss_newton_qp(tr, lay, 1e-6, compiled=False)
    return screen(tr, lay, sp_a, 4), tr.n_g, sp_a.nnz()


def _full_qp(n_g: int, nnz: int, seed: int) -> dict[str, np.ndarray]:
    """Random full-QP data whose values tie (rounded), with parked rows (−∞) and a NaN."""
    rng = np.random.default_rng(seed)
    lba = np.round(rng.normal(size=n_g), 1)
    lba[rng.random(n_g) < 0.2] = -np.inf
    lba[rng.integers(n_g)] = np.nan
    return {"a": rng.normal(size=nnz), "lba": lba, "uba": lba + rng.random(n_g)}


def _qp_ins(sc: Screen) -> dict[str, np.ndarray]:
    n_rows = len(sc.rows)
    return {"a": np.zeros(sc.sparsity.nnz()), "lba": np.zeros(n_rows), "uba": np.zeros(n_rows)}


def test_the_kept_rows_are_the_smallest_values_in_order(screened) -> None:
    """Each stage keeps its M smallest values, ascending, ties by row, NaN last."""
    sc, n_g, nnz = screened
    for seed in range(5):
        lba = _full_qp(n_g, nnz, seed)["lba"]
        rows, keep = sc.select(lba)
        value = -lba[sc.con_rows]
        M = keep.shape[1]
        for k, kept in enumerate(keep):
            v = value[k]
            key = [(bool(np.isnan(x)), 0.0 if np.isnan(x) else x, j) for j, x in enumerate(v)]
            assert list(kept) == [j for *_, j in sorted(key)][:M]
        np.testing.assert_array_equal(rows[sc.slots], np.take_along_axis(sc.con_rows, keep, 1))


def test_the_compiled_screening_gives_the_numpy_bits(screened) -> None:
    """Rows, constraint nonzeros and bounds of the screened QP, C against NumPy, on data
    with ties, parked rows and a NaN."""
    lib = library()
    if lib is None:
        pytest.skip("no working C compiler")
    sc, n_g, nnz = screened
    for seed in range(5):
        full = _full_qp(n_g, nnz, seed)
        out_c, out_np = _qp_ins(sc), _qp_ins(sc)
        rows_c = ScreenKernel(sc, full, out_c, lib)().copy()
        rows_np = ScreenKernel(sc, full, out_np, None)().copy()
        np.testing.assert_array_equal(rows_c, rows_np)
        for name in ("a", "lba", "uba"):
            np.testing.assert_array_equal(out_c[name], out_np[name])
        assert np.isnan(out_c["lba"]).sum() <= 1  # NaN sorts last: kept only if too few rows


def test_a_kernel_call_follows_the_data_in_place(screened) -> None:
    """The kernel reads and writes the arrays it was made with: new data, new QP."""
    lib = library()
    sc, n_g, nnz = screened
    full, out = _full_qp(n_g, nnz, 0), _qp_ins(sc)
    kernel = ScreenKernel(sc, full, out, lib)
    kernel()
    first = out["lba"].copy()
    full["lba"][:] = _full_qp(n_g, nnz, 1)["lba"]
    rows = kernel()
    np.testing.assert_array_equal(out["lba"], full["lba"][rows])
    assert not np.array_equal(out["lba"], first, equal_nan=True)
