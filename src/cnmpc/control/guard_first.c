/* The clearance guard's usual step in one call (control/guard_first.py): the unscaled
 * command's motion (kernels.c, cnmpc_ramp_brake_call), the test points' kinematics at now,
 * where the robot was expected and the motion's instants (generated CasADi code), and the
 * check that every pair is clear now and along it (point_distances.c,
 * cnmpc_guard_first_moving: obstacle points static or moving).
 * With extra pairs (the robot's sphere pairs, its spheres against the scene's primitives)
 * their generated clearances are evaluated at the same configurations and checked too. The
 * pieces come in as function pointers to the libraries that own them; this file only chains
 * them, so each keeps its own tests and its own bits. */
#include <stddef.h>

typedef int (*casadi_fun_t)(const double **arg, double **res, long long *iw, double *w, int mem);
typedef int (*ramp_fun_t)(const void *call);
typedef int (*first_fun_t)(int c, int nr, int m, int k, const double *P, const double *d_min,
                           const double *O, const double *V, const double *tau, const double *E,
                           int h, double tol, double *margin);

typedef struct {
  ramp_fun_t ramp;      /* the motion: returns the samples used; rows = samples x per_sample */
  const void *ramp_call; /* its arguments (q, v_last and v set by the caller) */
  const double *Q1;     /* where it writes the motion's configurations (rows, n) */
  const double *tau;    /* and their instants after now (rows) [s] */
  int per_sample;       /* instants per sample */
  casadi_fun_t fk;      /* q (n) -> test points (3 x nr, by column) */
  const double **arg;
  double **res;
  long long *iw;
  double *w;
  casadi_fun_t ex;      /* q (n) -> every sphere pair's and sphere's clearance (n_ex) [m] */
  const double **ex_arg;
  double **ex_res;
  long long *ex_iw;
  double *ex_w;
  double *ex_out;       /* (n_ex): one configuration's, of which k columns are checked */
  const long long *cols;
  int k;
  double *E;            /* out: the checked ones (h + rows, k) [m] */
  first_fun_t first;
  int n, nr, m, h;      /* joints, test points, obstacle points, 1 (or 2 with expected) */
  const double *q, *expected, *d_min, *O, *V; /* V: the points' velocities, NULL if static */
  double *P;            /* out: the test points (h + rows, nr, 3) [m], when m > 0 */
  double tol, margin;   /* in: what the motion may go inside by, the margin; out: the margin */
  int rows;             /* out: the motion's configurations */
  int early;            /* in: 1 to stop at the first extra clearance inside (a "no" sooner) */
  int hint;             /* in/out: the motion's row to try first; the one that stopped it */
  int clear_now;        /* out: 1 if every pair is clear now (whatever the motion does) */
} guard_first_call_t;

/* Configuration a's test points and extra clearances into P and E; 0, or -2 if the kinematics
 * failed. */
static int evaluate(guard_first_call_t *s, int a, int nr) {
  const double *qa = a == 0 ? s->q : a < s->h ? s->expected : s->Q1 + (size_t)(a - s->h) * s->n;
  if (nr) {
    s->arg[0] = qa;
    s->res[0] = s->P + (size_t)3 * nr * a;
    if (s->fk(s->arg, s->res, s->iw, s->w, 0)) return -2;
  }
  if (s->k) {
    s->ex_arg[0] = qa;
    s->ex_res[0] = s->ex_out;
    if (s->ex(s->ex_arg, s->ex_res, s->ex_iw, s->ex_w, 0)) return -2;
    for (int e = 0; e < s->k; e++) s->E[(size_t)a * s->k + e] = s->ex_out[s->cols[e]];
  }
  return 0;
}

/* Whether an extra clearance of row a is inside by more than tol less the caller's margin.
 * The check's own margin is at least that one and subtraction rounds monotonically, so such
 * a row fails the check too (E - margin >= -tol); a value that is not a number does too. */
static int extra_inside(const guard_first_call_t *s, int a) {
  const double *row = s->E + (size_t)a * s->k;
  for (int e = 0; e < s->k; e++)
    if (!(row[e] - s->margin >= -s->tol)) return 1;
  return 0;
}

/* 1 if every pair is clear (s->margin is then the margin kept), 0 if not or if a value is
 * not a number, -1 out of memory, -2 if the kinematics failed. With s->early the motion's
 * rows are evaluated from s->hint on (then from the first) and a row with an extra clearance
 * inside ends the call with 0 at once (P and E then hold only the rows evaluated): the same
 * decision, and a bisection's "no" after one row where the last "no" was. */
int cnmpc_guard_first_call(guard_first_call_t *s) {
  int rows = s->ramp(s->ramp_call) * s->per_sample;
  int c = s->h + rows;
  s->rows = rows;
  int nr = s->m > 0 ? s->nr : 0; /* no obstacle points: no kinematics needed */
  int early = s->early && s->k > 0;
  int first_row = early && s->hint >= s->h && s->hint < c ? s->hint : -1;
  for (int a = 0; a < s->h; a++)
    if (evaluate(s, a, nr)) return -2;
  if (first_row >= 0) {
    if (evaluate(s, first_row, nr)) return -2;
    if (extra_inside(s, first_row)) return 0;
  }
  for (int a = s->h; a < c; a++) {
    if (a == first_row) continue;
    if (evaluate(s, a, nr)) return -2;
    if (early && extra_inside(s, a)) {
      s->hint = a;
      return 0;
    }
  }
  double mg = s->margin, mg_now = s->margin;
  int ok = s->first(c, nr, s->m, s->k, s->P, s->d_min, s->O, s->V, s->tau, s->E, s->h, s->tol,
                    &mg);
  /* Refused: was it the motion? The same check on now (and where expected) alone. */
  s->clear_now = ok == 1 || (!s->early && ok == 0 && s->first(s->h, nr, s->m, s->k, s->P, s->d_min, s->O, s->V,
                                                 s->tau, s->E, s->h, s->tol, &mg_now) == 1);
  s->margin = mg;
  return ok;
}
