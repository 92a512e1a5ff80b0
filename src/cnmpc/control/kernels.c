/* cnmpc: the clearance guard's motion and the command clamp, in C.
 *
 * Each function is the NumPy code it replaces (control/guard_motion.py, control/safety.py),
 * operation for operation and in the same order, built with -ffp-contract=off (no fused
 * multiply-adds) so that the results are the same bits (tests/control/test_control_kernels.py).
 * In NumPy each of them is a few dozen calls of 1-3 us on arrays of a few dozen numbers;
 * here one call does the arithmetic.
 */
#include <math.h>

static double clip(double v, double lo, double hi) { return fmin(fmax(v, lo), hi); }

/* sign as np.sign: -1, 0 or 1 (and 0 for 0.0 and -0.0). */
static double sgn(double x) { return (x > 0.0) - (x < 0.0); }

/* rate_limit(v, v_last, dv_max, v_max) of one joint (safety.rate_limit). */
static double rate_limit(double v, double last, double dv, double vmax) {
  double lo = fmax(last - dv, -vmax);
  double hi = fmin(last + dv, vmax);
  return clip(v, fmin(lo, hi), fmax(lo, hi));
}

/* clamp_velocity with v_last and dv_max (safety.clamp_velocity), n joints, into out. */
void cnmpc_clamp(int n, const double *v, const double *q, const double *q_min,
                 const double *q_max, const double *v_max, double Ts, const double *v_last,
                 const double *dv_max, double *out) {
  for (int i = 0; i < n; ++i) {
    double vi = isfinite(v[i]) ? v[i] : 0.0;
    double room_lo = fmin(q_min[i] - q[i], 0.0);
    double room_hi = fmax(q_max[i] - q[i], 0.0);
    double lo = 2.0 * room_lo / Ts - v_last[i];
    double hi = 2.0 * room_hi / Ts - v_last[i];
    vi = clip(vi, fmax(lo, -v_max[i]), fmin(hi, v_max[i]));
    out[i] = rate_limit(vi, v_last[i], dv_max[i], v_max[i]);
  }
}

/* The guard's ramp-and-brake motion (guard_motion.ramp_and_brake) for the command v.
 *
 * n joints, `samples` braking samples at most, `m` instants per sample; ramp constants per
 * joint (j, cap = j Ts^2/4, j Ts, (j Ts)^2, 4 j) and per instant (t, t^3, Ts - t,
 * (Ts - t)^3, t - Ts, held = t >= Ts), as RampTimes holds them. V: scratch of
 * (samples + 1) * n. Writes the configurations Q ((s + 1) * m, n) row-major and returns
 * s + 1, the number of samples the motion covers (the command's and the braking ones until
 * at rest). */
int cnmpc_ramp_brake(int n, int samples, int m, const double *q, const double *v_last,
                     const double *v, const double *dv, const double *v_max, double Ts,
                     const double *j, const double *cap, const double *j_Ts,
                     const double *j_Ts2, const double *four_j, const double *t,
                     const double *t3, const double *r, const double *r3, const double *after,
                     const unsigned char *held, double *V, double *Q) {
  /* braking_velocities: v, then `samples` steps of braking at dv. */
  int over = 0;
  for (int i = 0; i < n; ++i) over |= fabs(v[i]) > v_max[i];
  for (int i = 0; i < n; ++i) {
    if (over) { /* beyond the limits the steps saturate: the loop of rate_limit(0, ...) */
      V[i] = v[i];
      for (int k = 1; k <= samples; ++k)
        V[k * n + i] = rate_limit(0.0, V[(k - 1) * n + i], dv[i], v_max[i]);
    } else { /* |v| - dv - dv - ..., clipped at 0 after the running difference */
      double acc = fabs(v[i]), s = sgn(v[i]);
      V[i] = s * acc + 0.0;
      for (int k = 1; k <= samples; ++k) {
        acc = acc - dv[i];
        V[k * n + i] = s * fmax(acc, 0.0) + 0.0;
      }
    }
  }
  /* The samples used: up to the first braking velocity at rest (all joints 0). */
  int used = samples;
  for (int k = 0; k < samples; ++k) {
    int moving = 0;
    for (int i = 0; i < n; ++i) moving |= V[k * n + i] != 0.0;
    if (!moving) {
      used = k;
      break;
    }
  }
  /* Ramp k from v0 = (v_last, V_0, ..., V_{s-1})_k to V_k, started at the end of the last. */
  for (int i = 0; i < n; ++i) {
    double start = q[i];
    for (int k = 0; k <= used; ++k) {
      double v0 = k ? V[(k - 1) * n + i] : v_last[i], v1 = V[k * n + i];
      double d = v1 - v0, s = sgn(d);
      double mag = fmin(fabs(d), cap[i]);
      double A = 0.5 * (j_Ts[i] - sqrt(fmax(j_Ts2[i] - four_j[i] * mag, 0.0)));
      double t1 = A / j[i];
      double x_T = Ts * (v0 + v1) / 2;
      double sj = s * j[i];
      double x1 = v0 * t1 + sj * pow(t1, 3.0) / 6;
      double end = 0.0;
      for (int l = 0; l < m; ++l) {
        double x, tl = t[l];
        if (held[l]) {
          x = x_T + v1 * after[l];
        } else if (tl >= Ts - t1) {
          x = x_T - (v1 * r[l] - sj * r3[l] / 6);
        } else if (tl >= t1) {
          double tau = tl - t1;
          x = x1 + (v0 + sj * (t1 * t1) / 2) * tau + s * A * (tau * tau) / 2;
        } else {
          x = v0 * tl + sj * t3[l] / 6;
        }
        Q[(k * m + l) * n + i] = start + x;
        end = x;
      }
      start = start + end;
    }
  }
  return used + 1;
}

/* Transcription.bounds: the variable bounds for the measured q0, the path parameter theta0
 * and the command last sent v0. lbw, ubw start as the template (lb_t, ub_t, n_w entries);
 * qi ((N+1) * n): the joints of x_0..x_N in w; vi (n): the velocity of x_0; ti: theta of
 * x_0 or -1; steps ((N+1) * n): k * PLAN_DV_FRACTION * dv_max; half (n): v_max / 2. */
void cnmpc_bounds(int N, int n, int n_w, const double *lb_t, const double *ub_t, const int *qi,
                  const int *vi, int ti, const double *q0, const double *v0, double theta0,
                  const double *steps, const double *half, const double *q_min,
                  const double *q_max, double slack, double Ts, double *lbw, double *ubw) {
  for (int i = 0; i < n_w; ++i) {
    lbw[i] = lb_t[i];
    ubw[i] = ub_t[i];
  }
  for (int i = 0; i < n; ++i) {
    lbw[qi[i]] = ubw[qi[i]] = q0[i];
    lbw[vi[i]] = ubw[vi[i]] = v0[i];
  }
  if (ti >= 0) lbw[ti] = ubw[ti] = theta0;
  double hT = 0.5 * Ts;
  for (int side = 0; side < 2; ++side) { /* towards +v_max/2 (lower bound), -v_max/2 (upper) */
    for (int i = 0; i < n; ++i) {
      double v_in = side ? -half[i] : half[i];
      /* v_{-1} = v0, v_k = v0 - clip(v0 - v_in, -a_k, a_k); x_k = q0 + Ts/2 sum (v_{j-1} + v_j) */
      double prev = v0[i] - fmin(fmax(v0[i] - v_in, -steps[i]), steps[i]), sum = 0.0;
      for (int k = 1; k <= N; ++k) {
        double a = steps[k * n + i];
        double vk = v0[i] - fmin(fmax(v0[i] - v_in, -a), a);
        sum = sum + (prev + vk);
        prev = vk;
        double x = q0[i] + hT * sum;
        if (side)
          ubw[qi[k * n + i]] = fmax(q_max[i], x + slack);
        else
          lbw[qi[k * n + i]] = fmin(q_min[i], x - slack);
      }
    }
  }
}

/* One pointer per call instead of ten to twenty arguments: ctypes converts each argument of a
 * call (~0.1 us apiece, 2.2 us for twenty), while the arguments here are fixed addresses set
 * once but for theta0. Each struct holds its function's arguments in order; kernels.py
 * declares the same fields (ctypes.Structure: the compiler's layout). */
typedef struct {
  int n;
  const double *v, *q, *q_min, *q_max, *v_max;
  double Ts;
  const double *v_last, *dv_max;
  double *out;
} clamp_call_t;
void cnmpc_clamp_call(const clamp_call_t *a) {
  cnmpc_clamp(a->n, a->v, a->q, a->q_min, a->q_max, a->v_max, a->Ts, a->v_last, a->dv_max,
              a->out);
}

typedef struct {
  int n, samples, m;
  const double *q, *v_last, *v, *dv, *v_max;
  double Ts;
  const double *j, *cap, *j_Ts, *j_Ts2, *four_j, *t, *t3, *r, *r3, *after;
  const unsigned char *held;
  double *V, *Q;
} ramp_brake_call_t;
int cnmpc_ramp_brake_call(const ramp_brake_call_t *a) {
  return cnmpc_ramp_brake(a->n, a->samples, a->m, a->q, a->v_last, a->v, a->dv, a->v_max,
                          a->Ts, a->j, a->cap, a->j_Ts, a->j_Ts2, a->four_j, a->t, a->t3,
                          a->r, a->r3, a->after, a->held, a->V, a->Q);
}

typedef struct {
  int N, n, n_w;
  const double *lb_t, *ub_t;
  const int *qi, *vi;
  int ti;
  const double *q0, *v0;
  double theta0;
  const double *steps, *half, *q_min, *q_max;
  double slack, Ts;
  double *lbw, *ubw;
} bounds_call_t;
void cnmpc_bounds_call(const bounds_call_t *a) {
  cnmpc_bounds(a->N, a->n, a->n_w, a->lb_t, a->ub_t, a->qi, a->vi, a->ti, a->q0, a->v0,
               a->theta0, a->steps, a->half, a->q_min, a->q_max, a->slack, a->Ts, a->lbw,
               a->ubw);
}
