/* The SQP iterations after a step's first QP (solvers/rti/sqp_loop.py), in C: the same loop
 * as sqp.py's iterate(), on the arrays the Python path works on. Each iteration
 * re-linearises at the iterate (CasADi's FunctionBuffer), adds the Levenberg-Marquardt
 * damping to the Hessian's diagonal, screens the obstacle rows, solves the riccati QP for the
 * step's bounds (already in place), and takes the step a backtracking line search accepts on
 * the l1 merit function (its residuals and violations from a second FunctionBuffer). The
 * elementwise arithmetic is NumPy's, in the same order; the sums are in index order (NumPy's
 * BLAS sums in another, so the merit's last bits can differ from the Python path's). Where
 * the Python path would leave the loop for something only it does (riccati's failure, which
 * HPIPM rescues there; an evaluation that fails), the call returns 1 and changes nothing the
 * caller keeps: the damping in mu_out only, the Python path solves the step again. */
#include <math.h>
#include <stddef.h>
#include <string.h>
#include <time.h>

typedef int (*call_fn)(const void *call);
typedef void (*eval_fn)(void *buffer);
typedef int (*ret_fn)(void *buffer);

/* sqp.py's constants and Damping's */
#define ARMIJO 1e-4
#define BACKTRACK 0.5
#define MIN_STEP (1.0 / 64)
#define DAMPING_UP 4.0
#define DAMPING_DOWN 0.5
#define DAMPING_MIN 1e-3
#define DAMPING_MAX 1e2

/* why the loop stopped: SqpReport.reason's names, in order (sqp_loop.py's REASONS) */
enum { CONVERGED = 0, MAX_ITERATIONS = 1, TIME_BUDGET = 2, LINE_SEARCH = 3, FAR = 4 };

typedef struct {
  int n_w, n_g, n_p, n_r, max_iterations;
  double tol, max_first_step;
  double time_budget_s; /* < 0: none */
  /* the linearisation: its input w (the QP's point, overwritten here), its Hessian's
   * nonzeros h with the diagonal's indices, and the cost's gradient g */
  eval_fn lin_eval;
  ret_fn lin_ret;
  void *lin_buffer;
  double *w_lin;
  double *h;
  const long long *diag;
  int n_diag;
  const double *grad;
  /* the screening (NULL: none), the QP's feedback (the bounds in place) and its outputs */
  call_fn screen;
  const void *screen_call;
  call_fn qp;
  const void *qp_call;
  const int *qp_finite;
  int *qp_status;
  const double *w_next, *lam_a, *lam_x, *sign;
  const long long *rows; /* the screened rows' full rows (n_rows), or NULL */
  int n_rows;
  /* the merit function (w, p) -> (r, v): f = r.r + linear.w; its p is the step's p */
  eval_fn merit_eval;
  ret_fn merit_ret;
  void *merit_buffer;
  double *merit_w, *merit_p;
  const double *merit_r, *merit_v, *linear, *p;
  /* scratch: the merit's weights and the iterate's violations (n_g), the step and a trial
   * point (n_w), the last QP's NLP multipliers (n_g) */
  double *weights, *v_cur, *dw, *w_try, *lam_trial;
  /* in: the damping the step starts from [cost units per (unit of w)^2], and where the
   * caller writes when the step's preparation began (CLOCK_MONOTONIC [s]) */
  double mu;
  const double *started;
  /* out: the iterate (n_w) with its QP's multipliers, as the NLP's (n_g) and the variables'
   * (n_w); QPs solved (the first included), why it stopped, the last QP step's inf-norm, the
   * damping after the step; the time inside the evaluations and the QPs added to *compiled_s */
  double *w, *lam_g, *lam_w;
  int iterations, reason;
  double step_norm, mu_out;
  double *compiled_s;
} sqp_t;

static double now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double dot(const double *a, const double *b, int n) {
  double s = 0.0;
  for (int i = 0; i < n; i++) s += a[i] * b[i];
  return s;
}

static int all_finite(const double *x, int n) {
  for (int i = 0; i < n; i++)
    if (!(x[i] - x[i] == 0.0)) return 0;
  return 1;
}

/* The last QP's multipliers as the NLP constraints' (RtiBackend._nlp_multipliers). */
static void nlp_multipliers(const sqp_t *s, double *out) {
  if (s->rows) {
    for (int i = 0; i < s->n_g; i++) out[i] = 0.0;
    for (int i = 0; i < s->n_rows; i++) out[s->rows[i]] = s->lam_a[i];
    for (int i = 0; i < s->n_g; i++) out[i] *= s->sign[i];
  } else {
    for (int i = 0; i < s->n_g; i++) out[i] = s->sign[i] * s->lam_a[i];
  }
}

/* The QP just solved becomes the result (its step w_at, its multipliers). */
static void keep(sqp_t *s, const double *w_at, const double *lam_g) {
  memcpy(s->w, w_at, sizeof(double) * (size_t)s->n_w);
  memcpy(s->lam_g, lam_g, sizeof(double) * (size_t)s->n_g);
  memcpy(s->lam_w, s->lam_x, sizeof(double) * (size_t)s->n_w);
}

/* Merit.evaluate: f(x), with the violations in merit_v; 1 if the evaluation failed. */
static int merit(sqp_t *s, const double *x, double *f) {
  memcpy(s->merit_w, x, sizeof(double) * (size_t)s->n_w);
  double t = now();
  s->merit_eval(s->merit_buffer);
  int status = s->merit_ret(s->merit_buffer);
  *s->compiled_s += now() - t;
  if (status != 0) return 1;
  *f = dot(s->merit_r, s->merit_r, s->n_r) + dot(s->linear, x, s->n_w);
  return 0;
}

/* RtiBackend.prepare at x (the parameters in place) and _qp_step's riccati feedback; 1 where
 * the Python path would go on differently (the evaluation failed, riccati failed). */
static int qp_at(sqp_t *s, const double *x, double mu) {
  memcpy(s->w_lin, x, sizeof(double) * (size_t)s->n_w);
  double t = now();
  s->lin_eval(s->lin_buffer);
  int status = s->lin_ret(s->lin_buffer);
  *s->compiled_s += now() - t;
  if (status != 0) return 1;
  if (mu > 0.0)
    for (int i = 0; i < s->n_diag; i++) s->h[s->diag[i]] += mu;
  if (s->screen) s->screen(s->screen_call);
  t = now();
  *s->qp_status = s->qp(s->qp_call);
  *s->compiled_s += now() - t;
  return !*s->qp_finite || !all_finite(s->w_next, s->n_w);
}

static double max_abs_diff(const double *a, const double *b, int n) {
  double m = 0.0;
  for (int i = 0; i < n; i++) {
    double d = fabs(a[i] - b[i]);
    if (d > m || d != d) m = d;
  }
  return m;
}

static int iterate(sqp_t *s) {
  int n_w = s->n_w;
  double mu = s->mu;
  /* res = first */
  nlp_multipliers(s, s->lam_trial);
  keep(s, s->w_next, s->lam_trial);
  s->iterations = 1;
  s->mu_out = mu;
  double first_step = max_abs_diff(s->w_next, s->w_lin, n_w);
  s->step_norm = first_step;
  for (int i = 0; i < s->n_g; i++) s->weights[i] = 0.0;
  if (first_step <= s->tol) {
    s->reason = CONVERGED;
    return 0;
  }
  if (first_step > s->max_first_step) {
    s->reason = FAR;
    return 0;
  }
  double slowest = now() - *s->started;
  double *w = s->w, f = 0.0;
  int have_fv = 0, n = 1;
  double step = INFINITY;
  s->reason = MAX_ITERATIONS;
  memcpy(s->merit_p, s->p, sizeof(double) * (size_t)s->n_p);
  while (n < s->max_iterations) {
    if (s->time_budget_s >= 0.0 && (now() - *s->started) + slowest > s->time_budget_s) {
      s->reason = TIME_BUDGET;
      break;
    }
    double t0 = now();
    if (qp_at(s, w, mu) != 0) return 1;
    n++;
    for (int i = 0; i < n_w; i++) s->dw[i] = s->w_next[i] - w[i];
    step = 0.0;
    for (int i = 0; i < n_w; i++) {
      double d = fabs(s->dw[i]);
      if (d > step || d != d) step = d;
    }
    nlp_multipliers(s, s->lam_trial);
    if (step <= s->tol) { /* the QP's point, no line search on rounding noise */
      keep(s, s->w_next, s->lam_trial);
      s->reason = CONVERGED;
      break;
    }
    if (!have_fv) {
      if (merit(s, w, &f) != 0) return 1;
      memcpy(s->v_cur, s->merit_v, sizeof(double) * (size_t)s->n_g);
    }
    for (int i = 0; i < s->n_g; i++) { /* weights = max(|lam|, (weights + |lam|) / 2) */
      double a = fabs(s->lam_trial[i]), b = 0.5 * (s->weights[i] + a);
      s->weights[i] = a >= b ? a : b;
    }
    double penalty = dot(s->weights, s->v_cur, s->n_g);
    double phi = f + penalty;
    double slope = dot(s->grad, s->dw, n_w) - penalty;
    if (slope > 0.0) slope = 0.0;
    double alpha = 1.0, f_try = 0.0;
    const double *w_try = s->w_next;
    int accepted = 0;
    while (alpha >= MIN_STEP) {
      w_try = s->w_next;
      if (alpha < 1.0) {
        for (int i = 0; i < n_w; i++) s->w_try[i] = w[i] + alpha * s->dw[i];
        w_try = s->w_try;
      }
      if (merit(s, w_try, &f_try) != 0) return 1;
      if (f_try + dot(s->weights, s->merit_v, s->n_g) <= phi + ARMIJO * alpha * slope) {
        accepted = 1;
        break;
      }
      alpha *= BACKTRACK;
    }
    if (mu > 0.0) { /* Damping.after_step */
      double m = mu * (accepted && alpha == 1.0 ? DAMPING_DOWN : DAMPING_UP);
      mu = m > DAMPING_MAX ? DAMPING_MAX : (m < DAMPING_MIN ? DAMPING_MIN : m);
    }
    if (!accepted) {
      s->reason = LINE_SEARCH;
      break;
    }
    keep(s, w_try, s->lam_trial); /* w = w_try, with this QP's multipliers */
    f = f_try;
    memcpy(s->v_cur, s->merit_v, sizeof(double) * (size_t)s->n_g);
    have_fv = 1;
    double took = now() - t0;
    if (took > slowest) slowest = took;
  }
  s->iterations = n;
  s->step_norm = step;
  s->mu_out = mu;
  return 0;
}

/* The first QP's damping, added to the Hessian after its linearisation (RtiBackend.prepare). */
int cnmpc_sqp_damp(const void *call) {
  const sqp_t *s = (const sqp_t *)call;
  if (s->mu > 0.0)
    for (int i = 0; i < s->n_diag; i++) s->h[s->diag[i]] += s->mu;
  return 0;
}

/* After the first QP: 0, the result in w, lam_g, lam_w (and the report); 1, the Python path
 * solves the step again. */
int cnmpc_sqp_iterate(const void *call) { return iterate((sqp_t *)call); }
