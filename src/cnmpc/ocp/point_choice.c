/* A cloud's obstacle slots chosen along a plan, in C (ocp/point_choice.py): what the
 * controller's Python path does for more points than slots (Transcription.pack_params with
 * predicted_points, then Controller._resolve_if_slots_change's comparison and
 * _plan_clear_of_slots), on the test points' generated kinematics and the point-distance
 * kernel's choice (ocp/point_distances.c), with the same values and the same choice. */
#include <stddef.h>
#include <math.h>

typedef int (*casadi_fun_t)(const double **arg, double **res, long long *iw, double *w, int mem);
typedef int (*nearest_fn)(int h, int nr, int m, int k, const double *P, const double *O,
                          const double *V, double dt, long long *idx);

typedef struct {
  /* the test points' generated kinematics, q (n) -> P (3 x nr, by column) */
  casadi_fun_t fn;
  const double **arg;
  double **res;
  long long *iw;
  double *w;
  int n, h, nr, k;
  const double *Q; /* (h, n): the plan's configurations, stage 0 first */
  double *P;       /* (h, nr, 3): the test points along them [m] */
  nearest_fn nearest; /* cnmpc_nearest_k */
  /* the points, set each step: m of them (m > k), positions and velocities (V: NULL when
   * static) [m, m/s]; dt the time between stages [s] */
  int m;
  const double *O, *V;
  double dt;
  long long *idx;  /* (nr, k): the points chosen */
  double *block;   /* (nr, k, 7): the parameters' obstacle slots (position, velocity, 1.0) */
  double *fresh;   /* (nr, k, 7): the slots chosen along a new plan, before they are kept */
  const double *d_min; /* (nr) [m] */
  double barrier;  /* in the cost modes, the minimum distances a new slot keeps clear; else 0 */
  double tol;      /* [m] */
} point_choice_t;

/* The test points at the h configurations. */
static int evaluate(point_choice_t *s) {
  for (int a = 0; a < s->h; a++) {
    s->arg[0] = s->Q + (size_t)a * s->n;
    s->res[0] = s->P + (size_t)a * s->nr * 3;
    if (s->fn(s->arg, s->res, s->iw, s->w, 0)) return -2;
  }
  return 0;
}

/* write_slots (ocp/obstacles.py) for m > k: the chosen points into out. */
static int choose(point_choice_t *s, double *out) {
  if (evaluate(s)) return -2;
  if (s->nearest(s->h, s->nr, s->m, s->k, s->P, s->O, s->V, s->dt, s->idx)) return -1;
  for (int e = 0; e < s->nr * s->k; e++) {
    long long j = s->idx[e];
    double *b = out + (size_t)e * 7;
    for (int c = 0; c < 3; c++) {
      b[c] = s->O[3 * j + c];
      b[3 + c] = s->V ? s->V[3 * j + c] : 0.0;
    }
    b[6] = 1.0;
  }
  return 0;
}

int cnmpc_point_choice_pack(point_choice_t *s) { return choose(s, s->block); }

static int same_row(const double *a, const double *b) {
  for (int c = 0; c < 7; c++)
    if (a[c] != b[c]) return 0;
  return 1;
}

/* Whether each of a's k rows is among b's. */
static int within(const double *a, const double *b, int k) {
  for (int r = 0; r < k; r++) {
    int found = 0;
    for (int t = 0; t < k && !found; t++) found = same_row(a + 7 * r, b + 7 * t);
    if (!found) return 0;
  }
  return 1;
}

/* _same_slots (control/controller.py): the same points per test point, in any order. */
static int same_slots(const point_choice_t *s) {
  for (int i = 0; i < s->nr; i++) {
    const double *a = s->block + (size_t)i * s->k * 7, *b = s->fresh + (size_t)i * s->k * 7;
    if (!within(a, b, s->k) || !within(b, a, s->k)) return 0;
  }
  return 1;
}

/* _plan_clear_of_slots with slot_clearances (ocp/obstacles.py), on the fresh slots and the
 * test points of the last evaluate(), in NumPy's order of operations. */
static int plan_clear(const point_choice_t *s) {
  for (int a = 0; a < s->h; a++) {
    double ts = s->dt * (double)a;
    for (int i = 0; i < s->nr; i++) {
      const double *p = s->P + ((size_t)a * s->nr + i) * 3;
      for (int r = 0; r < s->k; r++) {
        const double *b = s->fresh + ((size_t)i * s->k + r) * 7;
        double dx = p[0] - (b[0] + ts * b[3]);
        double dy = p[1] - (b[1] + ts * b[4]);
        double dz = p[2] - (b[2] + ts * b[5]);
        double clear = sqrt(dx * dx + dy * dy + dz * dz) - s->d_min[i];
        if (s->barrier != 0.0) clear -= s->barrier * s->d_min[i];
        if (!(clear >= -s->tol)) return 0;
      }
    }
  }
  return 1;
}

/* The slots last chosen along a plan (fresh) into the block: those a step keeps, or is
 * solved again with. */
int cnmpc_point_choice_keep(point_choice_t *s) {
  for (int e = 0; e < s->nr * s->k * 7; e++) s->block[e] = s->fresh[e];
  return 0;
}

/* The slots chosen again along Q (a solved plan): 1 when they changed and the plan does not
 * keep clear of the new ones (the step is solved again; the block keeps the slots it was
 * solved with), else 0 with the new slots in the block; -2 when the kinematics failed, -1 out
 * of memory. */
int cnmpc_point_choice_missed(point_choice_t *s) {
  int out = choose(s, s->fresh);
  if (out) return out;
  if (!same_slots(s) && !plan_clear(s)) return 1;
  return cnmpc_point_choice_keep(s);
}
