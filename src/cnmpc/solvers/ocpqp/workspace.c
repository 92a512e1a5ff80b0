/* The riccati QP solver's workspace (ocpqp.h): made once for a QP's structure, its
 * settings, and the data of each solve gathered into its dense stage blocks. */
#include "ocpqp.h"

static int *icopy(const int *src, int n) {
  int *d = (int *)malloc(sizeof(int) * (n > 0 ? n : 1));
  if (n > 0) memcpy(d, src, sizeof(int) * n);
  return d;
}

static double *dalloc(int n) { return (double *)calloc(n > 0 ? n : 1, sizeof(double)); }

/* The entries of a map (index or -1) that have a source: *dst their positions, *from their
 * sources; returns how many. */
static int nonzeros_of(const int *src, int n, int **dst, int **from) {
  int m = 0;
  for (int i = 0; i < n; i++) m += src[i] >= 0;
  *dst = (int *)malloc(sizeof(int) * (m > 0 ? m : 1));
  *from = (int *)malloc(sizeof(int) * (m > 0 ? m : 1));
  for (int i = 0, e = 0; i < n; i++)
    if (src[i] >= 0) { (*dst)[e] = i; (*from)[e] = src[i]; e++; }
  return m;
}

void cnmpc_ocpqp_free(void *p) {
  ws_t *w = (ws_t *)p;
  if (!w) return;
  int *ip[] = {w->ng, w->hsrc, w->absrc, w->csrc, w->negi, w->gap_row, w->con_row,
               w->zoff, w->hoff, w->coff, w->soff, w->goff, w->colnz_start, w->colnz_row,
               w->colnz_pos, w->hrow_start, w->hrow_col, w->hrow_pos, w->clo, w->chi,
               w->hdst, w->hfrom, w->abdst, w->abfrom, w->cdst, w->cfrom};
  for (unsigned i = 0; i < sizeof(ip) / sizeof(ip[0]); i++) free(ip[i]);
  double *dp[] = {w->H, w->AB, w->b, w->C, w->lg, w->ug, w->lb, w->ub, w->z, w->pi, w->t,
                  w->lam, w->mask, w->P, w->L, w->M, w->p, w->m, w->dz, w->dpi,
                  w->dt, w->dlam, w->rd, w->rp, w->ri, w->qt, w->Cz, w->v, w->tmp1,
                  w->tmp2, w->tmp3, w->rc, w->act, w->last1, w->last2, w->lam1, w->lam2};
  for (unsigned i = 0; i < sizeof(dp) / sizeof(dp[0]); i++) free(dp[i]);
  free(w);
}

/* guessed_solution's penalty weight: its rounding (rho eps) stays a hundredth of tol_stat */
static double guess_rho(double tol_stat) {
  double rho = 1e13 * tol_stat;
  return rho > 1e8 ? 1e8 : (rho < 1e3 ? 1e3 : rho);
}

void *cnmpc_ocpqp_new(int N, int nx, int nu, const int *ng, int n_w, int n_a, const int *hsrc,
                      const int *absrc, const int *csrc, const int *negi, const int *gap_row,
                      const int *con_row) {
#ifdef CNMPC_NX
  if (nx != CNMPC_NX || nu != CNMPC_NU) return NULL; /* built for another stage shape */
#endif
  ws_t *w = (ws_t *)calloc(1, sizeof(ws_t));
  if (!w) return NULL;
  w->N = N; w->nx = nx; w->nu = nu; w->n_w = n_w; w->n_a = n_a;
  w->ng = icopy(ng, N + 1);
  w->ngmax = 0;
  int nh = 0, nc = 0, nzs = 0, ns = 0;
  w->zoff = (int *)malloc(sizeof(int) * (N + 2));
  w->hoff = (int *)malloc(sizeof(int) * (N + 2));
  w->coff = (int *)malloc(sizeof(int) * (N + 2));
  w->soff = (int *)malloc(sizeof(int) * (N + 2));
  w->goff = (int *)malloc(sizeof(int) * (N + 2));
  for (int k = 0; k <= N; k++) {
    int nz = nz_of(w, k);
    if (ng[k] > w->ngmax) w->ngmax = ng[k];
    w->zoff[k] = nzs; w->hoff[k] = nh; w->coff[k] = nc; w->soff[k] = ns;
    nzs += nz; nh += nz * nz; nc += ng[k] * nz; ns += 2 * (nz + ng[k]);
  }
  w->zoff[N + 1] = nzs; w->hoff[N + 1] = nh; w->coff[N + 1] = nc; w->soff[N + 1] = ns;
  w->ns = ns;
  int nzx = nx + nu, ngt = 0;
  for (int k = 0; k <= N; k++) { w->goff[k] = ngt; ngt += ng[k]; }
  w->goff[N + 1] = ngt;
  w->hsrc = icopy(hsrc, nh);
  {
    int hn = 0;
    for (int i = 0; i < nh; i++) hn += hsrc[i] >= 0;
    w->hrow_start = (int *)malloc(sizeof(int) * (nzs + N + 2));
    w->hrow_col = (int *)malloc(sizeof(int) * (hn > 0 ? hn : 1));
    w->hrow_pos = (int *)malloc(sizeof(int) * (hn > 0 ? hn : 1));
    int e = 0;
    for (int k = 0; k <= N; k++) {
      int nz = nz_of(w, k);
      for (int i = 0; i <= nz; i++) {
        w->hrow_start[w->zoff[k] + k + i] = e;
        if (i == nz) break;
        for (int j = 0; j < nz; j++)
          if (hsrc[w->hoff[k] + i * nz + j] >= 0) { w->hrow_col[e] = j; w->hrow_pos[e] = i * nz + j; e++; }
      }
    }
  }
  w->absrc = icopy(absrc, N * nx * nzx);
  w->csrc = icopy(csrc, nc);
  w->negi = icopy(negi, N * nx);
  /* The built-in problems' rows of C read x_k only (nx of nz columns): C' W C skips the rest */
  w->clo = (int *)malloc(sizeof(int) * (ngt > 0 ? ngt : 1));
  w->chi = (int *)malloc(sizeof(int) * (ngt > 0 ? ngt : 1));
  for (int k = 0, gi = 0; k <= N; k++) {
    int nz = nz_of(w, k);
    for (int j = 0; j < ng[k]; j++, gi++) {
      const int *row = csrc + w->coff[k] + j * nz;
      int lo = nz, hi = 0;
      for (int c = 0; c < nz; c++)
        if (row[c] >= 0) { if (c < lo) lo = c; hi = c + 1; }
      w->clo[gi] = lo < hi ? lo : 0; w->chi[gi] = hi;
    }
  }
  /* [A B]'s structure: the dynamics are mostly integrator chains, so the products with it
   * below skip its structural zeros (absrc < 0). */
  w->colnz_start = (int *)malloc(sizeof(int) * (N * (nzx + 1) + 1));
  int nnz = 0;
  for (int i = 0; i < N * nx * nzx; i++) nnz += absrc[i] >= 0;
  w->colnz_row = (int *)malloc(sizeof(int) * (nnz > 0 ? nnz : 1));
  w->colnz_pos = (int *)malloc(sizeof(int) * (nnz > 0 ? nnz : 1));
  int e = 0;
  for (int k = 0; k < N; k++)
    for (int j = 0; j <= nzx; j++) {
      w->colnz_start[k * (nzx + 1) + j] = e;
      if (j == nzx) break;
      for (int l = 0; l < nx; l++) {
        int pos = k * nx * nzx + l * nzx + j;
        if (absrc[pos] >= 0) { w->colnz_row[e] = l; w->colnz_pos[e] = pos; e++; }
      }
    }
  w->hn = nonzeros_of(hsrc, nh, &w->hdst, &w->hfrom);
  w->abn = nonzeros_of(absrc, N * nx * nzx, &w->abdst, &w->abfrom);
  w->cn = nonzeros_of(csrc, nc, &w->cdst, &w->cfrom);
  w->gap_row = icopy(gap_row, N);
  w->con_row = icopy(con_row, N + 1);
  w->iter_max = 50; w->tol_stat = 1e-5; w->tol_eq = 1e-8; w->tol_ineq = 1e-8;
  w->tol_comp = 1e-5; w->mu0 = 0.1; w->t0 = 0.1; /* OcpQpSettings' defaults */
  w->acc_stat = 1e-5; w->acc_comp = 1e-5;
  w->guess_active_set = 1; w->rho = guess_rho(w->tol_stat);
  w->H = dalloc(nh);
  w->AB = dalloc(N * nx * nzx); w->b = dalloc(N * nx);
  w->C = dalloc(nc); w->lg = dalloc(ngt); w->ug = dalloc(ngt);
  w->lb = dalloc(nzs); w->ub = dalloc(nzs);
  w->z = dalloc(nzs); w->dz = dalloc(nzs); w->rd = dalloc(nzs); w->qt = dalloc(nzs);
  w->pi = dalloc((N + 1) * nx); w->dpi = dalloc((N + 1) * nx); w->rp = dalloc(N * nx);
  w->t = dalloc(ns); w->lam = dalloc(ns); w->mask = dalloc(ns); w->dt = dalloc(ns);
  w->act = dalloc(ns); w->last1 = dalloc(ns); w->last2 = dalloc(ns);
  w->lam1 = dalloc(ns); w->lam2 = dalloc(ns); w->lam_guess = w->lam1;
  w->dlam = dalloc(ns); w->ri = dalloc(ns); w->v = dalloc(ns);
  w->rc = dalloc(ns);
  w->Cz = dalloc(ngt);
  w->P = dalloc((N + 1) * nx * nx); w->L = dalloc(N * nu * nu); w->M = dalloc(N * nu * nx);
  w->p = dalloc((N + 1) * nx); w->m = dalloc(N * nu);
  int big = nzx > w->ngmax ? nzx : w->ngmax;
  w->tmp1 = dalloc(big * big); w->tmp2 = dalloc(big * big); w->tmp3 = dalloc(big * big);
  return w;
}

void cnmpc_ocpqp_set(void *p, int iter_max, double tol_stat, double tol_eq, double tol_ineq,
                     double tol_comp, double mu0, double t0, double acc_stat, double acc_comp,
                     int guess_active_set) {
  ws_t *w = (ws_t *)p;
  w->guess_active_set = guess_active_set;
  w->iter_max = iter_max; w->tol_stat = tol_stat; w->tol_eq = tol_eq;
  w->tol_ineq = tol_ineq; w->tol_comp = tol_comp; w->mu0 = mu0; w->t0 = t0;
  w->acc_stat = acc_stat; w->acc_comp = acc_comp;
  w->rho = guess_rho(tol_stat);
}
int cnmpc_ocpqp_iterations(const void *p) { return ((const ws_t *)p)->iter; }

/* ||stationarity||, ||dynamics||, ||inequality||, max complementarity of the last solve */
void cnmpc_ocpqp_residuals(const void *p, double *out) {
  memcpy(out, ((const ws_t *)p)->res, sizeof(double) * 4);
}
static int no_nan(const double *x, int n) {
  for (int i = 0; i < n; i++)
    if (isnan(x[i])) return 0;
  return 1;
}

/* Gather the stage blocks; 4 if an input is NaN (or g infinite), 2 if the data break the
 * structure, 6 if a lower bound is above its upper, else 0. */
int gather(ws_t *w, const double *h, const double *g, const double *a, const double *lba,
           const double *uba, const double *lbx, const double *ubx) {
  int N = w->N, nx = NX_(w);
  if (!all_finite(g, w->n_w) || !no_nan(lbx, w->n_w) || !no_nan(ubx, w->n_w) ||
      !no_nan(lba, w->n_a) || !no_nan(uba, w->n_a))
    return 4;
  /* Only the entries with a source: the structural zeros were set once (calloc) and are
   * never written (mobile-trajectory-constrained at Np = 40: 17 % of the entries have one). */
  double bad = 0.0; /* x - x is 0, or NaN for an infinite or NaN x */
  for (int e = 0; e < w->hn; e++) { double x = h[w->hfrom[e]]; w->H[w->hdst[e]] = x; bad += x - x; }
  for (int e = 0; e < w->abn; e++) { double x = a[w->abfrom[e]]; w->AB[w->abdst[e]] = x; bad += x - x; }
  for (int e = 0; e < w->cn; e++) { double x = a[w->cfrom[e]]; w->C[w->cdst[e]] = x; bad += x - x; }
  if (bad != 0.0) return 4; /* NaN != 0 */
  for (int i = 0; i < N * nx; i++)
    if (a[w->negi[i]] != -1.0) return 2;
  for (int k = 0; k < N; k++)
    for (int i = 0; i < nx; i++) {
      int r = w->gap_row[k] + i;
      if (lba[r] != uba[r]) return 2;
      w->b[k * nx + i] = -lba[r];
    }
  int gi = 0;
  for (int k = 0; k <= N; k++)
    for (int j = 0; j < w->ng[k]; j++, gi++) {
      w->lg[gi] = lba[w->con_row[k] + j];
      w->ug[gi] = uba[w->con_row[k] + j];
    }
  int nzs = w->zoff[N + 1];
  memcpy(w->lb, lbx, sizeof(double) * nzs);
  memcpy(w->ub, ubx, sizeof(double) * nzs);
  for (int i = 0; i < nx; i++)
    if (lbx[i] != ubx[i]) return 2;
  for (int i = 0; i < nzs; i++)
    if (lbx[i] > ubx[i]) return 6;
  for (int i = 0; i < gi; i++)
    if (w->lg[i] > w->ug[i]) return 6;
  return 0;
}

/* Which slots bound anything: 0 for an infinite bound and for x_0's pinned box. */
void set_masks(ws_t *w) {
  int N = w->N, nx = NX_(w);
  int gi = 0;
  for (int k = 0; k <= N; k++) {
    int nz = nz_of(w, k), ng = w->ng[k];
    double *mk = w->mask + w->soff[k];
    const double *lb = w->lb + w->zoff[k], *ub = w->ub + w->zoff[k];
    for (int i = 0; i < nz; i++) {
      int pinned = (k == 0 && i < nx);
      mk[i] = (!pinned && fabs(lb[i]) < BIG) ? 1.0 : 0.0;
      mk[nz + i] = (!pinned && fabs(ub[i]) < BIG) ? 1.0 : 0.0;
    }
    for (int j = 0; j < ng; j++) {
      mk[2 * nz + j] = fabs(w->lg[gi + j]) < BIG ? 1.0 : 0.0;
      mk[2 * nz + ng + j] = fabs(w->ug[gi + j]) < BIG ? 1.0 : 0.0;
    }
    gi += ng;
  }
}
