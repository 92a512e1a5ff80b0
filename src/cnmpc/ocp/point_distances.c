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

/* out (nr x m) = min over stages s < h of |P[s, i] - (O[j] + s dt V[j])|^2, with P (h, nr, 3),
 * O and V (m, 3) row-major; V may be NULL (static points). Returns 1 if out of memory. */
int cnmpc_min_sq_distances(int h, int nr, int m, const double *P, const double *O,
                           const double *V, double dt, double *out) {
  double *ox = (double *)malloc(sizeof(double) * 3 * (m > 0 ? m : 1));
  if (!ox) return 1;
  double *oy = ox + m, *oz = oy + m;
  for (int e = 0; e < nr * m; e++) out[e] = INFINITY;
  for (int s = 0; s < h; s++) {
    double ts = s * dt;
    for (int j = 0; j < m; j++) {
      ox[j] = O[3 * j];
      oy[j] = O[3 * j + 1];
      oz[j] = O[3 * j + 2];
      if (V) {
        ox[j] += ts * V[3 * j];
        oy[j] += ts * V[3 * j + 1];
        oz[j] += ts * V[3 * j + 2];
      }
    }
    for (int i = 0; i < nr; i++) {
      const double *p = P + 3 * (s * nr + i);
      double px = p[0], py = p[1], pz = p[2], *row = out + i * m;
      for (int j = 0; j < m; j++) {
        double dx = px - ox[j], dy = py - oy[j], dz = pz - oz[j];
        double d2 = dx * dx + dy * dy + dz * dz;
        row[j] = d2 < row[j] ? d2 : row[j];
      }
    }
  }
  free(ox);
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
  double *ox = (double *)malloc(sizeof(double) * 3 * (m > 0 ? m : 1));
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
  free(ox);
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

/* The clearance guard's usual step in one call: whether every pair is clear now and along
 * the unscaled command's motion. The c configurations are now, where the robot was expected
 * (h = 2) and the motion's (rows h..c-1); each row holds the nr x m pairs of test points
 * P (c, nr, 3) and static points O (m, 3) less d_min, then E's k extra clearances. As
 * _Checks and guard_velocity's within() do it: with h = 2 *margin is raised to the tracking
 * shortfall max(row 1 - row 0) if that is larger (Python's max, 0 at least), then every
 * clearance less *margin must be >= 0 now and >= -tol along the motion. Returns 1 if so,
 * 0 if not or if a value is not a number (the NumPy check then decides), -1 if out of
 * memory. */
int cnmpc_guard_first(int c, int nr, int m, int k, const double *P, const double *d_min,
                      const double *O, const double *E, int h, double tol, double *margin) {
  int cols = nr * m + k;
  double *buf = (double *)malloc(sizeof(double) * (3 * (m > 0 ? m : 1) + 2 * cols + 1));
  if (!buf) return -1;
  double *ox = buf, *oy = ox + m, *oz = oy + m, *now = oz + (m > 0 ? m : 1), *row = now + cols;
  for (int j = 0; j < m; j++) {
    ox[j] = O[3 * j];
    oy[j] = O[3 * j + 1];
    oz[j] = O[3 * j + 2];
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
  for (int a = h; a < c && ok; a++) {
    guard_row(a, nr, m, k, P, d_min, ox, oy, oz, E, row);
    for (int j = 0; j < cols && ok; j++) ok = row[j] - mg >= -tol;
  }
  free(buf);
  *margin = mg;
  return ok;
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
