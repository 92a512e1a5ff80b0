/* cnmpc: a trajectory's reference rows at the stages of the horizon, in C.
 *
 * The NumPy code it replaces (tasks/spline.py PoseSpline.poses, then
 * ocp/transcription.py reference_rows), operation for operation and in the same order, built
 * with -ffp-contract=off (no fused multiply-adds) so that the rows are the same bits
 * (tests/control/test_control_reference_rows.py). In NumPy the N rows of a step are a few
 * dozen NumPy calls of a microsecond or more; here one call does the arithmetic.
 */

/* The piece of s: the last knot <= s (np.searchsorted(knots, s, "right") - 1), clipped to
 * [0, m - 2] as PoseSpline.poses clips it. */
static int piece_of(int m, const double *knots, double s) {
  int lo = 0, hi = m; /* the first index whose knot is > s lies in [lo, hi] */
  while (lo < hi) {
    int mid = lo + (hi - lo) / 2;
    if (knots[mid] <= s) lo = mid + 1; else hi = mid;
  }
  int i = lo - 1;
  return i < 0 ? 0 : (i > m - 2 ? m - 2 : i);
}

/* Rows (N, 12) of the stages k = 1..N at t + k Ts: position [m], then the rotation matrix
 * column-major. m knots, coeffs (4, m - 1, 7) C-order (position, then the quaternion
 * (w, x, y, z)), s clipped to [knots[0], knots[m - 1]]. */
void cnmpc_reference_rows(int N, double t, double Ts, int m, const double *knots,
                          const double *coeffs, double *out) {
  int pieces = m - 1;
  double s_min = knots[0], s_max = knots[m - 1];
  for (int k = 1; k <= N; ++k) {
    double s = t + (double)k * Ts;
    s = s > s_min ? s : s_min; /* np.clip: minimum(maximum(s, lo), hi) */
    s = s < s_max ? s : s_max;
    int i = piece_of(m, knots, s);
    double x = s - knots[i];
    double x2 = x * x;
    double x3 = x2 * x;
    double v[7];
    for (int j = 0; j < 7; ++j) {
      const double *c = coeffs + i * 7 + j; /* c[p * pieces * 7]: the power 3 - p */
      v[j] = c[3 * pieces * 7] + c[2 * pieces * 7] * x + c[1 * pieces * 7] * x2 +
             c[0] * x3;
    }
    double w = v[3], qx = v[4], qy = v[5], qz = v[6];
    double ww = w * w, xx = qx * qx, yy = qy * qy, zz = qz * qz;
    double xy = qx * qy, xz = qx * qz, yz = qy * qz, wx = w * qx, wy = w * qy, wz = w * qz;
    double n2 = ww + xx + yy + zz;
    double R[3][3] = {
        {ww + xx - yy - zz, 2 * (xy - wz), 2 * (xz + wy)},
        {2 * (xy + wz), ww - xx + yy - zz, 2 * (yz - wx)},
        {2 * (xz - wy), 2 * (yz + wx), ww - xx - yy + zz},
    };
    double *row = out + (k - 1) * 12;
    row[0] = v[0]; row[1] = v[1]; row[2] = v[2];
    for (int c = 0; c < 3; ++c)
      for (int r = 0; r < 3; ++r) row[3 + 3 * c + r] = R[r][c] / n2;
  }
}

/* cnmpc_reference_rows's arguments as one struct (reference_rows.py declares the same
 * fields), fixed but for t: ctypes converts each argument of a call, one pointer costs least. */
typedef struct {
  int N;
  double t, Ts;
  int m;
  const double *knots, *coeffs;
  double *out;
} reference_rows_call_t;
void cnmpc_reference_rows_call(const reference_rows_call_t *c) {
  cnmpc_reference_rows(c->N, c->t, c->Ts, c->m, c->knots, c->coeffs, c->out);
}
