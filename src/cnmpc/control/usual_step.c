/* The controller's usual real-time step in one call (control/usual_step.py): the parameters
 * that change (a trajectory's references, the obstacle slots, a cloud's chosen along the
 * plan, the collision slots chosen along the plan), the warm start shifted, the
 * linearisation (CasADi's FunctionBuffer), the obstacle-row screening, the bounds from the
 * measurement, the riccati QP's feedback (and where a step iterates, the SQP iterations after
 * it: solvers/rti/sqp_loop.c), the command clamped, the guard's first check and what the step
 * returns. The pieces come in as function pointers to the libraries that own
 * them, with their own argument structs; this file only chains them, in the order and on the
 * numbers of Controller.step's Python path, so each keeps its own tests and its own bits.
 * A slot chosen along the QP's plan that changes where the new plan is not clear of it has
 * the step solved again here, as the Python path solves it. Where the step leaves the usual
 * (the linearisation or a QP fails, the guard refuses the command), it stops and says where:
 * the Python path goes on from there with everything done so far in place. */
#include <math.h>
#include <stddef.h>
#include <string.h>
#include <time.h>

typedef int (*call_fn)(const void *call);
typedef void (*eval_fn)(void *buffer);
typedef int (*ret_fn)(void *buffer);
typedef void (*rows_fn)(const void *call);

enum { DONE = 0, LIN_FAILED = 1, QP_FAILED = 2, PYTHON_FINISHES = 3, SLOTS_MISSED = 4,
       CLEARANCES_FAILED = 5, POINTS_FAILED = 6, SQP_REDO = 7, RESOLVE_FAILED = 8 };

typedef struct {
  int n, n_w, n_g, n_p, N;
  /* in, each step: the measurement and the last command */
  const double *q, *v_last;
  /* the shift: w_lin[i] = prev_w[shift_w[i]], then x_0's q and v pinned */
  const double *prev_w;
  const long long *shift_w, *q0_at, *v0_at;
  double *w_lin; /* the linearisation's input w (the QP's linearisation point) */
  /* the parameters, copied into the linearisation's input; the caller packs them, but for
   * the blocks packed here when pack_here (below) */
  double *p;
  double *p_lin;
  /* the linearisation */
  eval_fn lin_eval;
  ret_fn lin_ret;
  void *lin_buffer;
  /* the screening (NULL: none) */
  call_fn screen;
  const void *screen_call;
  /* the bounds (their inputs q0, v0 are rows of bounds_in; theta set by the caller) */
  call_fn bounds;
  const void *bounds_call;
  double *bounds_in;
  /* the QP's feedback (reads the bounds' output) and what it writes */
  call_fn qp;
  const void *qp_call;
  const int *qp_finite;
  const double *w_next, *lam_a;
  int *qp_status;
  /* the command: v_0 = w_next[v_first], clamped (its inputs v, q, v_last are rows of
   * clamp_in), then the guard's check when check_guard (its inputs q, v_last, v are rows of
   * guard_in; the rest of its call set by the caller) */
  const long long *v_first;
  call_fn clamp;
  const void *clamp_call;
  double *clamp_in;
  const double *clamp_out;
  call_fn guard;
  const void *guard_call;
  double *guard_in;
  int check_guard;
  int *guard_ok;
  /* what the step returns: the plan's velocities (N, n) and joints (N+1, n), the NLP
   * multipliers, q_next = q + half_Ts (v_last + v) */
  const long long *v_plan, *q_plan;
  double *V, *X;
  const double *sign;
  const long long *rows; /* the screened rows' full rows (n_rows), or NULL */
  int n_rows;
  double *lam_g;
  double half_Ts;
  double *q_next;
  /* out: seconds inside the linearisation and the QP, in the rest of the call (the kernels
   * and the glue between them), and from the bounds (where the step first needs the
   * measurement) to the end of the call */
  double compiled_s, kernel_s, feedback_s;
  /* the parameters that change from step to step, packed into p when pack_here, as
   * Transcription.pack_params packs them: a trajectory's reference rows (ref_rows: its kernel,
   * NULL for none; its output, n_refs values, goes to p[refs_at..]), and the obstacle points
   * when every one has a slot (m <= slots): the (n_points, slots, 7) block at p[obs_at..]
   * holds each point's position, velocity (or 0 when has_vel is 0) and 1.0 in every test
   * point's slots, in order, then the unused slots parked at far. */
  int pack_here;
  rows_fn ref_rows;
  const void *ref_rows_call;
  const double *ref_rows_out;
  int refs_at, n_refs, obs_at, n_points, slots, m, has_vel;
  const double *O, *O_vel;
  double far;
  /* the collision slots chosen along the shifted plan when pack_here (choose, NULL for none:
   * ocp/slot_choice.c on the plan's joints, written to choice_Q), and checked along the QP's
   * (missed: 1 when a pair left out comes too near) */
  call_fn choose;
  const void *choose_call;
  call_fn missed;
  double *choice_Q;
  /* a cloud's obstacle slots (more points than slots) chosen along the shifted plan when
   * pack_here and choose_points (point_pack: ocp/point_choice.c on the plan's joints, written
   * to point_Q), and along the QP's after it (point_missed: 1 when they changed and the plan
   * does not keep clear of the new ones); with the collision slots then chosen again along the
   * QP's plan, as Controller._resolve_if_slots_change packs both */
  call_fn point_pack;
  const void *point_call;
  call_fn point_missed;
  double *point_Q;
  int choose_points;
  /* SQP iterations after the first QP (iterate, NULL for none: solvers/rti/sqp_loop.c, its
   * damping of the first QP's Hessian by damp), their result sqp_w (the checks, the command
   * and the plan read it; the loop writes the multipliers itself), and when the
   * linearisation began (out, the loop's time budget counts from it) */
  call_fn damp;
  call_fn iterate;
  const void *iterate_call;
  const double *sqp_w;
  double lin_started;
  /* a mobile robot's platform velocity (v_x, v_y, v_yaw) in its frame, eq. (38), as
   * RobotModel.platform_command gives it from q's yaw (q[2]) and the command (NULL: fixed) */
  double *platform_v;
  /* a finished step's result, w and its multipliers lam_w (the QP's or the loop's) and lam_g,
   * also copied into set guess_set (0 or 1) of two (2 n_w, 2 n_w, 2 n_g): the controller's
   * next warm start takes that set as it is, and the caller points the next call at the other
   * one, so that no copy it still holds is overwritten */
  const double *lam_w;
  double *guess_w, *guess_lam_w, *guess_lam_g;
  int guess_set;
  /* a step whose slots missed along the QP's plan is solved again when resolve (not where it
   * iterates) while the clock (CLOCK_MONOTONIC [s]) is before resolve_until, as
   * Controller._resolve_if_slots_change solves it: the slots packed along that plan (a
   * cloud's, point_missed chose them: point_keep takes them), linearised there, screened and
   * solved for the same bounds. out: resolved (1: it was), resolve_qp_ran (the second QP
   * ran, else its linearisation failed); where the second solve fails (RESOLVE_FAILED), the
   * first's result is in set guess_set and the second QP's data in place for a rescue */
  call_fn point_keep;
  int resolve;
  double resolve_until;
  int resolved, resolve_qp_ran;
} usual_step_t;

static double now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* write_slots (ocp/obstacles.py) for m <= slots: the same values */
static void write_slots(const usual_step_t *s) {
  double *b = s->p + s->obs_at;
  for (int i = 0; i < s->n_points; i++) {
    for (int j = 0; j < s->slots; j++, b += 7) {
      if (j < s->m) {
        for (int c = 0; c < 3; c++) {
          b[c] = s->O[3 * j + c];
          b[3 + c] = s->has_vel ? s->O_vel[3 * j + c] : 0.0;
        }
        b[6] = 1.0;
      } else {
        b[0] = b[1] = b[2] = s->far;
        b[3] = b[4] = b[5] = b[6] = 0.0;
      }
    }
  }
}

/* A slot choice's kernel fn (with its call) on the joints of the plan in w (its q_plan
 * entries), written to Q. */
static int along(const usual_step_t *s, const double *w, double *Q, call_fn fn,
                 const void *call) {
  for (int i = 0; i < (s->N + 1) * s->n; i++) Q[i] = w[s->q_plan[i]];
  return fn(call);
}
static int choose_along(const usual_step_t *s, const double *w, call_fn fn) {
  return along(s, w, s->choice_Q, fn, s->choose_call);
}

static int all_finite(const double *x, int n) {
  for (int i = 0; i < n; i++)
    if (!(x[i] - x[i] == 0.0)) return 0;
  return 1;
}

/* The linearisation at s->w_lin for s->p, timed; 0 where CasADi's evaluation succeeded. */
static int linearise(usual_step_t *s) {
  memcpy(s->p_lin, s->p, sizeof(double) * (size_t)s->n_p);
  double t1 = s->lin_started = now();
  s->lin_eval(s->lin_buffer);
  int status = s->lin_ret(s->lin_buffer);
  s->compiled_s += now() - t1;
  return status;
}

/* The QP's feedback, timed; 1 where it gave a finite step. */
static int solve_qp(usual_step_t *s) {
  double t1 = now();
  *s->qp_status = s->qp(s->qp_call);
  s->compiled_s += now() - t1;
  return *s->qp_finite;
}

/* The NLP constraints' multipliers of the last QP (RtiBackend._nlp_multipliers), its rows
 * the last screening's. */
static void nlp_multipliers(usual_step_t *s) {
  if (s->rows) {
    for (int i = 0; i < s->n_g; i++) s->lam_g[i] = 0.0;
    for (int i = 0; i < s->n_rows; i++) s->lam_g[s->rows[i]] = s->lam_a[i];
    for (int i = 0; i < s->n_g; i++) s->lam_g[i] *= s->sign[i];
  } else {
    for (int i = 0; i < s->n_g; i++) s->lam_g[i] = s->sign[i] * s->lam_a[i];
  }
}

/* w and the multipliers into set guess_set. */
static void keep_guess(const usual_step_t *s, const double *w) {
  size_t k = (size_t)s->guess_set, nw = (size_t)s->n_w, ng = (size_t)s->n_g;
  memcpy(s->guess_w + k * nw, w, sizeof(double) * nw);
  memcpy(s->guess_lam_w + k * nw, s->lam_w, sizeof(double) * nw);
  memcpy(s->guess_lam_g + k * ng, s->lam_g, sizeof(double) * ng);
}

/* The step solved again from the first QP's plan w (its result kept in the guess set) with
 * the slots chosen along it: a cloud's already chosen where points_missed; DONE with the
 * second QP's step in w_next. */
static int resolve(usual_step_t *s, const double *w, int points_missed) {
  s->resolved = 1;
  nlp_multipliers(s);
  keep_guess(s, w);
  if (s->choose_points) {
    if (points_missed)
      s->point_keep(s->point_call);
    else if (along(s, w, s->point_Q, s->point_pack, s->point_call) != 0)
      return POINTS_FAILED;
  }
  if (s->choose && choose_along(s, w, s->choose) != 0) return CLEARANCES_FAILED;
  memcpy(s->w_lin, w, sizeof(double) * (size_t)s->n_w);
  if (linearise(s) != 0) return RESOLVE_FAILED;
  if (s->screen) s->screen(s->screen_call);
  s->resolve_qp_ran = 1;
  return solve_qp(s) ? DONE : RESOLVE_FAILED;
}

/* The step, its time inside the linearisation and the QP summed into s->compiled_s. */
static int usual_step(usual_step_t *s) {
  int n = s->n;
  if (s->pack_here) {
    if (s->ref_rows) {
      s->ref_rows(s->ref_rows_call);
      memcpy(s->p + s->refs_at, s->ref_rows_out, sizeof(double) * (size_t)s->n_refs);
    }
    if (s->n_points && !s->choose_points) write_slots(s);
  }
  /* the warm start */
  for (int i = 0; i < s->n_w; i++) s->w_lin[i] = s->prev_w[s->shift_w[i]];
  for (int j = 0; j < n; j++) {
    s->w_lin[s->q0_at[j]] = s->q[j];
    s->w_lin[s->v0_at[j]] = s->v_last[j];
  }
  if (s->pack_here && s->choose && choose_along(s, s->w_lin, s->choose) != 0)
    return CLEARANCES_FAILED;
  if (s->pack_here && s->choose_points &&
      along(s, s->w_lin, s->point_Q, s->point_pack, s->point_call) != 0)
    return POINTS_FAILED;
  if (linearise(s) != 0) return LIN_FAILED;
  if (s->iterate) s->damp(s->iterate_call);
  if (s->screen) s->screen(s->screen_call);
  double t_feedback = now();
  /* the bounds from the measurement */
  memcpy(s->bounds_in, s->q, sizeof(double) * (size_t)n);
  memcpy(s->bounds_in + n, s->v_last, sizeof(double) * (size_t)n);
  s->bounds(s->bounds_call);
  int finite = solve_qp(s);
  s->feedback_s = now() - t_feedback;
  /* an iterating step whose first QP fails is solved again in Python, which rescues it and
   * iterates from there */
  if (!finite) return s->iterate ? SQP_REDO : QP_FAILED;
  if (!all_finite(s->w_next, s->n_w)) return s->iterate ? SQP_REDO : PYTHON_FINISHES;
  const double *w = s->w_next; /* the step's result */
  if (s->iterate) {
    int redo = s->iterate(s->iterate_call);
    s->feedback_s = now() - t_feedback;
    if (redo) return SQP_REDO;
    w = s->sqp_w;
  }
  /* the slots chosen again along the QP's plan: a collision pair left out that comes too
   * near (pairs_missed), a cloud's points that changed where the plan is not clear of them
   * (points_missed) */
  int pairs_missed = 0, points_missed = 0;
  if (s->pack_here && s->choose) {
    pairs_missed = choose_along(s, w, s->missed);
    s->feedback_s = now() - t_feedback;
    if (pairs_missed != 0 && pairs_missed != 1) return CLEARANCES_FAILED;
  }
  if (!pairs_missed && s->pack_here && s->choose_points) {
    points_missed = along(s, w, s->point_Q, s->point_missed, s->point_call);
    s->feedback_s = now() - t_feedback;
    if (points_missed != 0 && points_missed != 1) return POINTS_FAILED;
    if (!points_missed && s->choose && choose_along(s, w, s->choose) != 0)
      return CLEARANCES_FAILED;
  }
  if (pairs_missed || points_missed) {
    if (!s->resolve || s->iterate || now() > s->resolve_until) return SLOTS_MISSED;
    int stop = resolve(s, w, points_missed);
    s->feedback_s = now() - t_feedback;
    if (stop != DONE) return stop;
    w = s->w_next;
  }
  /* the command */
  for (int j = 0; j < n; j++) s->clamp_in[j] = w[s->v_first[j]];
  memcpy(s->clamp_in + n, s->q, sizeof(double) * (size_t)n);
  memcpy(s->clamp_in + 2 * n, s->v_last, sizeof(double) * (size_t)n);
  s->clamp(s->clamp_call);
  *s->guard_ok = 1;
  if (s->check_guard) {
    memcpy(s->guard_in, s->q, sizeof(double) * (size_t)n);
    memcpy(s->guard_in + n, s->v_last, sizeof(double) * (size_t)n);
    memcpy(s->guard_in + 2 * n, s->clamp_out, sizeof(double) * (size_t)n);
    *s->guard_ok = s->guard(s->guard_call);
  }
  s->feedback_s = now() - t_feedback;
  if (*s->guard_ok != 1) return PYTHON_FINISHES;
  /* what the step returns */
  int N = s->N;
  for (int i = 0; i < N * n; i++) s->V[i] = w[s->v_plan[i]];
  for (int i = 0; i < (N + 1) * n; i++) s->X[i] = w[s->q_plan[i]];
  if (!s->iterate) nlp_multipliers(s); /* the loop wrote those of the QP its result is from */
  for (int j = 0; j < n; j++)
    s->q_next[j] = s->q[j] + s->half_Ts * (s->v_last[j] + s->clamp_out[j]);
  if (s->platform_v) {
    const double *v = s->clamp_out;
    double c = cos(s->q[2]), sn = sin(s->q[2]);
    s->platform_v[0] = c * v[0] + sn * v[1];
    s->platform_v[1] = -sn * v[0] + c * v[1];
    s->platform_v[2] = v[2];
  }
  keep_guess(s, w);
  s->feedback_s = now() - t_feedback;
  return DONE;
}

/* The step timed: the kernels' time is the whole call's less the linearisation's and the
 * QP's (the kernels' own and this file's: the shift, the packing, the gathers). */
int cnmpc_usual_step(usual_step_t *s) {
  double t0 = now();
  s->compiled_s = s->kernel_s = s->feedback_s = 0.0;
  s->resolved = s->resolve_qp_ran = 0;
  int stop = usual_step(s);
  s->kernel_s = now() - t0 - s->compiled_s;
  return stop;
}
