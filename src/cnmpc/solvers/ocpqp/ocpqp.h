/* cnmpc: the riccati QP solver's workspace and the parts its files share.
 *
 *   min  sum_k 1/2 z_k' H_k z_k + g_k' z_k,   z_k = (x_k, u_k), z_N = x_N
 *   s.t. x_{k+1} = A_k x_k + B_k u_k + b_k      (k = 0..N-1)
 *        x_0 = lbx = ubx                        (pinned)
 *        lb_k <= z_k <= ub_k,  lg_k <= C_k z_k <= ug_k
 *
 * One library (solvers/ocpqp/native.py builds these sources together):
 * - workspace.c: the workspace, made once (index maps from solvers/ocpqp/solver.py), the
 *   settings, and the data gathered into dense stage blocks each solve;
 * - kkt.c: the stage-wise linear algebra: products with the stage blocks, the slots' values,
 *   the Riccati factorisation and solve, the KKT residuals;
 * - active_set.c: the QP solved at a guessed active set (the last solutions');
 * - ipm.c: the interior point and the exported solve and feedback.
 * Multipliers follow CasADi's signs: H x + g + A' lam_a + lam_x = 0. */
#ifndef CNMPC_OCPQP_H
#define CNMPC_OCPQP_H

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

/* Shared between this library's files, not exported from it. */
#define INTERNAL __attribute__((visibility("hidden")))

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

static inline int nz_of(const ws_t *w, int k) { return NX_(w) + (k < w->N ? NU_(w) : 0); }

static inline int all_finite(const double *x, int n) {
  for (int i = 0; i < n; i++)
    if (!isfinite(x[i])) return 0;
  return 1;
}

/* y = M x, M (r x c) row-major */
static inline void mv(int r, int c, const double *M, const double *x, double *y) {
  for (int i = 0; i < r; i++) {
    double s = 0.0;
    const double *row = M + i * c;
    SIMD_SUM(s)
    for (int j = 0; j < c; j++) s += row[j] * x[j];
    y[i] = s;
  }
}

/* workspace.c */
INTERNAL int gather(ws_t *w, const double *h, const double *g, const double *a,
                    const double *lba, const double *uba, const double *lbx, const double *ubx);
INTERNAL void set_masks(ws_t *w);
/* kkt.c */
INTERNAL void ab_mtv_add(const ws_t *w, int k, const double *x, double *y);
INTERNAL void h_mv(const ws_t *w, int k, const double *z, double *y);
INTERNAL void slot_values(ws_t *w);
INTERNAL void slots_T_add(ws_t *w, int k, const double *y, double *out);
INTERNAL int factorise(ws_t *w);
INTERNAL void riccati_solve(ws_t *w);
INTERNAL void residuals(ws_t *w);
/* active_set.c */
INTERNAL int guessed_solution(ws_t *w, const double *g, const double *lbx);
INTERNAL void keep_active_set(ws_t *w, int solved);

#endif
