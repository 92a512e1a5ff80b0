/* cnmpc: the RTI's obstacle-row screening in one call a step (solvers/rti/screen_kernel.py).
 *
 * Per stage, the M of its m obstacle rows with the smallest value (-lba: d^2 - d_min^2 +
 * slack at the linearisation point), ordered by value, ties and NaN (last) by row, as NumPy's
 * stable argsort orders them; then the screened QP's row list, its constraint-matrix
 * nonzeros and its bounds. Only copies and comparisons: the same bits as the NumPy code of
 * solvers/rti/screening.py.
 */
#include <math.h>

/* (va, a) comes before (vb, b): by value, NaN after every number, then by index */
static int before(double va, int a, double vb, int b) {
  int na = isnan(va), nb = isnan(vb);
  if (na != nb) return nb;
  if (!na && va != vb) return va < vb;
  return a < b;
}

/* keep (N x M): the kept rows of each stage (0..m-1); rows (n_rows): screened row -> full
 * row; a_out, lba_out, uba_out: the screened QP's nonzeros and bounds. c_src entries equal to
 * n_a stand for a structural zero. */
void cnmpc_screen(int N, int m, int M, int nx, const int *con_rows, const int *rows0,
                  int n_rows, const int *slots, const int *gap_src, const int *gap_dst,
                  int n_gap, const int *c_src, const int *c_dst, const double *a, int n_a,
                  const double *lba, const double *uba, int *keep, long long *rows, double *a_out,
                  double *lba_out, double *uba_out) {
  double kv[M > 0 ? M : 1];
  for (int i = 0; i < n_rows; i++) rows[i] = rows0[i];
  for (int k = 0; k < N; k++) {
    const int *cr = con_rows + k * m;
    int *kk = keep + k * M, n = 0;
    for (int j = 0; j < m; j++) { /* insertion into the M best so far, in order */
      double v = -lba[cr[j]];
      if (n == M && !before(v, j, kv[M - 1], kk[M - 1])) continue;
      int pos = n < M ? n++ : M - 1;
      for (; pos > 0 && before(v, j, kv[pos - 1], kk[pos - 1]); pos--) {
        kv[pos] = kv[pos - 1];
        kk[pos] = kk[pos - 1];
      }
      kv[pos] = v;
      kk[pos] = j;
    }
    for (int i = 0; i < M; i++) rows[slots[k * M + i]] = cr[kk[i]];
  }
  for (int e = 0; e < n_gap; e++) a_out[gap_dst[e]] = a[gap_src[e]];
  for (int k = 0; k < N; k++)
    for (int i = 0; i < M; i++) {
      const int *src = c_src + (k * m + keep[k * M + i]) * nx, *dst = c_dst + (k * M + i) * nx;
      for (int c = 0; c < nx; c++) a_out[dst[c]] = src[c] < n_a ? a[src[c]] : 0.0;
    }
  for (int i = 0; i < n_rows; i++) {
    lba_out[i] = lba[rows[i]];
    uba_out[i] = uba[rows[i]];
  }
}

/* cnmpc_screen's arguments as one struct (screen_kernel.py declares the same fields), all fixed
 * for the kernel's life: ctypes converts each argument of a call, and 22 cost 2.4 us. */
typedef struct {
  int N, m, M, nx;
  const int *con_rows, *rows0;
  int n_rows;
  const int *slots, *gap_src, *gap_dst;
  int n_gap;
  const int *c_src, *c_dst;
  const double *a;
  int n_a;
  const double *lba, *uba;
  int *keep;
  long long *rows;
  double *a_out, *lba_out, *uba_out;
} screen_call_t;
void cnmpc_screen_call(const screen_call_t *c) {
  cnmpc_screen(c->N, c->m, c->M, c->nx, c->con_rows, c->rows0, c->n_rows, c->slots, c->gap_src,
               c->gap_dst, c->n_gap, c->c_src, c->c_dst, c->a, c->n_a, c->lba, c->uba, c->keep,
               c->rows, c->a_out, c->lba_out, c->uba_out);
}
