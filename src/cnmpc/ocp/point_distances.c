/* cnmpc: distances between test points and obstacle points, for dense clouds.
 *
 * The NumPy code (ocp/point_distances.py) takes these as matrix products, ||p||^2 + ||o||^2 -
 * 2 p.o, because differencing in NumPy makes (…, nR, m, 3) temporaries; here each pair is
 * differenced in registers, which is both exact to rounding and 3-6x faster at 1000 points.
 * Loops run over the obstacle points innermost, from coordinate arrays (x, y, z apart), so
 * that gcc vectorises them.
 */
#include <math.h>
#include <stdlib.h>

/* Scratch memory of at least n bytes, kept for the thread between calls and never freed
 * (each entry point below uses it alone, never two at once). A 1000-point cloud's arrays are
 * ~100 kB: freed every call, memory of that size can go back to the system and fault in
 * again at the next. NULL if out of memory. */
static void *scratch(size_t n) {
  static _Thread_local void *buf;
  static _Thread_local size_t cap;
  if (n > cap) {
    void *b = realloc(buf, n);
    if (!b) return NULL;
    buf = b;
    cap = n;
  }
  return buf;
}

/* Obstacle points as coordinate arrays (x, y, z, then the velocities' vx, vy, vz; these 0 for
 * static points): 6 n doubles. */
static void to_columns(int n, const double *O, const double *V, const int *pick, double *c) {
  for (int e = 0; e < n; e++) {
    int j = pick ? pick[e] : e;
    for (int a = 0; a < 3; a++) {
      c[a * n + e] = O[3 * j + a];
      c[(3 + a) * n + e] = V ? V[3 * j + a] : 0.0;
    }
  }
}

/* row[e] = min over stages s < h of |P[s, i] - (o_e + s dt v_e)|^2 for the n points in columns
 * c (to_columns). Not inlined, so that its callers run the same instructions and get the same
 * bits: a point's value does not depend on which others are in the columns with it. The row
 * (8 n bytes) stays in the L1 cache over the stages. */
__attribute__((noinline)) static void min_sq_row(int h, int nr, int i, const double *P, int n,
                                                 const double *c, double dt, double *row) {
  const double *ox = c, *oy = c + n, *oz = c + 2 * n;
  const double *vx = c + 3 * n, *vy = c + 4 * n, *vz = c + 5 * n;
  for (int e = 0; e < n; e++) row[e] = INFINITY;
  for (int s = 0; s < h; s++) {
    const double *p = P + 3 * (s * nr + i);
    double px = p[0], py = p[1], pz = p[2], ts = s * dt;
    for (int e = 0; e < n; e++) {
      double dx = px - (ox[e] + ts * vx[e]), dy = py - (oy[e] + ts * vy[e]);
      double dz = pz - (oz[e] + ts * vz[e]);
      double d2 = dx * dx + dy * dy + dz * dz;
      row[e] = d2 < row[e] ? d2 : row[e];
    }
  }
}

/* out (nr x m) = min over stages s < h of |P[s, i] - (O[j] + s dt V[j])|^2, with P (h, nr, 3),
 * O and V (m, 3) row-major; V may be NULL (static points). Returns 1 if out of memory. */
int cnmpc_min_sq_distances(int h, int nr, int m, const double *P, const double *O,
                           const double *V, double dt, double *out) {
  double *c = (double *)scratch(sizeof(double) * 6 * (m > 0 ? m : 1));
  if (!c) return 1;
  to_columns(m, O, V, NULL, c);
  for (int i = 0; i < nr; i++) min_sq_row(h, nr, i, P, m, c, dt, out + (long long)i * m);
  return 0;
}

/* Insert value v of index j into the sorted list (vals, best) of n <= k entries: in order of
 * value, ties by arrival (the caller goes by increasing index). The new count. */
static int insert_k(int k, int n, double v, int j, double *vals, int *best) {
  if (n == k && !(v < vals[k - 1])) return n; /* not below the k-th: a tie keeps it */
  int pos = n < k ? n++ : k - 1;
  while (pos > 0 && v < vals[pos - 1]) {
    vals[pos] = vals[pos - 1];
    best[pos] = best[pos - 1];
    pos--;
  }
  vals[pos] = v;
  best[pos] = j;
  return n;
}

/* Slack [m] on the bounds below, far above their rounding (~1e-15 m at metre scale). */
#define BOUND_SLACK 1e-6
#define CHUNK 8

/* Whether any of q[0..n) is below lim, and whether any q[e] <= (reach + r[e])^2 (as b^2 - q
 * >= 0, the same test): a whole chunk's tests at once, as a min or max reduction (gcc
 * vectorises those, not a reduction of comparisons), so that the scalar work goes to the few
 * chunks that have something in them. */
static int chunk_below(const double *q, int n, double lim) {
  double low = q[0];
  if (n == CHUNK) {
    for (int e = 1; e < CHUNK; e++) low = q[e] < low ? q[e] : low;
  } else {
    for (int e = 1; e < n; e++) low = q[e] < low ? q[e] : low;
  }
  return low < lim;
}
static int chunk_within(const double *q, const double *r, int n, double reach) {
  double most = -INFINITY;
  if (n == CHUNK) {
    for (int e = 0; e < CHUNK; e++) {
      double room = (reach + r[e]) * (reach + r[e]) - q[e];
      most = room > most ? room : most;
    }
  } else {
    for (int e = 0; e < n; e++) {
      double room = (reach + r[e]) * (reach + r[e]) - q[e];
      most = room > most ? room : most;
    }
  }
  return most >= 0.0;
}

/* idx (nr x k) = for each test point i, the k obstacle points of smallest min_s |P[s, i] -
 * o_j(s)|^2 (as cnmpc_min_sq_distances, the same bits), in order of value, ties by index:
 * what cnmpc_smallest_k gives on cnmpc_min_sq_distances's out, without differencing every pair
 * at every stage. The test point's stages lie in a ball (centre c_i, radius r_i) and point j's
 * motion in one (c_j = o_j + (h-1) dt v_j / 2, r_j = (h-1) dt |v_j| / 2), so at every stage
 * the pair is at least |c_i - c_j| - r_i - r_j apart. tau, the largest distance of the k points
 * of nearest centres, is at least the k-th smallest; a point whose bound exceeds it (by
 * BOUND_SLACK) is farther than k others at every stage and cannot be chosen. Only the others
 * are differenced (2 % of a 1000-point cloud at the median of the bench's loop). 0 < k <= m,
 * h >= 1. Returns 1 if out of memory. */
int cnmpc_nearest_k(int h, int nr, int m, int k, const double *P, const double *O,
                    const double *V, double dt, long long *idx) {
  /* centres and radii of the points' motions, q, a row of values, columns, the k smallest */
  size_t nd = 12 * (size_t)m + (size_t)k;
  double *buf = (double *)scratch(sizeof(double) * nd + sizeof(int) * ((size_t)m + 2 * (size_t)k));
  if (!buf) return 1;
  int *ibuf = (int *)(buf + nd);
  double *cx = buf, *cy = cx + m, *cz = cy + m, *rj = cz + m, *q = rj + m, *row = q + m;
  double *cols = row + m, *vals = cols + 6 * m;
  int *pick = ibuf, *best = ibuf + m, *first = best + k;
  double half = 0.5 * (h - 1) * dt;
  for (int j = 0; j < m; j++) {
    double vx = V ? V[3 * j] : 0.0, vy = V ? V[3 * j + 1] : 0.0, vz = V ? V[3 * j + 2] : 0.0;
    cx[j] = O[3 * j] + half * vx;
    cy[j] = O[3 * j + 1] + half * vy;
    cz[j] = O[3 * j + 2] + half * vz;
    rj[j] = fabs(half) * sqrt(vx * vx + vy * vy + vz * vz);
  }
  for (int i = 0; i < nr; i++) {
    double lo[3], hi[3], ci[3], ri2 = 0.0;
    for (int a = 0; a < 3; a++) lo[a] = hi[a] = P[3 * i + a];
    for (int s = 1; s < h; s++)
      for (int a = 0; a < 3; a++) {
        double x = P[3 * (s * nr + i) + a];
        lo[a] = x < lo[a] ? x : lo[a];
        hi[a] = x > hi[a] ? x : hi[a];
      }
    for (int a = 0; a < 3; a++) ci[a] = 0.5 * (lo[a] + hi[a]);
    for (int s = 0; s < h; s++) {
      const double *p = P + 3 * (s * nr + i);
      double dx = p[0] - ci[0], dy = p[1] - ci[1], dz = p[2] - ci[2];
      double d2 = dx * dx + dy * dy + dz * dz;
      ri2 = d2 > ri2 ? d2 : ri2;
    }
    double ri = sqrt(ri2);
    for (int j = 0; j < m; j++) {
      double dx = ci[0] - cx[j], dy = ci[1] - cy[j], dz = ci[2] - cz[j];
      q[j] = dx * dx + dy * dy + dz * dz;
    }
    /* tau: the largest true distance of the k points of nearest centres. The passes go by
     * chunks, each first asked (vectorised, no branch) whether it holds anything to do. */
    int n = 0;
    for (int j0 = 0; j0 < m; j0 += CHUNK) {
      int end = j0 + CHUNK < m ? j0 + CHUNK : m;
      if (n == k && !chunk_below(q + j0, end - j0, vals[k - 1])) continue;
      for (int j = j0; j < end; j++) n = insert_k(k, n, q[j], j, vals, first);
    }
    to_columns(k, O, V, first, cols);
    min_sq_row(h, nr, i, P, k, cols, dt, row);
    double tau2 = 0.0;
    for (int e = 0; e < k; e++) tau2 = row[e] > tau2 ? row[e] : tau2;
    double reach = sqrt(tau2) + ri + BOUND_SLACK;
    /* the candidates, in order of index: those whose bound does not exceed tau */
    int nc = 0;
    for (int j0 = 0; j0 < m; j0 += CHUNK) {
      int end = j0 + CHUNK < m ? j0 + CHUNK : m;
      if (!chunk_within(q + j0, rj + j0, end - j0, reach)) continue;
      for (int j = j0; j < end; j++) {
        double b = reach + rj[j];
        pick[nc] = j;
        nc += q[j] <= b * b;
      }
    }
    to_columns(nc, O, V, pick, cols);
    min_sq_row(h, nr, i, P, nc, cols, dt, row);
    n = 0;
    for (int e = 0; e < nc; e++) n = insert_k(k, n, row[e], e, vals, best);
    for (int e = 0; e < k; e++) idx[(long long)i * k + e] = pick[best[e]];
  }
  return 0;
}

/* row[j] = |p - o_j| - dm over the m points (ox, oy, oz): one test point's clearances. Not
 * inlined, so that its callers run the same instructions and get the same bits. */
__attribute__((noinline)) static void clearance_row(int m, const double *p, double dm,
                                                    const double *ox, const double *oy,
                                                    const double *oz, double *row) {
  double px = p[0], py = p[1], pz = p[2];
  for (int j = 0; j < m; j++) {
    double dx = px - ox[j], dy = py - oy[j], dz = pz - oz[j];
    row[j] = sqrt(dx * dx + dy * dy + dz * dz) - dm;
  }
}

/* out (c x nr x m) = |P[a, i] - O[a, j]| - d_min[i] for configurations a < c, with P (c, nr, 3)
 * and O (c, m, 3) (per_config) or (m, 3) (the same points for every configuration). Returns 1
 * if out of memory. */
int cnmpc_pair_clearances(int c, int nr, int m, const double *P, const double *d_min,
                          const double *O, int per_config, double *out) {
  double *ox = (double *)scratch(sizeof(double) * 3 * (m > 0 ? m : 1));
  if (!ox) return 1;
  double *oy = ox + m, *oz = oy + m;
  for (int a = 0; a < c; a++) {
    if (a == 0 || per_config) {
      const double *o = O + (per_config ? 3 * a * m : 0);
      for (int j = 0; j < m; j++) {
        ox[j] = o[3 * j];
        oy[j] = o[3 * j + 1];
        oz[j] = o[3 * j + 2];
      }
    }
    for (int i = 0; i < nr; i++)
      clearance_row(m, P + 3 * (a * nr + i), d_min[i], ox, oy, oz, out + (a * nr + i) * m);
  }
  return 0;
}

/* Row a of the guard's clearances (control/clearance_guard.py, _Checks): the nr x m pairs of
 * configuration a, then its k extra clearances E[a], into row (nr m + k). */
static void guard_row(int a, int nr, int m, int k, const double *P, const double *d_min,
                      const double *ox, const double *oy, const double *oz, const double *E,
                      double *row) {
  for (int i = 0; i < nr; i++)
    clearance_row(m, P + 3 * (a * nr + i), d_min[i], ox, oy, oz, row + i * m);
  for (int e = 0; e < k; e++) row[nr * m + e] = E[a * k + e];
}

/* Slack [m] of the guard's bound below, far above its rounding (~1e-15 m at metre scale). */
#define GUARD_SLACK 1e-9

/* The n points in columns c, `stride` apart (x, y, z, vx, vy, vz), moved by t: o + t v, each
 * product and sum rounded apart, as NumPy's `points + tau * velocities` (no fused
 * multiply-add, whatever -march allows: gcc by the attribute, others by the pragma). */
__attribute__((noinline, optimize("fp-contract=off"))) static void moved(int n, int stride,
                                                                        const double *c, double t,
                                                                        double *x, double *y,
                                                                        double *z) {
#pragma STDC FP_CONTRACT OFF /* the same for compilers without gcc's optimize attribute */
  for (int e = 0; e < n; e++) {
    x[e] = c[e] + t * c[3 * stride + e];
    y[e] = c[stride + e] + t * c[4 * stride + e];
    z[e] = c[2 * stride + e] + t * c[5 * stride + e];
  }
}

/* The clearance guard's usual step in one call: whether every pair is clear now and along
 * the unscaled command's motion. The c configurations are now, where the robot was expected
 * (h = 2) and the motion's (rows h..c-1); each row holds the nr x m pairs of test points
 * P (c, nr, 3) and obstacle points O (m, 3) less d_min, then E's k extra clearances. As
 * _Checks and guard_velocity's within() do it: with h = 2 *margin is raised to the tracking
 * shortfall max(row 1 - row 0) if that is larger (Python's max, 0 at least), then every
 * clearance less *margin must be >= 0 now and >= -tol along the motion. Moving points
 * (velocities V (m, 3), NULL for static ones) are at O + tau[a - h] V at the motion's row a,
 * and at O now and where expected. Along the motion only the pairs that could fail are
 * differenced: test point i moves at most r_i from where it is now and point j at most
 * drift_j = max tau |v_j|, so a pair with clearance now - margin - r_i - drift_j >= -tol (by
 * GUARD_SLACK) passes at every instant (the triangle inequality); in a 1000-point cloud that
 * leaves a few. Returns 1 if so, 0 if not or if a value is not a number (the NumPy check then
 * decides), -1 if out of memory. */
int cnmpc_guard_first_moving(int c, int nr, int m, int k, const double *P, const double *d_min,
                             const double *O, const double *V, const double *tau, const double *E,
                             int h, double tol, double *margin) {
  int cols = nr * m + k, m1 = m > 0 ? m : 1;
  double *buf = (double *)scratch(sizeof(double) * (14 * (size_t)m1 + 2 * (size_t)cols + 1));
  if (!buf) return -1;
  double *ox = buf, *oy = ox + m1, *oz = oy + m1, *now = oz + m1, *row = now + cols;
  double *cx = row + cols, *cy = cx + m1, *cz = cy + m1, *val = cz + m1;
  double *cand = val + m1, *drift = cand + 6 * (size_t)m1; /* candidates' columns, drifts */
  for (int j = 0; j < m; j++) {
    ox[j] = O[3 * j];
    oy[j] = O[3 * j + 1];
    oz[j] = O[3 * j + 2];
  }
  double t_max = 0.0;
  for (int a = h; a < c && V; a++) t_max = tau[a - h] > t_max ? tau[a - h] : t_max;
  for (int j = 0; j < m; j++) {
    const double *v = V ? V + 3 * j : NULL;
    drift[j] = v ? t_max * sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) : 0.0;
  }
  int ok = 1;
  guard_row(0, nr, m, k, P, d_min, ox, oy, oz, E, now);
  double mg = *margin;
  if (h == 2 && cols > 0) { /* tracking_shortfall(row 1, row 0) */
    guard_row(1, nr, m, k, P, d_min, ox, oy, oz, E, row);
    double d = row[0] - now[0];
    for (int j = 0; j < cols && ok; j++) {
      double x = row[j] - now[j];
      if (isnan(x)) ok = 0; /* np.max would give NaN */
      d = x > d ? x : d;
    }
    double shortfall = 0.0 > d ? 0.0 : d;
    mg = shortfall > mg ? shortfall : mg;
  }
  for (int j = 0; j < cols && ok; j++) ok = now[j] - mg >= 0.0;
  for (int j = 0; j < m && ok; j++) ok = isfinite(drift[j]);
  for (int i = 0; i < nr && ok && c > h; i++) {
    const double *p0 = P + 3 * i;
    double r2 = 0.0;
    for (int a = h; a < c; a++) {
      const double *p = P + 3 * (a * nr + i);
      double dx = p[0] - p0[0], dy = p[1] - p0[1], dz = p[2] - p0[2];
      double d2 = dx * dx + dy * dy + dz * dz;
      if (!isfinite(d2)) ok = 0;
      r2 = d2 > r2 ? d2 : r2;
    }
    double limit = mg + sqrt(r2) - tol + GUARD_SLACK; /* pairs clear now by less: checked */
    const double *ni = now + (size_t)i * m;
    int n = 0;
    for (int j = 0; j < m; j++) {
      if (!(ni[j] < limit + drift[j])) continue;
      if (V) { /* the candidates' positions and velocities, moved per instant below */
        cand[n] = ox[j];
        cand[m1 + n] = oy[j];
        cand[2 * m1 + n] = oz[j];
        cand[3 * m1 + n] = V[3 * j];
        cand[4 * m1 + n] = V[3 * j + 1];
        cand[5 * m1 + n] = V[3 * j + 2];
      }
      cx[n] = ox[j];
      cy[n] = oy[j];
      cz[n] = oz[j];
      n++;
    }
    for (int a = h; a < c && ok && n; a++) {
      if (V) moved(n, m1, cand, tau[a - h], cx, cy, cz);
      clearance_row(n, P + 3 * (a * nr + i), d_min[i], cx, cy, cz, val);
      for (int e = 0; e < n && ok; e++) ok = val[e] - mg >= -tol;
    }
  }
  for (int a = h; a < c && ok; a++)
    for (int e = 0; e < k && ok; e++) ok = E[a * k + e] - mg >= -tol;
  *margin = mg;
  return ok;
}

/* cnmpc_guard_first_moving for static points. */
int cnmpc_guard_first(int c, int nr, int m, int k, const double *P, const double *d_min,
                      const double *O, const double *E, int h, double tol, double *margin) {
  return cnmpc_guard_first_moving(c, nr, m, k, P, d_min, O, NULL, NULL, E, h, tol, margin);
}

/* idx (nr x k) = for each row i of d2 (nr x m), the indices of its k smallest entries in order
 * of value, ties by index: the first k of a stable sort (what NumPy's fallback takes), by
 * insertion into a sorted list of k, one pass over the row. 0 < k <= m. */
void cnmpc_smallest_k(int nr, int m, int k, const double *d2, long long *idx) {
  for (int i = 0; i < nr; i++) {
    const double *row = d2 + (long long)i * m;
    long long *best = idx + (long long)i * k;
    int n = 0; /* entries in best so far */
    for (int j = 0; j < m; j++) {
      double v = row[j];
      if (n == k && !(v < row[best[k - 1]])) continue; /* not below the k-th: a tie keeps it */
      int pos = n < k ? n++ : k - 1;
      while (pos > 0 && v < row[best[pos - 1]]) {
        best[pos] = best[pos - 1];
        pos--;
      }
      best[pos] = j;
    }
  }
}
