/* cnmpc: a primal-dual interior-point solver for the stage-ordered OCP QP of the RTI.
 *
 *   min  sum_k 1/2 z_k' H_k z_k + g_k' z_k,   z_k = (x_k, u_k), z_N = x_N
 *   s.t. x_{k+1} = A_k x_k + B_k u_k + b_k      (k = 0..N-1)
 *        x_0 = lbx = ubx                        (pinned)
 *        lb_k <= z_k <= ub_k,  lg_k <= C_k z_k <= ug_k
 *
 * The data arrive as CasADi's conic() nonzeros (h, g, a, lba, uba, lbx, ubx) and are gathered
 * into dense stage blocks through index maps made once in Python (solvers/ocpqp/solver.py). Each
 * iteration is Mehrotra's predictor-corrector: one Riccati factorisation of the barrier-
 * augmented stage Hessians, two solves. Before it, the QP is solved with the last solution's
 * active set as equalities (guessed_solution: one factorisation and a few solves a set), and
 * that solution kept when it satisfies the KKT conditions. Dense row-major loops of these
 * small sizes (nx, nu up to ~20) are vectorised by the compiler (-O3 -march=native); the
 * workspace is allocated once. Multipliers follow CasADi's signs: H x + g + A' lam_a + lam_x = 0.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Built for one stage shape (-DCNMPC_NX=.. -DCNMPC_NU=.., what native.py does), the loops
 * over nx and nu have constant trip counts, which gcc unrolls and vectorises: 27 % fewer
 * instructions per solve on fixed-pose-obstacles (nx 15, nu 8; callgrind). Without them the
 * sizes are read at run time. */
#ifdef CNMPC_NX
#define NX_(w) (CNMPC_NX)
#define NU_(w) (CNMPC_NU)
#else
#define NX_(w) ((w)->nx)
#define NU_(w) ((w)->nu)
#endif
/* Sums of products vectorise only if their order may change: gcc keeps the written order
 * of floating-point additions unless told otherwise (-fopenmp-simd, what native.py passes,
 * honours this pragma and nothing else of OpenMP). */
#define PRAGMA_(x) _Pragma(#x)
#define SIMD_SUM(var) PRAGMA_(omp simd reduction(+ : var))
#define BIG 1e15 /* |bound| >= BIG: no bound */
#define PROJECT 1.0
#define T_VIOLATED 1.0

typedef struct {
  int N, nx, nu, ngmax, n_w, n_a;
  int *ng;          /* (N+1) */
  int *hsrc;        /* sum nz_k^2: index into h or -1 */
  int *absrc;       /* N * nx * (nx+nu): [A B] row-major, index into a or -1 */
  int *csrc;        /* sum ng_k * nz_k: index into a or -1 */
  /* the same maps without their -1s (the structural zeros, 0 from the start): positions in
   * H / AB / C and their sources, hn / abn / cn of them */
  int *hdst, *hfrom, *abdst, *abfrom, *cdst, *cfrom;
  int hn, abn, cn;
  int *negi;        /* N * nx: index into a of the -1 on x_{k+1} */
  int *gap_row;     /* N: first row of gap_k */
  int *con_row;     /* N+1: first row of lincon_k */
  /* settings */
  int iter_max;
  double tol_stat, tol_eq, tol_ineq, tol_comp, mu0, t0;
  double acc_stat, acc_comp; /* acceptable: what a stalled solve may stop at */
  int guess_active_set; /* try guessed_solution first, with the last solution's active set */
  double rho;           /* its penalty weight: guess_rho(tol_stat) */
  /* stage data (dense) */
  double *H, *AB, *b, *C, *lg, *ug, *lb, *ub;
  /* iterates */
  double *z, *pi, *t, *lam, *mask;
  double *act; /* the active set being tried (1 where a slot is an equality) */
  /* the active sets of the last two solutions (kept: how many of them a solve found, 0 to
   * 2); alternations: solutions in a row whose set was the one before last's and not the
   * last's (see guessed_solution) */
  double *last1, *last2;
  int kept, alternations;
  /* those solutions' multipliers (lam1 the last's), and the ones equality_lq starts its
   * estimates from: of the set guessed first, or of the other once guessed_solution turns
   * to it */
  double *lam1, *lam2;
  const double *lam_guess;
  /* work */
  double *P, *L, *M, *p, *m, *dz, *dpi, *dt, *dlam, *rd, *rp, *ri, *qt, *Cz, *v;
  double *tmp1, *tmp2, *tmp3;
  double *rc; /* complementarity right-hand side */
  int *zoff, *hoff, *coff, *soff, *goff; /* offsets of stage k in z, H, C, slots, rows */
  int ns; /* total slots */
  /* nonzeros of [A B] by column, per stage: for column j of stage k, entries
   * colnz_start[k*(nzx+1)+j] .. colnz_start[k*(nzx+1)+j+1] of colnz_row (row l) and
   * colnz_pos (position in AB) */
  int *colnz_start, *colnz_row, *colnz_pos;
  /* the columns of each row of C (over all stages) that hold its nonzeros, [clo, chi) */
  int *clo, *chi;
  /* H's nonzeros by row: stage k's row i is hrow_start[zoff[k] + k + i] .. +1 */
  int *hrow_start, *hrow_col, *hrow_pos;
  /* last solve */
  int iter;
  double res[4];
} ws_t;

static int nz_of(const ws_t *w, int k) { return NX_(w) + (k < w->N ? NU_(w) : 0); }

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

/* The iterate meets the acceptable tolerances (res[] of the current iterate) */
static int acceptable(const ws_t *w) {
  return w->res[0] <= w->acc_stat && w->res[1] <= w->tol_eq && w->res[2] <= w->tol_ineq &&
         w->res[3] <= w->acc_comp;
}

int cnmpc_ocpqp_iterations(const void *p) { return ((const ws_t *)p)->iter; }

/* ||stationarity||, ||dynamics||, ||inequality||, max complementarity of the last solve */
void cnmpc_ocpqp_residuals(const void *p, double *out) {
  memcpy(out, ((const ws_t *)p)->res, sizeof(double) * 4);
}

static int all_finite(const double *x, int n) {
  for (int i = 0; i < n; i++)
    if (!isfinite(x[i])) return 0;
  return 1;
}
static int no_nan(const double *x, int n) {
  for (int i = 0; i < n; i++)
    if (isnan(x[i])) return 0;
  return 1;
}

/* Gather the stage blocks; 4 if an input is NaN (or g infinite), 2 if the data break the
 * structure, 6 if a lower bound is above its upper, else 0. */
static int gather(ws_t *w, const double *h, const double *g, const double *a, const double *lba,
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

/* y = M x, M (r x c) row-major */
static void mv(int r, int c, const double *M, const double *x, double *y) {
  for (int i = 0; i < r; i++) {
    double s = 0.0;
    const double *row = M + i * c;
    SIMD_SUM(s)
    for (int j = 0; j < c; j++) s += row[j] * x[j];
    y[i] = s;
  }
}
/* y = P x for a symmetric P (n x n, row-major), as the sum of x_i times row i of P: whole
 * rows, which vectorise, where mv's short dot products end in horizontal sums. With the
 * vectorised P_k update in factorise: 11-13 % less time per QP on the captured closed loops of
 * fixed-pose, fixed-pose-obstacles and panda-self-collision, 3 % on
 * mobile-trajectory-constrained (docs/solvers.md, session 19). */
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
static void ab_mtv_add(const ws_t *w, int k, const double *x, double *y) {
  int nzx = NX_(w) + NU_(w);
  const int *cs = w->colnz_start + k * (nzx + 1);
  for (int j = 0; j < nzx; j++) {
    double s = 0.0;
    for (int e = cs[j]; e < cs[j + 1]; e++) s += w->AB[w->colnz_pos[e]] * x[w->colnz_row[e]];
    y[j] += s;
  }
}
/* y = H_k z, from H's nonzeros by row */
static void h_mv(const ws_t *w, int k, const double *z, double *y) {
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
static void slot_values(ws_t *w) {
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
static void slots_T_add(ws_t *w, int k, const double *y, double *out) {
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
static int factorise(ws_t *w) {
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
static void riccati_solve(ws_t *w) {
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
static void residuals(ws_t *w) {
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

/* qt = rd + G' ((rc + lam ri) / t), with rc given in v; leaves g in qt for residuals() */
static void reduced_gradient(ws_t *w, const double *rc, double *qt_out) {
  int N = w->N;
  for (int i = 0; i < w->ns; i++)
    w->v[i] = w->mask[i] * (rc[i] + w->lam[i] * w->ri[i]) / w->t[i];
  for (int k = 0; k <= N; k++) {
    int nz = nz_of(w, k);
    double *q = qt_out + w->zoff[k];
    memcpy(q, w->rd + w->zoff[k], sizeof(double) * nz);
    slots_T_add(w, k, w->v + w->soff[k], q);
  }
}

/* dt = G dz + ri, dlam = -(rc + lam dt) / t; the largest step in (0, 1] keeping t, lam >= 0 */
static double directions(ws_t *w, const double *rc) {
  int N = w->N;
  double alpha = 1.0;
  for (int k = 0; k <= N; k++) {
    int nz = nz_of(w, k), ng = w->ng[k];
    const double *dz = w->dz + w->zoff[k];
    double *dt = w->dt + w->soff[k], *Cdz = w->tmp1;
    mv(ng, nz, w->C + w->coff[k], dz, Cdz);
    for (int i = 0; i < nz; i++) { dt[i] = dz[i]; dt[nz + i] = -dz[i]; }
    for (int j = 0; j < ng; j++) { dt[2 * nz + j] = Cdz[j]; dt[2 * nz + ng + j] = -Cdz[j]; }
  }
  /* Branch-free, so that both loops vectorise: a masked slot has t = 1, lam = rc = 0, so
   * its dt and dlam come out 0 and its ratios 1. */
  const double *mask = w->mask, *ri = w->ri, *t = w->t, *lam = w->lam;
  double *dt = w->dt, *dlam = w->dlam;
  for (int i = 0; i < w->ns; i++) {
    dt[i] = mask[i] != 0.0 ? dt[i] + ri[i] : 0.0;
    dlam[i] = mask[i] != 0.0 ? -(rc[i] + lam[i] * dt[i]) / t[i] : 0.0;
  }
  PRAGMA_(omp simd reduction(min : alpha))
  for (int i = 0; i < w->ns; i++) {
    double a_t = dt[i] < 0 ? -t[i] / dt[i] : 1.0;
    double a_l = dlam[i] < 0 ? -lam[i] / dlam[i] : 1.0;
    double a = a_t < a_l ? a_t : a_l;
    alpha = a < alpha ? a : alpha;
  }
  return alpha;
}

/* Which slots bound anything: 0 for an infinite bound and for x_0's pinned box. */
static void set_masks(ws_t *w) {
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

/* The interior point's start: z = 0 (the linearisation point, near the solution in closed
 * loop), but a variable outside its box moved in by up to PROJECT (a start on the boundary
 * there made random QPs take 3-4x the iterations); x_0 = its pinned value, pi = 0; slacks and
 * multipliers as below. */
static void ipm_start(ws_t *w, const double *g, const double *lbx) {
  int N = w->N, nx = NX_(w), ns = w->ns, nzs = w->zoff[N + 1];
  memset(w->z, 0, sizeof(double) * nzs);
  for (int i = nx; i < nzs; i++) {
    double lo = w->lb[i], hi = w->ub[i];
    int has_lo = fabs(lo) < BIG, has_hi = fabs(hi) < BIG;
    double gap = has_lo && has_hi ? 0.5 * (hi - lo) : INFINITY;
    double d = gap < PROJECT ? gap : PROJECT;
    if (has_lo && w->z[i] < lo) w->z[i] = lo + d;
    if (has_hi && w->z[i] > hi) w->z[i] = hi - d;
  }
  memcpy(w->z, lbx, sizeof(double) * nx);
  memset(w->pi, 0, sizeof(double) * (N + 1) * nx);
  slot_values(w);
  /* Initial t*lam on the gradient's scale: the slacks' exact penalties (1e4) make the
   * multipliers of active rows that large, and a start far below takes ~3x the iterations. */
  double gn = 1e-6;
  for (int i = 0; i < nzs; i++)
    if (fabs(g[i]) > gn) gn = fabs(g[i]);
  double mu0 = w->mu0 * gn;
  for (int i = 0; i < ns; i++) {
    double s = w->ri[i];
    double tt = s > w->t0 ? s : w->t0;
    if (s < 0) tt = -s > T_VIOLATED ? -s : T_VIOLATED; /* a row violated at the start */
    w->t[i] = w->mask[i] * tt + (1.0 - w->mask[i]);
    w->lam[i] = w->mask[i] * mu0 / w->t[i];
  }
}

/* Mehrotra's predictor-corrector from ipm_start's point; the status (see cnmpc_ocpqp_solve). */
static int ipm_iterate(ws_t *w, const double *g) {
  int N = w->N, nx = NX_(w), ns = w->ns, nzs = w->zoff[N + 1];
  double *rcv = w->rc;
  int status = 1;
  double n_act = 0.0;
  for (int i = 0; i < ns; i++) n_act += w->mask[i];
  for (int it = 0; it <= w->iter_max; it++) {
    memcpy(w->qt, g, sizeof(double) * nzs); /* residuals() reads g from qt */
    residuals(w);
    double mu = 0.0;
    SIMD_SUM(mu)
    for (int i = 0; i < ns; i++) mu += w->mask[i] * w->t[i] * w->lam[i];
    mu = n_act > 0 ? mu / n_act : 0.0;
    if (!(isfinite(w->res[0]) && isfinite(w->res[1]) && isfinite(w->res[2]) && isfinite(mu))) {
      status = 5;
      break;
    }
    if (w->res[0] <= w->tol_stat && w->res[1] <= w->tol_eq && w->res[2] <= w->tol_ineq &&
        w->res[3] <= w->tol_comp) {
      status = 0;
      break;
    }
    if (it == w->iter_max) { status = acceptable(w) ? 7 : 1; break; }
    w->iter = it + 1;
    /* Near the solution, barrier weights of 1e12 and more make the classical Riccati's
     * P = G_xx - M'M lose positive definiteness: an acceptable iterate is kept */
    if (factorise(w)) { status = acceptable(w) ? 7 : 3; break; }
    /* predictor */
    for (int i = 0; i < ns; i++) rcv[i] = w->mask[i] * w->t[i] * w->lam[i];
    reduced_gradient(w, rcv, w->qt);
    riccati_solve(w);
    double alpha = directions(w, rcv);
    double mu_aff = 0.0;
    for (int i = 0; i < ns; i++)
      mu_aff += w->mask[i] * (w->t[i] + alpha * w->dt[i]) * (w->lam[i] + alpha * w->dlam[i]);
    mu_aff = n_act > 0 ? mu_aff / n_act : 0.0;
    double sigma = mu > 0 ? mu_aff / mu : 0.0;
    sigma = sigma * sigma * sigma;
    if (sigma > 1.0) sigma = 1.0;
    /* corrector */
    for (int i = 0; i < ns; i++)
      rcv[i] = w->mask[i] * (w->t[i] * w->lam[i] + w->dt[i] * w->dlam[i] - sigma * mu);
    reduced_gradient(w, rcv, w->qt);
    riccati_solve(w);
    alpha = directions(w, rcv);
    alpha = alpha < 1.0 ? 0.995 * alpha : 1.0;
    for (int i = 0; i < nzs; i++) w->z[i] += alpha * w->dz[i];
    for (int i = nx; i < (N + 1) * nx; i++) w->pi[i] += alpha * w->dpi[i];
    for (int i = 0; i < ns; i++) {
      if (w->mask[i] == 0.0) continue;
      w->t[i] += alpha * w->dt[i];
      w->lam[i] += alpha * w->dlam[i];
      if (w->t[i] < 1e-300) w->t[i] = 1e-300;
      if (w->lam[i] < 1e-300) w->lam[i] = 1e-300;
    }
  }
  return status;
}

/* The QP with the inequalities flagged in act as equalities and the others dropped (an
 * equality-constrained LQ problem), from a start at z = 0: 1 if solved (z, pi; lam holds the
 * equalities' multipliers, ri every slot's value, res[] the residuals with t = 0), 0 if not
 * (the factorisation failed, or the equalities' residual is still above tol_ineq after
 * GUESS_PASSES solves, or shrinks less than tenfold in one: then they contradict each other).
 * The equalities enter by an augmented Lagrangian: rho times their squares in the Hessian
 * (the interior point's own barrier weights near its solution are that large), and the
 * multipliers' estimates updated after each solve, which shrinks the equalities' residual
 * by about the ratio of the Hessian's scale to rho each time. The update lam -= rho * value
 * carries value's rounding (eps times the bound) times rho into the stationarity, hence
 * rho = 1e13 tol_stat, at most 1e8 (guess_rho). With nothing flagged it is one solve.
 * The estimates start from the multipliers of the solution whose set is tried (lam_guess,
 * 0 off it): in closed loop they are near this QP's, so fewer solves meet the equalities
 * (fixed-pose-obstacles' settled QPs: a fifth less time). Solved means (GUESS_FIRST_PASS):
 * - after the first solve, every equality within a thousandth of tol_ineq: on random QPs
 *   first solves ending just inside tol_ineq were up to 1.8e-8 from qpOASES's solution;
 * - after the others, every equality within tol_ineq and the bounds' within a thousandth of
 *   it. The backend clips the step onto the variable bounds, so a variable left outside its
 *   bound by e breaks its dynamics row by e once clipped; in a full SQP, 8.6e-10 of that,
 *   times that row's multiplier (3.4e3) in the merit, outweighed the cost the step saved,
 *   and the line search stalled (docs/solvers.md). */
#define GUESS_PASSES 4
#define GUESS_FIRST_PASS 1e-3
static int equality_lq(ws_t *w, const double *g, const double *lbx) {
  int N = w->N, nx = NX_(w), ns = w->ns, nzs = w->zoff[N + 1];
  const double *act = w->act;
  memset(w->z, 0, sizeof(double) * nzs);
  memcpy(w->z, lbx, sizeof(double) * nx);
  memset(w->pi, 0, sizeof(double) * (N + 1) * nx);
  for (int i = 0; i < ns; i++) { w->t[i] = 1.0; w->lam[i] = act[i] * w->rho; }
  if (factorise(w)) return 0;
  /* From here lam holds the multipliers' estimates and t = 0, so that residuals() gives the
   * Lagrangian's gradient in rd and the slots' values in ri. */
  for (int i = 0; i < ns; i++) { w->t[i] = 0.0; w->lam[i] = act[i] * w->lam_guess[i]; }
  memcpy(w->qt, g, sizeof(double) * nzs);
  residuals(w);
  double last = INFINITY;
  for (int pass = 0; pass < GUESS_PASSES; pass++) {
    for (int i = 0; i < ns; i++) w->v[i] = act[i] * w->rho * w->ri[i];
    for (int k = 0; k <= N; k++) {
      int nz = nz_of(w, k);
      double *q = w->qt + w->zoff[k];
      memcpy(q, w->rd + w->zoff[k], sizeof(double) * nz);
      slots_T_add(w, k, w->v + w->soff[k], q);
    }
    riccati_solve(w);
    for (int i = 0; i < nzs; i++) w->z[i] += w->dz[i];
    for (int i = nx; i < (N + 1) * nx; i++) w->pi[i] += w->dpi[i];
    if (!all_finite(w->z, nzs) || !all_finite(w->pi, (N + 1) * nx)) return 0;
    slot_values(w);
    double viol = 0.0, viol_box = 0.0;
    for (int k = 0; k <= N; k++) {
      int s0 = w->soff[k], s1 = w->soff[k + 1], box_end = s0 + 2 * nz_of(w, k);
      for (int i = s0; i < s1; i++) {
        w->lam[i] -= act[i] * w->rho * w->ri[i];
        double a = act[i] * fabs(w->ri[i]);
        if (a > viol) viol = a;
        if (i < box_end && a > viol_box) viol_box = a;
      }
    }
    memcpy(w->qt, g, sizeof(double) * nzs);
    residuals(w);
    double tight = GUESS_FIRST_PASS * w->tol_ineq;
    if ((pass == 0 ? viol <= tight : viol <= w->tol_ineq && viol_box <= tight) &&
        w->res[1] <= w->tol_eq)
      return 1;
    if (viol > 0.1 * last) return 0;
    last = viol;
  }
  return 0;
}

/* The QP's solution by its active set, guessed: first the last solution's (in closed loop
 * three QPs in four keep it), then, a primal-dual active-set step at a time, with the
 * equalities of negative multiplier dropped and the violated inequalities added, up to
 * GUESS_TRIES sets; an exchange of more than GUESS_CHANGES inequalities ends it (far from
 * the solution, as in the first steps of a loop, such exchanges make contradicting sets
 * and their factorisations are wasted; near it, exchanges of a few go back and forth a few
 * times before they settle). A set whose LQ solution satisfies the dropped inequalities (to
 * tol_ineq), with multipliers of the right signs and every residual within its tolerance,
 * gives the QP's solution (convex: its KKT conditions hold) at one factorisation and a few
 * solves a set, against the interior point's factorisation and two solves per iteration
 * (4-12). 1 if so
 * (z, pi, t, lam and res[] hold it; iter counts the sets tried); 0 if not, with act as last
 * tried.
 * A loop can settle into solutions whose active sets alternate: on fixed-pose-obstacles the
 * held arm's plan takes one set and the next step's (shifted) plan another, a joint's bound
 * at two or three stages going in and out, step after step. The first guess is then always
 * wrong and the exchanges take one or two more sets. So the set before last is kept too.
 * It is the first guess once two solutions in a row have alternated. Otherwise it is the
 * second guess, tried after the first if that one's exchange would change at least half of
 * the slots on which the two differ (it points that way: a set far off the first, or a step
 * elsewhere, goes on by exchanges). */
#define GUESS_TRIES 10
#define GUESS_CHANGES 16
static int guessed_solution(ws_t *w, const double *g, const double *lbx) {
  int ns = w->ns;
  double *act = w->act;
  int cycling = w->alternations >= 2;
  const double *first = cycling ? w->last2 : w->last1;
  const double *other = cycling ? w->last1 : w->last2;
  memcpy(act, first, sizeof(double) * ns);
  w->lam_guess = cycling ? w->lam2 : w->lam1;
  int alternative = w->kept == 2 && memcmp(first, other, sizeof(double) * ns) != 0;
  for (int tries = 0; tries < GUESS_TRIES; tries++) {
    w->iter = tries + 1;
    if (!equality_lq(w, g, lbx)) return 0;
    if (alternative) { /* once, after the first set: the other if the exchange points to it */
      alternative = 0;
      int differ = 0, towards = 0;
      for (int i = 0; i < ns; i++) {
        if (w->mask[i] == 0.0 || other[i] == act[i]) continue;
        differ++;
        towards += act[i] != 0.0 ? w->lam[i] < 0.0 : w->ri[i] < -w->tol_ineq;
      }
      if (towards > 0 && 2 * towards >= differ) {
        memcpy(act, other, sizeof(double) * ns);
        w->lam_guess = cycling ? w->lam1 : w->lam2;
        continue;
      }
    }
    int changed = 0;
    for (int i = 0; i < ns; i++) {
      if (w->mask[i] == 0.0) continue;
      /* an inequality broken by no more than tol_ineq stays dropped: rounding, not a reason
       * to flag it (an exchange of such could cycle) */
      int now = act[i] != 0.0 ? w->lam[i] >= 0.0 : w->ri[i] < -w->tol_ineq;
      if (now != (act[i] != 0.0)) { act[i] = now; changed++; }
    }
    if (changed > GUESS_CHANGES) return 0;
    if (changed) continue;
    /* The interior point's form: t the slack, lam >= 0 (0 on the dropped ones already).
     * Stationarity and dynamics are equality_lq's residuals; those of the inequalities and
     * the complementarity follow from t. */
    double ri_n = 0.0, rc_n = 0.0;
    for (int i = 0; i < ns; i++) {
      double r = w->ri[i];
      w->t[i] = w->mask[i] == 0.0 ? 1.0 : (r > 0.0 ? r : 0.0);
      double broken = w->mask[i] * (r < 0.0 ? -r : 0.0), c = w->mask[i] * w->t[i] * w->lam[i];
      if (broken > ri_n) ri_n = broken;
      if (c > rc_n) rc_n = c;
    }
    w->res[2] = ri_n; w->res[3] = rc_n;
    return w->res[0] <= w->tol_stat && w->res[1] <= w->tol_eq && w->res[2] <= w->tol_ineq &&
           w->res[3] <= w->tol_comp;
  }
  return 0;
}

/* The active set of the solution (lam > t marks an active inequality), the next QP's
 * guess with the one before (see guessed_solution); none after a failed solve. */
static void keep_active_set(ws_t *w, int solved) {
  size_t size = sizeof(double) * w->ns;
  double *now = w->act; /* the set tried last is spent: reused for the solution's */
  double *lam_now = w->lam2; /* and the multipliers go with their set (0 off it) */
  for (int i = 0; i < w->ns; i++) {
    int on = solved && w->mask[i] != 0.0 && w->lam[i] > w->t[i];
    now[i] = on ? 1.0 : 0.0;
    lam_now[i] = on ? w->lam[i] : 0.0;
  }
  int alternated = w->kept == 2 && memcmp(now, w->last2, size) == 0 &&
                   memcmp(now, w->last1, size) != 0;
  w->alternations = solved && alternated ? w->alternations + 1 : 0;
  w->kept = !solved ? 0 : (w->kept < 2 ? w->kept + 1 : 2);
  w->lam2 = w->lam1;
  w->lam1 = lam_now;
  double *spare = w->last2;
  w->last2 = w->last1;
  w->last1 = now;
  w->act = spare;
}

/* Returns 0 solved, 1 iteration limit, 2 structure/data error, 3 not positive definite,
 * 4 an input not finite, 5 an iterate not finite (diverged), 6 crossed bounds, 7 stopped
 * (iteration limit or not positive definite) at an iterate within the acceptable tolerances. */
int cnmpc_ocpqp_solve(void *p, const double *h, const double *g, const double *a,
                      const double *lba, const double *uba, const double *lbx, const double *ubx,
                      double *x, double *lam_x, double *lam_a) {
  ws_t *w = (ws_t *)p;
  int N = w->N, nx = NX_(w), nzx = nx + NU_(w), nzs = w->zoff[N + 1];
  w->iter = 0;
  int bad = gather(w, h, g, a, lba, uba, lbx, ubx);
  if (bad) return bad;
  set_masks(w);
  int status;
  if (w->guess_active_set && guessed_solution(w, g, lbx)) {
    status = 0; /* iter: the active sets tried */
  } else {
    w->iter = 0;
    ipm_start(w, g, lbx);
    status = ipm_iterate(w, g);
  }
  keep_active_set(w, status == 0 || status == 7);
  /* outputs */
  memcpy(x, w->z, sizeof(double) * nzs);
  for (int k = 0; k <= N; k++) {
    int nz = nz_of(w, k), ng = w->ng[k];
    const double *lk = w->lam + w->soff[k], *mk = w->mask + w->soff[k];
    double *lx = lam_x + w->zoff[k];
    for (int i = 0; i < nz; i++) lx[i] = mk[nz + i] * lk[nz + i] - mk[i] * lk[i];
    for (int j = 0; j < ng; j++)
      lam_a[w->con_row[k] + j] = mk[2 * nz + ng + j] * lk[2 * nz + ng + j] - mk[2 * nz + j] * lk[2 * nz + j];
  }
  for (int k = 0; k < N; k++)
    for (int i = 0; i < nx; i++) lam_a[w->gap_row[k] + i] = w->pi[(k + 1) * nx + i];
  /* x_0's bound multipliers close the stationarity: H z + g + A' lam_a + lam_x = 0 */
  {
    double *r = w->tmp2;
    h_mv(w, 0, w->z, r);
    for (int i = 0; i < nzx; i++) r[i] += g[i];
    double *ml = w->tmp3;
    int n0 = 2 * (nzx + w->ng[0]);
    for (int i = 0; i < n0; i++) ml[i] = -w->mask[i] * w->lam[i];
    slots_T_add(w, 0, ml, r);
    if (N > 0) ab_mtv_add(w, 0, w->pi + nx, r);
    for (int i = 0; i < nx; i++) lam_x[i] = -r[i];
  }
  return status;
}

/* A real-time iteration's feedback in one call: the QP at the linearisation point w (n_w)
 * for the variable bounds lbw - w <= dz <= ubw - w (written into lbx, ubx, where another
 * solver can read them), solved, and the step w_next = min(max(w + dz, lbw), ubw), put on
 * the bounds exactly as the backend's NumPy clip puts it (the same bits). *finite: w_next
 * was computed (solved, status 0 or 7) and dz is finite. Returns cnmpc_ocpqp_solve's
 * status. */
int cnmpc_ocpqp_feedback(void *p, const double *h, const double *g, const double *a,
                         const double *lba, const double *uba, double *lbx, double *ubx,
                         const double *w_lin, const double *lbw, const double *ubw, double *x,
                         double *lam_x, double *lam_a, double *w_next, int *finite) {
  int n = ((ws_t *)p)->n_w;
  for (int i = 0; i < n; i++) { lbx[i] = lbw[i] - w_lin[i]; ubx[i] = ubw[i] - w_lin[i]; }
  int status = cnmpc_ocpqp_solve(p, h, g, a, lba, uba, lbx, ubx, x, lam_x, lam_a);
  *finite = (status == 0 || status == 7) && all_finite(x, n);
  if (*finite)
    for (int i = 0; i < n; i++) {
      double v = w_lin[i] + x[i];
      v = v > lbw[i] ? v : lbw[i]; /* np.maximum then np.minimum, on finite numbers */
      w_next[i] = v < ubw[i] ? v : ubw[i];
    }
  return status;
}

/* cnmpc_ocpqp_feedback's arguments as one struct (native.py's FeedbackCall declares the same
 * fields), fixed while the arrays are bound: ctypes converts each argument of a call (twenty
 * cost 2.2 us), one pointer 0.5 us. */
typedef struct {
  void *p;
  const double *h, *g, *a, *lba, *uba;
  double *lbx, *ubx;
  const double *w_lin, *lbw, *ubw;
  double *x, *lam_x, *lam_a, *w_next;
  int *finite;
} feedback_call_t;
int cnmpc_ocpqp_feedback_call(const feedback_call_t *c) {
  return cnmpc_ocpqp_feedback(c->p, c->h, c->g, c->a, c->lba, c->uba, c->lbx, c->ubx, c->w_lin,
                              c->lbw, c->ubw, c->x, c->lam_x, c->lam_a, c->w_next, c->finite);
}
