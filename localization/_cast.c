/* localization.raycast.cast_rays' march, compiled: per ray the same sphere tracing on the
 * DistanceField's padded tables (steps of the distance less 1.5 cells, at least a quarter cell),
 * the same bisection of the last step on a hit and the same stopping rules (a hit, leaving the
 * map, passing the ray's reach, the step budget), in the same floating-point operations, so that
 * it gives the same ranges. raycast.py holds the reference (numpy) version and uses this module
 * where it was built; tests compare the two. Only arithmetic: the directions come in computed.
 *
 * No numpy headers: the arrays come in through the buffer protocol (C-contiguous), checked
 * against the sizes given; every table index is clipped into the table as DistanceField._flat
 * clips it. Compile without floating-point contraction (-ffp-contract=off).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>

typedef struct {
    const float *dist;          /* metres, capped; the ring around the map: max_dist */
    const uint8_t *occ, *inside; /* 0/1 */
    Py_ssize_t wp;              /* width + 2 */
    long w, h;
    double ox, oy, res;
} Tables;

/* floor(v) clipped to [-1, n] (NaN: -1), as DistanceField._flat's floor, cast and clip */
static inline long cell_index(double v, long n) {
    if (!(v >= -1.0)) return -1;
    if (v >= (double)n) return n;
    long i = (long)v;
    return (double)i > v ? i - 1 : i;
}

/* DistanceField._flat: the padded tables' index of the point's cell */
static inline Py_ssize_t flat(const Tables *m, double x, double y) {
    long ix = cell_index((x - m->ox) / m->res, m->w), iy = cell_index((y - m->oy) / m->res, m->h);
    return (Py_ssize_t)iy * m->wp + ix + m->wp + 1;
}

static PyObject *cast(PyObject *self, PyObject *args) {
    Py_buffer dist_b, occ_b, inside_b, dx_b, dy_b, reach_b, out_b;
    Py_ssize_t n_table, wp, n;
    long w, h, steps;
    double fox, foy, res, x, y, min_step, margin;
    if (!PyArg_ParseTuple(args, "y*y*y*nnllddd" "ddy*y*y*n" "ldd" "w*", &dist_b, &occ_b, &inside_b, &n_table, &wp,
                          &w, &h, &fox, &foy, &res, &x, &y, &dx_b, &dy_b, &reach_b, &n, &steps, &min_step, &margin,
                          &out_b))
        return NULL;
    PyObject *result = NULL;
    if (n_table < 0 || n < 0 || w < 0 || h < 0 || wp != w + 2 || n_table != (Py_ssize_t)(h + 2) * wp
        || dist_b.len != n_table * (Py_ssize_t)sizeof(float) || occ_b.len != n_table || inside_b.len != n_table
        || dx_b.len != n * (Py_ssize_t)sizeof(double) || dy_b.len != n * (Py_ssize_t)sizeof(double)
        || reach_b.len != n * (Py_ssize_t)sizeof(double) || out_b.len != n * (Py_ssize_t)sizeof(double)) {
        PyErr_SetString(PyExc_ValueError, "cast: buffer sizes do not match the shapes");
        goto done;
    }
    if (!(res > 0.0)) {
        PyErr_SetString(PyExc_ValueError, "cast: res must be > 0");
        goto done;
    }
    Tables m = {(const float *)dist_b.buf, (const uint8_t *)occ_b.buf, (const uint8_t *)inside_b.buf, wp, w, h,
                fox, foy, res};
    const double *dx = (const double *)dx_b.buf, *dy = (const double *)dy_b.buf, *reach = (const double *)reach_b.buf;
    double *out = (double *)out_b.buf;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t j = 0; j < n; j++) {
        double t = 0.0, last = 0.0, r = INFINITY;
        for (long it = 0; it < steps; it++) {
            Py_ssize_t k = flat(&m, x + t * dx[j], y + t * dy[j]);
            if (m.occ[k]) { /* bisect the last step back to the cell boundary */
                double lo = t - last, hi = t;
                if (!(lo >= 0.0)) lo = 0.0; /* np.maximum(t - last, 0.0) */
                for (int b = 0; b < 10; b++) {
                    double mid = 0.5 * (lo + hi);
                    if (m.occ[flat(&m, x + mid * dx[j], y + mid * dy[j])]) hi = mid; else lo = mid;
                }
                r = hi;
                break;
            }
            if (!m.inside[k] || t > reach[j]) break;
            double step = (double)m.dist[k] - margin;
            last = step > min_step ? step : min_step; /* np.maximum(dist - margin, min_step) */
            t = t + last;
        }
        out[j] = r > reach[j] ? INFINITY : r;
    }
    Py_END_ALLOW_THREADS
    Py_INCREF(Py_None);
    result = Py_None;
done:
    PyBuffer_Release(&dist_b);
    PyBuffer_Release(&occ_b);
    PyBuffer_Release(&inside_b);
    PyBuffer_Release(&dx_b);
    PyBuffer_Release(&dy_b);
    PyBuffer_Release(&reach_b);
    PyBuffer_Release(&out_b);
    return result;
}

static PyMethodDef methods[] = {
    {"cast", cast, METH_VARARGS,
     "cast(dist, occ, inside, n_table, wp, w, h, ox, oy, res, x, y, dx, dy, reach, n, steps, min_step, margin,\n"
     "     out) -> None.\n\n"
     "dist (float32), occ, inside (uint8): DistanceField's padded tables, flat; dx, dy, reach: (n,)\n"
     "float64 ray directions and reaches; out: (n,) float64 ranges (inf = no hit). See\n"
     "localization/raycast.py (cast_rays)."},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_cast",
                                    "localization.raycast.cast_rays' march, compiled (see _cast.c).", -1, methods};

PyMODINIT_FUNC PyInit__cast(void) { return PyModule_Create(&module); }
