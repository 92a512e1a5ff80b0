/* The collision slots chosen along a plan, in C (ocp/slot_choice.py): CollisionSlots.pack and
 * CollisionSlots.missed (ocp/collision_slots.py) on the clearances that the generated
 * Bodies.clearances_fun gives at each configuration, with the same values and the same
 * choice. The k candidates nearest over the plan are the k smallest of their smallest
 * clearance, ties to the lower index and NaN last (a stable argsort's first k). */
#include <math.h>
#include <stddef.h>

typedef int (*casadi_fun_t)(const double **arg, double **res, long long *iw, double *w, int mem);

typedef struct {
  /* the clearances' generated function, q (n) -> (n_ex): P pairs, then n_prims x ms */
  casadi_fun_t fn;
  const double **arg;
  double **res;
  long long *iw;
  double *w;
  int n, h, n_ex;
  const double *Q; /* (h, n): the plan's configurations, stage 0 first */
  double *E;       /* (h, n_ex): their clearances [m] */
  double *worst;   /* (n_ex): the smallest of each over the h configurations [m] */
  /* the pairs' slots (n_self of n_pairs) and the primitives' (n_scene of ms spheres each) */
  int n_pairs, n_self, self_width;
  const double *pair_table; /* (n_pairs, self_width) */
  int n_prims, ms, n_scene, scene_width;
  const long long *scene_bodies; /* (ms): their spheres */
  const double *scene_table;     /* (spheres, scene_width) */
  double park_R;
  double *block;  /* the collision parameters: the pairs' slots, then each primitive's */
  int *chosen;    /* (n_self + n_prims * n_scene): the candidates chosen, ascending per block */
  int *n_chosen;  /* (1 + n_prims): how many each block holds */
  char *mark;     /* (max(n_pairs, ms)): scratch */
  double tol;     /* [m]: missed() counts a candidate closer than -tol */
} slot_choice_t;

/* The clearances at the h configurations, and their smallest over them (NaN stays). */
static int evaluate(slot_choice_t *s) {
  for (int a = 0; a < s->h; a++) {
    s->arg[0] = s->Q + (size_t)a * s->n;
    s->res[0] = s->E + (size_t)a * s->n_ex;
    if (s->fn(s->arg, s->res, s->iw, s->w, 0)) return -2;
  }
  for (int e = 0; e < s->n_ex; e++) {
    double m = s->E[e];
    for (int a = 1; a < s->h && !isnan(m); a++) {
      double x = s->E[(size_t)a * s->n_ex + e];
      if (isnan(x) || x < m) m = x;
    }
    s->worst[e] = m;
  }
  return 0;
}

/* Whether candidate i comes before j: the smaller clearance, NaN last, then the lower index. */
static int before(const double *v, int i, int j) {
  int ni = isnan(v[i]), nj = isnan(v[j]);
  if (ni != nj) return nj;
  if (!ni && v[i] != v[j]) return v[i] < v[j];
  return i < j;
}

/* The k nearest of n candidates (all when n <= k) into out, ascending; how many. */
static int nearest(const double *v, int n, int k, char *mark, int *out) {
  if (n <= k) {
    for (int i = 0; i < n; i++) out[i] = i;
    return n;
  }
  for (int i = 0; i < n; i++) mark[i] = 0;
  for (int c = 0; c < k; c++) {
    int best = -1;
    for (int i = 0; i < n; i++)
      if (!mark[i] && (best < 0 || before(v, i, best))) best = i;
    mark[best] = 1;
  }
  int m = 0;
  for (int i = 0; i < n; i++)
    if (mark[i]) out[m++] = i;
  return m;
}

/* _fill: rows chosen of table into the k slots of block, the rest parked. */
static void fill(double *block, int slots, int width, const double *table, const int *rows,
                 const long long *map, int m, double park_R) {
  for (int r = 0; r < slots; r++) {
    double *b = block + (size_t)r * width;
    if (r < m) {
      long long row = map ? map[rows[r]] : rows[r];
      const double *t = table + (size_t)row * width;
      for (int c = 0; c < width; c++) b[c] = t[c];
    } else {
      for (int c = 0; c < width; c++) b[c] = 0.0;
      b[width - 2] = park_R;
    }
  }
}

int cnmpc_slot_choice_pack(slot_choice_t *s) {
  if (evaluate(s)) return -2;
  if (s->n_self) {
    int m = nearest(s->worst, s->n_pairs, s->n_self, s->mark, s->chosen);
    s->n_chosen[0] = m;
    fill(s->block, s->n_self, s->self_width, s->pair_table, s->chosen, NULL, m, s->park_R);
  }
  double *scene = s->block + (size_t)s->n_self * s->self_width;
  for (int j = 0; j < s->n_prims; j++) {
    int *chosen = s->chosen + s->n_self + j * s->n_scene;
    int m = nearest(s->worst + s->n_pairs + (size_t)j * s->ms, s->ms, s->n_scene, s->mark, chosen);
    s->n_chosen[1 + j] = m;
    fill(scene + (size_t)j * s->n_scene * s->scene_width, s->n_scene, s->scene_width,
         s->scene_table, chosen, s->scene_bodies, m, s->park_R);
  }
  return 0;
}

static int holds(const int *chosen, int m, int i) {
  for (int c = 0; c < m; c++)
    if (chosen[c] == i) return 1;
  return 0;
}

int cnmpc_slot_choice_missed(slot_choice_t *s) {
  if (evaluate(s)) return -2;
  if (s->n_self && s->n_pairs > s->n_self)
    for (int i = 0; i < s->n_pairs; i++)
      if (s->worst[i] < -s->tol && !holds(s->chosen, s->n_chosen[0], i)) return 1;
  if (s->ms > s->n_scene)
    for (int j = 0; j < s->n_prims; j++) {
      const double *worst = s->worst + s->n_pairs + (size_t)j * s->ms;
      const int *chosen = s->chosen + s->n_self + j * s->n_scene;
      for (int i = 0; i < s->ms; i++)
        if (worst[i] < -s->tol && !holds(chosen, s->n_chosen[1 + j], i)) return 1;
    }
  return 0;
}
