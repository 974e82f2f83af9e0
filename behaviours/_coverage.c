/* The camera coverage's cells in view (behaviours.coverage.CameraCoverage.in_view), compiled:
 * the same candidate cells (the disk's bearing index, binary search per ring), the same exact
 * tests per cell (wedge, field of view, range, line of sight on the ray nearest the cell's
 * bearing) and the same ray march through the map (planning.passages.wall_distances), in the same
 * floating-point operations as the numpy version, so that it finds the same cells.
 * coverage.py holds the reference (numpy) version and uses this module where it was built;
 * tests compare the two.
 *
 * No numpy headers: the arrays come in through the buffer protocol (C-contiguous), checked
 * against the sizes given. Compile without floating-point contraction (-ffp-contract=off): a
 * fused multiply-add would round differently from numpy's separate operations. The maths
 * functions (atan2, hypot, cos, sin, fmod, rint) are the C library's, as numpy's own loops use
 * them on x86-64 without AVX-512; where numpy uses vector versions of its own the two may
 * disagree on a cell at a boundary by an ulp, which the tests allow for.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

/* numpy's (and Python's) float remainder: the sign of the divisor */
static inline double py_mod(double a, double b) {
    double m = fmod(a, b);
    if (m != 0.0) {
        if ((b < 0.0) != (m < 0.0)) m += b;
    } else {
        m = copysign(0.0, b);
    }
    return m;
}

/* coverage.wrap_angle_array: (a + pi) % (2 pi) - pi. Within one turn of the range, fmod returns
 * its argument exactly, so the remainder needs no fmod there (the same value: fmod is exact). */
static inline double wrap(double a) {
    const double turn = 2.0 * M_PI;
    double z = a + M_PI;
    if (z >= 0.0 && z < turn) return z - M_PI;
    if (z < 0.0 && z > -turn) return (z + turn) - M_PI;
    return py_mod(z, turn) - M_PI;
}

/* np.searchsorted(v[0:n], x, side="left"): the first index with v[i] >= x */
static Py_ssize_t search_left(const double *v, Py_ssize_t n, double x) {
    Py_ssize_t lo = 0, hi = n;
    while (lo < hi) {
        Py_ssize_t mid = lo + (hi - lo) / 2;
        if (v[mid] < x) lo = mid + 1; else hi = mid;
    }
    return lo;
}

/* np.searchsorted(v[0:n], x, side="right"): the first index with v[i] > x */
static Py_ssize_t search_right(const double *v, Py_ssize_t n, double x) {
    Py_ssize_t lo = 0, hi = n;
    while (lo < hi) {
        Py_ssize_t mid = lo + (hi - lo) / 2;
        if (v[mid] <= x) lo = mid + 1; else hi = mid;
    }
    return lo;
}

typedef struct {
    const uint8_t *table; /* planning.passages._occupied_table: (h + 2) x (w + 2), a ring of walls */
    long h, w;
    double ox, oy, res;
} Map;

/* floor(v) clipped to [-1, n] (NaN: -1), as passages._occupied's floor, int cast and clip:
 * the cast truncates towards zero, one less below zero where v was not whole */
static inline long cell_index(double v, long n) {
    if (!(v >= -1.0)) return -1;
    if (v >= (double)n) return n;
    long i = (long)v;
    return (double)i > v ? i - 1 : i;
}

/* passages._occupied for one point: the padded table's cell (outside the map: a wall) */
static inline int occupied(const Map *m, double x, double y) {
    long ix = cell_index((x - m->ox) / m->res, m->w), iy = cell_index((y - m->oy) / m->res, m->h);
    return m->table[iy * (m->w + 2) + ix + m->w + 3] != 0;
}

/* passages.wall_distances for one heading: distance (m) to the first occupied sample of t */
static double wall_distance(const Map *m, double x, double y, double angle, const double *t, Py_ssize_t nt,
                            double step, double reach) {
    double c = cos(angle), s = sin(angle);
    double d = reach;
    for (Py_ssize_t i = 0; i < nt; i++) {
        double px = x + c * t[i], py = y + s * t[i];
        if (occupied(m, px, py)) {
            d = t[i] - step;
            break;
        }
    }
    return d < reach ? d : reach;
}

/* A cell's distance (m) from the pose: numpy's np.hypot(ex, ey) (the C library's hypot),
 * computed only where a test cannot be decided on the cheaper ``approx`` = sqrt(ex^2 + ey^2),
 * which lies within 1e-15 of it relatively (both are within an ulp or two of the true value;
 * distances here are 1e-3 m .. 1e6 m, far from underflow and overflow). */
typedef struct {
    double approx, ex, ey, exact; /* exact < 0: not computed yet */
} Dist;

#define LOOSE 1e-12 /* relative: far more than the two values can differ by */

static inline double exact_dist(Dist *d) {
    if (d->exact < 0.0) d->exact = hypot(d->ex, d->ey);
    return d->exact;
}

static inline int usable(const Dist *d) { return d->approx > 1e-3 && d->approx < 1e6; }

/* dist <= bound, as numpy decides it */
static inline int at_most(Dist *d, double bound) {
    if (usable(d) && bound > 0.0) {
        if (d->approx <= bound * (1.0 - LOOSE)) return 1;
        if (d->approx > bound * (1.0 + LOOSE)) return 0;
    }
    return exact_dist(d) <= bound;
}

/* dist >= bound, as numpy decides it */
static inline int at_least(Dist *d, double bound) {
    if (usable(d) && bound > 0.0) {
        if (d->approx >= bound * (1.0 + LOOSE)) return 1;
        if (d->approx < bound * (1.0 - LOOSE)) return 0;
    }
    return exact_dist(d) >= bound;
}

/* Camera.in_fov's angle test: |rel| <= half_fov - atan2(cone_radius, max(dist, 1e-6)). For
 * x = cone_radius / dist in (0, 1), x - x^3/3 <= atan(x) <= x - x^3/3 + x^5/5: outside that band
 * (widened by LOOSE) the test is decided without atan2, inside it on numpy's exact terms. */
static inline int in_fov(Dist *d, double abs_rel, double half_fov, double cone_radius) {
    if (usable(d) && cone_radius > 0.0) {
        double xr = cone_radius / d->approx;
        if (xr < 0.5) {
            double x3 = xr * xr * xr / 3.0, x5 = x3 * xr * xr * 0.6;
            double lo = (xr - x3) * (1.0 - LOOSE) - LOOSE, hi = (xr - x3 + x5) * (1.0 + LOOSE) + LOOSE;
            if (abs_rel <= half_fov - hi - LOOSE) return 1;
            if (abs_rel > half_fov - lo + LOOSE) return 0;
        }
    }
    double dist = exact_dist(d);
    return abs_rel <= half_fov - atan2(cone_radius, dist > 1e-6 ? dist : 1e-6);
}

#define MAX_RAYS 4096

/* One call's pose (map frame, m, rad), coverage grid, camera, disk and rays */
typedef struct {
    double x, y, yaw;
    int64_t ry, rx, h, w;
    double cox, coy, r, half_fov, range_m, cone_radius, min_range;
    const int64_t *dy, *dx;
    const double *bearing, *d, *slack;
    const Map *map;
    const double *offsets;
    Py_ssize_t rays;
    const double *t;
    Py_ssize_t nt;
    double step;
    double *reach;   /* per ray, cast when a cell first needs it */
    uint8_t *cast;
} View;

/* Whether the camera sees disk cell i: CameraCoverage._in_view_numpy's tests, one cell */
static inline uint8_t seen(View *v, int64_t i) {
    if (!(fabs(wrap(v->bearing[i] - v->yaw)) <= v->half_fov + v->slack[i]) && !(v->d[i] <= 2.0 * v->r)) return 0;
    int64_t iy = v->dy[i] + v->ry, ix = v->dx[i] + v->rx;
    if (iy < 0 || iy >= v->h || ix < 0 || ix >= v->w) return 0;
    double cx = v->cox + ((double)ix + 0.5) * v->r, cy = v->coy + ((double)iy + 0.5) * v->r;
    double ex = cx - v->x, ey = cy - v->y;
    /* dist is numpy's hypot; the tests on it are decided on sqrt(ex^2 + ey^2) (within a few
     * ulps of it) where that is farther than LOOSE from the bound, else on hypot itself */
    Dist dist = {sqrt(ex * ex + ey * ey), ex, ey, -1.0};
    if (!at_least(&dist, v->min_range) || !at_most(&dist, v->range_m)) return 0;
    double rel = wrap(atan2(ey, ex) - v->yaw);
    if (!in_fov(&dist, fabs(rel), v->half_fov, v->cone_radius)) return 0;
    double last_ray = (double)(v->rays - 1);
    double q = rint((rel + v->half_fov) / (2.0 * v->half_fov) * last_ray);
    Py_ssize_t k = q < 0.0 ? 0 : (q > last_ray ? v->rays - 1 : (Py_ssize_t)q);
    if (!v->cast[k]) {
        v->reach[k] = wall_distance(v->map, v->x, v->y, v->offsets[k] + v->yaw, v->t, v->nt, v->step, v->range_m);
        v->cast[k] = 1;
    }
    return (uint8_t)at_most(&dist, v->reach[k]);
}

#define NEED(buf, count, size, what)                                                        \
    if ((count) < 0 || (buf).len != (Py_ssize_t)(count) * (Py_ssize_t)(size)) {             \
        PyErr_SetString(PyExc_ValueError, "in_view: the size of " what " does not match"); \
        goto done;                                                                          \
    }

static PyObject *in_view(PyObject *self, PyObject *args) {
    double x, y, yaw, cox, coy, r, half_fov, range_m, cone_radius, min_range, step, mox, moy, mres;
    Py_ssize_t ry, rx, h, w, n_disk, n_near, n_rings, rays, nt, mh, mw;
    Py_buffer dy_b, dx_b, bearing_b, d_b, slack_b, near_b, ring_order_b, ring_bearing_b, ring_start_b,
        ring_slack_b, offsets_b, t_b, table_b, out_b;
    if (!PyArg_ParseTuple(args, "dddnnnnddddddd" "y*y*y*y*y*n" "y*n" "y*y*y*y*n" "y*n" "y*nd" "y*nnddd" "w*",
                          &x, &y, &yaw, &ry, &rx, &h, &w, &cox, &coy, &r, &half_fov, &range_m, &cone_radius,
                          &min_range, &dy_b, &dx_b, &bearing_b, &d_b, &slack_b, &n_disk, &near_b, &n_near,
                          &ring_order_b, &ring_bearing_b, &ring_start_b, &ring_slack_b, &n_rings, &offsets_b,
                          &rays, &t_b, &nt, &step, &table_b, &mh, &mw, &mox, &moy, &mres, &out_b))
        return NULL;
    PyObject *result = NULL;
    NEED(dy_b, n_disk, sizeof(int64_t), "dy")
    NEED(dx_b, n_disk, sizeof(int64_t), "dx")
    NEED(bearing_b, n_disk, sizeof(double), "bearing")
    NEED(d_b, n_disk, sizeof(double), "d")
    NEED(slack_b, n_disk, sizeof(double), "slack")
    NEED(near_b, n_near, sizeof(int64_t), "near")
    NEED(ring_start_b, n_rings + 1, sizeof(int64_t), "ring_start")
    NEED(ring_slack_b, n_rings, sizeof(double), "ring_slack")
    NEED(offsets_b, rays, sizeof(double), "ray_offsets")
    NEED(t_b, nt, sizeof(double), "t")
    NEED(table_b, (mh + 2) * (mw + 2), 1, "the occupancy table")
    NEED(out_b, n_disk, sizeof(int64_t), "out")
    const int64_t *ring_start = (const int64_t *)ring_start_b.buf;
    Py_ssize_t n_ring_cells = n_rings ? (Py_ssize_t)ring_start[n_rings] : 0;
    NEED(ring_order_b, n_ring_cells, sizeof(int64_t), "ring_order")
    NEED(ring_bearing_b, n_ring_cells, sizeof(double), "ring_bearing")
    if (rays < 1 || rays > MAX_RAYS) {
        PyErr_SetString(PyExc_ValueError, "in_view: rays must be 1..4096");
        goto done;
    }
    const int64_t *dy = (const int64_t *)dy_b.buf, *dx = (const int64_t *)dx_b.buf;
    const double *bearing = (const double *)bearing_b.buf, *d = (const double *)d_b.buf,
                 *slack = (const double *)slack_b.buf;
    const int64_t *near = (const int64_t *)near_b.buf, *ring_order = (const int64_t *)ring_order_b.buf;
    const double *ring_bearing = (const double *)ring_bearing_b.buf, *ring_slack = (const double *)ring_slack_b.buf;
    const double *offsets = (const double *)offsets_b.buf, *t = (const double *)t_b.buf;
    int64_t *out = (int64_t *)out_b.buf;
    for (Py_ssize_t k = 0; k < n_near; k++)
        if (near[k] < 0 || near[k] >= n_disk) {
            PyErr_SetString(PyExc_ValueError, "in_view: a disk index out of range");
            goto done;
        }
    for (Py_ssize_t k = 0; k < n_ring_cells; k++)
        if (ring_order[k] < 0 || ring_order[k] >= n_disk) {
            PyErr_SetString(PyExc_ValueError, "in_view: a disk index out of range");
            goto done;
        }
    if (n_near + n_ring_cells > n_disk) {
        PyErr_SetString(PyExc_ValueError, "in_view: more candidates than disk cells");
        goto done;
    }
    for (Py_ssize_t q = 0; q < n_rings; q++)
        if (ring_start[q] < 0 || ring_start[q] > ring_start[q + 1]) {
            PyErr_SetString(PyExc_ValueError, "in_view: ring_start must be ascending from 0");
            goto done;
        }
    Map map = {(const uint8_t *)table_b.buf, (long)mh, (long)mw, mox, moy, mres};
    double reach[MAX_RAYS];
    uint8_t cast[MAX_RAYS];
    Py_ssize_t n_out = 0;
    Py_BEGIN_ALLOW_THREADS
    memset(cast, 0, (size_t)rays);
    View v = {x, y, yaw, (int64_t)ry, (int64_t)rx, (int64_t)h, (int64_t)w, cox, coy, r, half_fov, range_m,
              cone_radius, min_range, dy, dx, bearing, d, slack, &map, offsets, rays, t, nt, step, reach, cast};
    /* candidates: the cells near the centre, and per ring the bearings within the wedge (disjoint
     * sets); each judged at once, the index of one seen written out (without a branch) */
#define KEEP(i) do { int64_t i_ = (i); out[n_out] = i_; n_out += seen(&v, i_); } while (0)
    for (Py_ssize_t k = 0; k < n_near; k++) KEEP(near[k]);
    for (Py_ssize_t q = 0; q < n_rings; q++) {
        const int64_t *order = ring_order + ring_start[q];
        const double *sorted = ring_bearing + ring_start[q];
        Py_ssize_t n = (Py_ssize_t)(ring_start[q + 1] - ring_start[q]);
        double wd = half_fov + ring_slack[q] + 1e-9;
        if (wd >= M_PI) {
            for (Py_ssize_t k = 0; k < n; k++) KEEP(order[k]);
            continue;
        }
        double lo = py_mod(yaw - wd + M_PI, 2.0 * M_PI) - M_PI;
        double hi = lo + 2.0 * wd;
        Py_ssize_t a = search_left(sorted, n, lo);
        if (hi <= M_PI) {
            Py_ssize_t b = search_right(sorted, n, hi);
            for (Py_ssize_t k = a; k < b; k++) KEEP(order[k]);
        } else {
            for (Py_ssize_t k = a; k < n; k++) KEEP(order[k]);
            Py_ssize_t b = search_right(sorted, n, hi - 2.0 * M_PI);
            for (Py_ssize_t k = 0; k < b; k++) KEEP(order[k]);
        }
    }
    Py_END_ALLOW_THREADS
    result = PyLong_FromSsize_t(n_out);
done:
    PyBuffer_Release(&dy_b);
    PyBuffer_Release(&dx_b);
    PyBuffer_Release(&bearing_b);
    PyBuffer_Release(&d_b);
    PyBuffer_Release(&slack_b);
    PyBuffer_Release(&near_b);
    PyBuffer_Release(&ring_order_b);
    PyBuffer_Release(&ring_bearing_b);
    PyBuffer_Release(&ring_start_b);
    PyBuffer_Release(&ring_slack_b);
    PyBuffer_Release(&offsets_b);
    PyBuffer_Release(&t_b);
    PyBuffer_Release(&table_b);
    PyBuffer_Release(&out_b);
    return result;
}

static PyMethodDef methods[] = {
    {"in_view", in_view, METH_VARARGS,
     "in_view(x, y, yaw, ry, rx, h, w, ox, oy, res, half_fov, range_m, cone_radius, min_range_m,\n"
     "        dy, dx, bearing, d, slack, n_disk, near, n_near, ring_order, ring_bearing, ring_start,\n"
     "        ring_slack, n_rings, ray_offsets, rays, t, nt, step, table, map_h, map_w, map_ox,\n"
     "        map_oy, map_res, out) -> n: out[:n] holds the disk indices of the cells seen\n"
     "        (in candidate order, not sorted).\n\n"
     "See behaviours/coverage.py (CameraCoverage._in_view_compiled) for what each one is."},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_coverage",
                                    "behaviours.coverage's cells in view, compiled (see _coverage.c).", -1, methods};

PyMODINIT_FUNC PyInit__coverage(void) { return PyModule_Create(&module); }
