/* The riccati QP solver's guess (ocpqp.h): the QP solved with the last solutions' active
 * set as equalities, before the interior point (ipm.c) is tried. */
#include "ocpqp.h"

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
 *   and the line search stalled (docs/solvers-history.md). */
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
int guessed_solution(ws_t *w, const double *g, const double *lbx) {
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
void keep_active_set(ws_t *w, int solved) {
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
