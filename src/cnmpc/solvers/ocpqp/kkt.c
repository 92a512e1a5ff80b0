/* The stage-wise linear algebra of the riccati QP solver (ocpqp.h): products with the stage
 * blocks, the slots' values, the Riccati factorisation of the barrier-augmented stage
 * Hessians and its solves, and the KKT residuals. Dense row-major loops of these small sizes
 * (nx, nu up to ~20) are vectorised by the compiler (-O3 -march=native). */
#include "ocpqp.h"

/* y = P x for a symmetric P (n x n, row-major), as the sum of x_i times row i of P: whole
 * rows, which vectorise, where mv's short dot products end in horizontal sums. With the
 * vectorised P_k update in factorise: 11-13 % less time per QP on the captured closed loops of
 * fixed-pose, fixed-pose-obstacles and panda-self-collision, 3 % on
 * mobile-trajectory-constrained (docs/solvers-history.md, session 19). */
static void symv(int n, const double *restrict P, const double *restrict x, double *restrict y) {
  for (int j = 0; j < n; j++) y[j] = 0.0;
  for (int i = 0; i < n; i++) {
    double xi = x[i];
    const double *restrict row = P + i * n;
    PRAGMA_(omp simd)
    for (int j = 0; j < n; j++) y[j] += row[j] * xi;
  }
}
/* y += M' x, M (r x c) row-major */
static void mtv_add(int r, int c, const double *M, const double *x, double *y) {
  for (int i = 0; i < r; i++) {
    double xi = x[i];
    const double *row = M + i * c;
    for (int j = 0; j < c; j++) y[j] += row[j] * xi;
  }
}

/* y = [A B]_k z (nx), from [A B]'s nonzeros by column */
static void ab_mv(const ws_t *w, int k, const double *z, double *y) {
  int nzx = NX_(w) + NU_(w);
  const int *cs = w->colnz_start + k * (nzx + 1);
  for (int i = 0; i < NX_(w); i++) y[i] = 0.0;
  for (int j = 0; j < nzx; j++) {
    double zj = z[j];
    for (int e = cs[j]; e < cs[j + 1]; e++) y[w->colnz_row[e]] += w->AB[w->colnz_pos[e]] * zj;
  }
}
/* y += [A B]_k' x (nzx) */
void ab_mtv_add(const ws_t *w, int k, const double *x, double *y) {
  int nzx = NX_(w) + NU_(w);
  const int *cs = w->colnz_start + k * (nzx + 1);
  for (int j = 0; j < nzx; j++) {
    double s = 0.0;
    for (int e = cs[j]; e < cs[j + 1]; e++) s += w->AB[w->colnz_pos[e]] * x[w->colnz_row[e]];
    y[j] += s;
  }
}
/* y = H_k z, from H's nonzeros by row */
void h_mv(const ws_t *w, int k, const double *z, double *y) {
  int nz = nz_of(w, k);
  const int *rs = w->hrow_start + w->zoff[k] + k;
  const double *H = w->H + w->hoff[k];
  for (int i = 0; i < nz; i++) {
    double s = 0.0;
    for (int e = rs[i]; e < rs[i + 1]; e++) s += H[w->hrow_pos[e]] * z[w->hrow_col[e]];
    y[i] = s;
  }
}

/* Constraint values s_i * row_i . z - bound_i of every slot into ri (0 where masked: an
 * infinite bound must not reach the arithmetic). */
void slot_values(ws_t *w) {
  int N = w->N, gi = 0;
  for (int k = 0; k <= N; k++) {
    int nz = nz_of(w, k), ng = w->ng[k];
    const double *z = w->z + w->zoff[k], *lb = w->lb + w->zoff[k], *ub = w->ub + w->zoff[k];
    const double *mk = w->mask + w->soff[k];
    double *Cz = w->Cz + gi;
    mv(ng, nz, w->C + w->coff[k], z, Cz);
    double *ri = w->ri + w->soff[k];
    for (int i = 0; i < nz; i++) {
      ri[i] = mk[i] != 0.0 ? z[i] - lb[i] : 0.0;
      ri[nz + i] = mk[nz + i] != 0.0 ? ub[i] - z[i] : 0.0;
    }
    for (int j = 0; j < ng; j++) {
      ri[2 * nz + j] = mk[2 * nz + j] != 0.0 ? Cz[j] - w->lg[gi + j] : 0.0;
      ri[2 * nz + ng + j] = mk[2 * nz + ng + j] != 0.0 ? w->ug[gi + j] - Cz[j] : 0.0;
    }
    gi += ng;
  }
}

/* g' = sum_i s_i row_i' y_i on stage k (y over the stage's slots), added to out */
void slots_T_add(ws_t *w, int k, const double *y, double *out) {
  int nz = nz_of(w, k), ng = w->ng[k];
  for (int i = 0; i < nz; i++) out[i] += y[i] - y[nz + i];
  double *d = w->tmp1;
  for (int j = 0; j < ng; j++) d[j] = y[2 * nz + j] - y[2 * nz + ng + j];
  mtv_add(ng, nz, w->C + w->coff[k], d, out);
}

/* In place, lower. A pivot lost to rounding (the barrier terms of active rows reach 1e12 and
 * more, and the classical Riccati's subtraction P = G_xx - M'M cancels at that scale) is
 * floored at PIVOT_FLOOR times its diagonal entry instead of failing; 1 if not finite. */
#define PIVOT_FLOOR 1e-12
static int cholesky(int n, double *A) {
  for (int j = 0; j < n; j++) {
    double d0 = A[j * n + j], s = d0;
    SIMD_SUM(s)
    for (int k = 0; k < j; k++) s -= A[j * n + k] * A[j * n + k];
    double floor_ = PIVOT_FLOOR * fabs(d0) + 1e-300;
    if (!isfinite(s)) return 1;
    if (s < floor_) s = floor_;
    s = sqrt(s);
    A[j * n + j] = s;
    for (int i = j + 1; i < n; i++) {
      double v = A[i * n + j];
      SIMD_SUM(v)
      for (int k = 0; k < j; k++) v -= A[i * n + k] * A[j * n + k];
      A[i * n + j] = v / s;
    }
    for (int i = 0; i < j; i++) A[i * n + j] = 0.0;
  }
  return 0;
}
static void fwd_sub(int n, const double *L, double *x) { /* x <- L^-1 x */
  for (int i = 0; i < n; i++) {
    double s = x[i];
    SIMD_SUM(s)
    for (int k = 0; k < i; k++) s -= L[i * n + k] * x[k];
    x[i] = s / L[i * n + i];
  }
}
static void bwd_sub(int n, const double *L, double *x) { /* x <- L^-T x */
  for (int i = n - 1; i >= 0; i--) {
    double s = x[i];
    for (int k = i + 1; k < n; k++) s -= L[k * n + i] * x[k];
    x[i] = s / L[i * n + i];
  }
}

/* G = H_k + G_k' W G_k (nz x nz, row-major): the stage's Hessian with the barrier terms of
 * its slots, W = lam / t. Rows of C add over their nonzero columns only. */
static void barrier_hessian(const ws_t *w, int k, double *G) {
  int nz = nz_of(w, k), ng = w->ng[k];
  memcpy(G, w->H + w->hoff[k], sizeof(double) * nz * nz);
  const double *tk = w->t + w->soff[k], *lk = w->lam + w->soff[k], *mk = w->mask + w->soff[k];
  for (int i = 0; i < nz; i++)
    G[i * nz + i] += mk[i] * lk[i] / tk[i] + mk[nz + i] * lk[nz + i] / tk[nz + i];
  const double *C = w->C + w->coff[k];
  int gk = w->goff[k];
  for (int j = 0; j < ng; j++) {
    int a1 = 2 * nz + j, a2 = 2 * nz + ng + j;
    double wj = mk[a1] * lk[a1] / tk[a1] + mk[a2] * lk[a2] / tk[a2];
    if (wj == 0.0) continue;
    const double *cj = C + j * nz;
    int lo = w->clo[gk + j], hi = w->chi[gk + j];
    for (int r = lo; r < hi; r++) {
      double cr = wj * cj[r];
      if (cr == 0.0) continue;
      double *gr = G + r * nz;
      for (int c = lo; c < hi; c++) gr[c] += cr * cj[c];
    }
  }
}

/* Riccati factorisation of the barrier-augmented Hessians; 1 if not positive definite. */
int factorise(ws_t *w) {
  int N = w->N, nx = NX_(w), nu = NU_(w), nzx = nx + nu;
  barrier_hessian(w, N, w->P + N * nx * nx); /* P_N */
  double *PA = w->tmp1, *PB = w->tmp2;
  for (int k = N - 1; k >= 0; k--) {
    const double *P = w->P + (k + 1) * nx * nx;
    /* YT = (P [A B])' (nzx x nx): row j is sum over column j's nonzeros a_lj P[l, :] */
    double *YT = PA;
    const int *cs = w->colnz_start + k * (nzx + 1);
    for (int j = 0; j < nzx; j++) {
      double *y = YT + j * nx;
      for (int i = 0; i < nx; i++) y[i] = 0.0;
      for (int e = cs[j]; e < cs[j + 1]; e++) {
        double a = w->AB[w->colnz_pos[e]];
        const double *pl = P + w->colnz_row[e] * nx;
        for (int i = 0; i < nx; i++) y[i] += a * pl[i];
      }
    }
    /* G = H_k + G_k' W G_k + [A B]' P [A B] (nzx x nzx) into PB: row i adds a_li times
     * row l of Y = P [A B] = YT' for each nonzero a_li of column i (whole rows: vectorised) */
    double *Y = w->tmp3;
    for (int j = 0; j < nzx; j++)
      for (int l = 0; l < nx; l++) Y[l * nzx + j] = YT[j * nx + l];
    barrier_hessian(w, k, PB);
    for (int i = 0; i < nzx; i++) {
      double *gi = PB + i * nzx;
      for (int e = cs[i]; e < cs[i + 1]; e++) {
        double a = w->AB[w->colnz_pos[e]];
        const double *yl = Y + w->colnz_row[e] * nzx;
        for (int j = 0; j < nzx; j++) gi[j] += a * yl[j];
      }
    }
    /* Ru = G_uu, Su = G_ux */
    double *L = w->L + k * nu * nu, *M = w->M + k * nu * nx;
    for (int i = 0; i < nu; i++) {
      for (int j = 0; j < nu; j++) L[i * nu + j] = PB[(nx + i) * nzx + nx + j];
      for (int j = 0; j < nx; j++) M[i * nx + j] = PB[(nx + i) * nzx + j];
    }
    if (cholesky(nu, L)) return 1;
    /* M = L^-1 Su, a row of M at a time: the inner loops run along rows (vectorised) */
    for (int i = 0; i < nu; i++) {
      double *mi = M + i * nx;
      for (int l = 0; l < i; l++) {
        double a = L[i * nu + l];
        const double *ml = M + l * nx;
        for (int j = 0; j < nx; j++) mi[j] -= a * ml[j];
      }
      double inv = 1.0 / L[i * nu + i];
      for (int j = 0; j < nx; j++) mi[j] *= inv;
    }
    if (k == 0) break;
    double *Pk = w->P + k * nx * nx;
    for (int i = 0; i < nx; i++)
      for (int j = 0; j < nx; j++) Pk[i * nx + j] = PB[i * nzx + j];
    /* P_k = G_xx - M'M: whole rows (twice the products of the lower triangle, but of a
     * constant length, which vectorises: restrict and omp simd, without which gcc unrolls
     * the row and leaves it scalar), then the lower triangle mirrored, so that P_k is
     * exactly symmetric */
    for (int l = 0; l < nu; l++) {
      const double *restrict ml = M + l * nx;
      for (int i = 0; i < nx; i++) {
        double a = ml[i];
        double *restrict pi = Pk + i * nx;
        PRAGMA_(omp simd)
        for (int j = 0; j < nx; j++) pi[j] -= a * ml[j];
      }
    }
    for (int i = 0; i < nx; i++)
      for (int j = 0; j < i; j++) Pk[j * nx + i] = Pk[i * nx + j];
  }
  return 0;
}

/* Solve the LQ problem with gradient qt and dynamics residual rp: dz, dpi. */
void riccati_solve(ws_t *w) {
  int N = w->N, nx = NX_(w), nu = NU_(w), nzx = nx + nu;
  double *h = w->tmp3;
  memcpy(w->p + N * nx, w->qt + w->zoff[N], sizeof(double) * nx);
  for (int k = N - 1; k >= 0; k--) {
    const double *P = w->P + (k + 1) * nx * nx;
    const double *c = w->rp + k * nx, *pn = w->p + (k + 1) * nx;
    symv(nx, P, c, h);
    for (int i = 0; i < nx; i++) h[i] += pn[i];
    /* [A B]' h */
    double *abh = w->tmp1;
    for (int j = 0; j < nzx; j++) abh[j] = 0.0;
    ab_mtv_add(w, k, h, abh);
    const double *q = w->qt + w->zoff[k];
    double *m = w->m + k * nu;
    for (int i = 0; i < nu; i++) m[i] = q[nx + i] + abh[nx + i];
    fwd_sub(nu, w->L + k * nu * nu, m);
    if (k == 0) break;
    double *pk = w->p + k * nx;
    for (int i = 0; i < nx; i++) pk[i] = q[i] + abh[i];
    const double *M = w->M + k * nu * nx;
    for (int i = 0; i < nu; i++)
      for (int j = 0; j < nx; j++) pk[j] -= M[i * nx + j] * m[i];
  }
  /* forward */
  double *dx = w->dz; /* stage 0's x */
  for (int i = 0; i < nx; i++) dx[i] = 0.0;
  for (int i = 0; i < nx; i++) w->dpi[i] = 0.0;
  for (int k = 0; k < N; k++) {
    double *dzk = w->dz + w->zoff[k], *du = dzk + nx;
    const double *M = w->M + k * nu * nx;
    mv(nu, nx, M, dzk, du);
    for (int i = 0; i < nu; i++) du[i] = -(du[i] + w->m[k * nu + i]);
    bwd_sub(nu, w->L + k * nu * nu, du);
    double *dxn = w->dz + w->zoff[k + 1];
    ab_mv(w, k, dzk, dxn);
    for (int i = 0; i < nx; i++) dxn[i] += w->rp[k * nx + i];
    double *dp = w->dpi + (k + 1) * nx;
    symv(nx, w->P + (k + 1) * nx * nx, dxn, dp);
    for (int i = 0; i < nx; i++) dp[i] += w->p[(k + 1) * nx + i];
  }
}

/* Residuals at the iterate; returns the inf-norms in res[0..3]. */
void residuals(ws_t *w) {
  int N = w->N, nx = NX_(w);
  double rd_n = 0, rp_n = 0, ri_n = 0, rc_n = 0;
  slot_values(w);
  for (int i = 0; i < w->ns; i++) {
    w->ri[i] = w->mask[i] * (w->ri[i] - w->t[i]);
    double a = fabs(w->ri[i]);
    if (a > ri_n) ri_n = a;
    double c = w->mask[i] * w->t[i] * w->lam[i];
    if (c > rc_n) rc_n = c;
  }
  for (int k = 0; k <= N; k++) {
    int nz = nz_of(w, k);
    double *rd = w->rd + w->zoff[k];
    const double *z = w->z + w->zoff[k];
    h_mv(w, k, z, rd);
    for (int i = 0; i < nz; i++) rd[i] += w->qt[w->zoff[k] + i]; /* qt holds g here */
    double *ml = w->tmp2;
    for (int i = 0; i < 2 * (nz + w->ng[k]); i++) ml[i] = -w->lam[w->soff[k] + i];
    slots_T_add(w, k, ml, rd);
    if (k < N) ab_mtv_add(w, k, w->pi + (k + 1) * nx, rd);
    if (k > 0)
      for (int i = 0; i < nx; i++) rd[i] -= w->pi[k * nx + i];
    for (int i = (k == 0 ? nx : 0); i < nz; i++) {
      double a = fabs(rd[i]);
      if (a > rd_n) rd_n = a;
    }
  }
  for (int k = 0; k < N; k++) {
    double *rp = w->rp + k * nx;
    ab_mv(w, k, w->z + w->zoff[k], rp);
    for (int i = 0; i < nx; i++) {
      rp[i] += w->b[k * nx + i] - w->z[w->zoff[k + 1] + i];
      double a = fabs(rp[i]);
      if (a > rp_n) rp_n = a;
    }
  }
  w->res[0] = rd_n; w->res[1] = rp_n; w->res[2] = ri_n; w->res[3] = rc_n;
}
