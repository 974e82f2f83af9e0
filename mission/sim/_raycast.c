/* The simulated lidar's ray cast through the map walls (mission.sim.world.StaticMap.cast),
 * compiled: per beam the same sphere tracing on the padded float32 distance field, the same
 * dense blocks of samples for the rays still running after it, the same bisection of a hit, in
 * the same floating-point operations (float32 where numpy's were float32), so that it gives the
 * same ranges. world.py holds the reference (numpy) version and uses this module where it was
 * built; tests compare the two. Only arithmetic: no maths library call, so no ulp to disagree on.
 *
 * No numpy headers: the arrays come in through the buffer protocol (C-contiguous), checked
 * against the sizes given; every read of the field is bounds-checked (outside it counts as off
 * the map). Compile without floating-point contraction (-ffp-contract=off): a fused multiply-add
 * would round differently from numpy's separate operations.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>

typedef struct {
    const float *edt; /* metres to the nearest wall; 0 = a wall, -1 = off the map */
    Py_ssize_t n, wp;
    double gx0, gy0; /* the origin in padded cell coordinates */
} Field;

/* The field at distance t (m) along the beam (ddx, ddy: its direction per metre, in cells);
 * numpy's (gy0 + t ddy).astype(int64) * wp + (gx0 + t ddx).astype(int64) */
static inline float field_at(const Field *f, double t, double ddx, double ddy) {
    double gy = f->gy0 + t * ddy, gx = f->gx0 + t * ddx;
    if (!(gy >= 0.0 && gx >= 0.0 && gy < 9.0e15 && gx < 9.0e15)) return -1.0f;
    Py_ssize_t k = (Py_ssize_t)(int64_t)gy * f->wp + (Py_ssize_t)(int64_t)gx;
    return (k >= 0 && k < f->n) ? f->edt[k] : -1.0f;
}

/* One beam: the distance (m) to its wall, or -1 for none (off the map, or past rmax) */
static double cast_one(const Field *f, double ddx, double ddy, double rmax, float margin, float h32, double h,
                       long trace_iter, long chunk) {
    double t = 0.0, t_prev = 0.0, lo, hi;
    for (long it = 0; it < trace_iter; it++) {
        float d = field_at(f, t, ddx, ddy);
        if (!(d > 0.0f && t < rmax)) {
            if (d != 0.0f) return -1.0;
            lo = t_prev;
            hi = t;
            goto bisect;
        }
        t_prev = t;
        float dm = d - margin; /* float32, as numpy's d - margin32 */
        if (!(dm > h32)) dm = h32;
        double tn = t + (double)dm;
        t = tn < rmax ? tn : rmax;
    }
    for (;;) { /* dense blocks of chunk samples from t, h apart */
        double tt = t, before = t_prev; /* the sample before this one: t_prev for the block's first */
        for (long i = 0; i < chunk; i++) {
            tt = t + h * (double)i;
            if (tt > rmax) tt = rmax;
            float d = field_at(f, tt, ddx, ddy);
            if (d <= 0.0f) {
                if (d != 0.0f) return -1.0;
                hi = tt;
                lo = before;
                goto bisect;
            }
            before = tt;
        }
        t_prev = tt;
        t = t_prev + h;
        if (!(t_prev < rmax)) return -1.0;
    }
bisect:
    for (int k = 0; k < 4; k++) { /* lo is free, hi is occupied */
        double mid = 0.5 * (lo + hi);
        if (field_at(f, mid, ddx, ddy) == 0.0f) hi = mid; else lo = mid;
    }
    return hi;
}

static PyObject *cast(PyObject *self, PyObject *args) {
    Py_buffer edt_b, cos_b, sin_b, out_b;
    Py_ssize_t n_edt, wp, n;
    double gx0, gy0, res, rmax, margin, h;
    long trace_iter, chunk;
    if (!PyArg_ParseTuple(args, "y*nndd" "y*y*n" "ddddll" "w*", &edt_b, &n_edt, &wp, &gx0, &gy0, &cos_b, &sin_b,
                          &n, &res, &rmax, &margin, &h, &trace_iter, &chunk, &out_b))
        return NULL;
    PyObject *result = NULL;
    if (n_edt < 0 || n < 0 || wp <= 0 || edt_b.len != n_edt * (Py_ssize_t)sizeof(float)
        || cos_b.len != n * (Py_ssize_t)sizeof(double) || sin_b.len != n * (Py_ssize_t)sizeof(double)
        || out_b.len != n * (Py_ssize_t)sizeof(double)) {
        PyErr_SetString(PyExc_ValueError, "cast: buffer sizes do not match the shapes");
        goto done;
    }
    if (!(res > 0.0) || trace_iter < 0 || chunk < 1) {
        PyErr_SetString(PyExc_ValueError, "cast: res must be > 0, trace_iter >= 0, chunk >= 1");
        goto done;
    }
    Field f = {(const float *)edt_b.buf, n_edt, wp, gx0, gy0};
    const double *ca = (const double *)cos_b.buf, *sa = (const double *)sin_b.buf;
    double *out = (double *)out_b.buf;
    float margin32 = (float)margin, h32 = (float)h;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t j = 0; j < n; j++) {
        double r = cast_one(&f, ca[j] / res, sa[j] / res, rmax, margin32, h32, h, trace_iter, chunk);
        out[j] = (r < 0.0 || r > rmax) ? INFINITY : r;
    }
    Py_END_ALLOW_THREADS
    Py_INCREF(Py_None);
    result = Py_None;
done:
    PyBuffer_Release(&edt_b);
    PyBuffer_Release(&cos_b);
    PyBuffer_Release(&sin_b);
    PyBuffer_Release(&out_b);
    return result;
}

static PyMethodDef methods[] = {
    {"cast", cast, METH_VARARGS,
     "cast(edt, n_edt, wp, gx0, gy0, cos_a, sin_a, n, res, rmax, margin, h, trace_iter, chunk, out) -> None.\n\n"
     "edt: the padded distance field, float32, flat (rows of wp); cos_a, sin_a: (n,) float64 beam\n"
     "directions; out: (n,) float64, the ranges (m, inf = no wall within rmax). See\n"
     "mission/sim/world.py (StaticMap.cast) for the rest."},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_raycast",
                                    "mission.sim.world.StaticMap.cast's beams, compiled (see _raycast.c).", -1,
                                    methods};

PyMODINIT_FUNC PyInit__raycast(void) { return PyModule_Create(&module); }
