/* cnmpc: the riccati QP solver's interior point and the library's exported solve (ocpqp.h
 * states the QP and lists the files).
 *
 * Each iteration is Mehrotra's predictor-corrector: one Riccati factorisation of the
 * barrier-augmented stage Hessians, two solves (kkt.c). Before it, the QP is solved with the
 * last solution's active set as equalities (active_set.c: one factorisation and a few solves
 * a set), and that solution kept when it satisfies the KKT conditions. */
#include "ocpqp.h"

#define PROJECT 1.0
#define T_VIOLATED 1.0

/* The iterate meets the acceptable tolerances (res[] of the current iterate) */
static int acceptable(const ws_t *w) {
  return w->res[0] <= w->acc_stat && w->res[1] <= w->tol_eq && w->res[2] <= w->tol_ineq &&
         w->res[3] <= w->acc_comp;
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
