/* The string pulling of planning.string_pull.prune_path, compiled: the same search (gallop, then
 * up to eight probes a round) and the same exact cell test (a segment's end cell plus, at each
 * crossing of a grid line, the two cells on either side of the crossing point), in the same
 * floating-point operations, so that it keeps the same points. string_pull.py holds the reference
 * (numpy) version and uses this module where it was built; tests compare the two.
 *
 * No numpy headers: the arrays come in through the buffer protocol (C-contiguous), with their
 * shapes as arguments, checked against the buffers' sizes. Every cell read is bounds-checked.
 * Compile without floating-point contraction (-ffp-contract=off): a fused multiply-add would
 * round differently from numpy's separate operations.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>

#define OFF_GRID 255 /* LETHAL + 1: a cell outside the grid fails every limit */
#define PROBES 8

typedef struct {
    const uint8_t *cost;
    long h, w;
} Grid;

static inline int cell_cost(const Grid *g, long cx, long cy, int skip, long fx0, long fy0) {
    if (cx < 0 || cx >= g->w || cy < 0 || cy >= g->h) return OFF_GRID;
    if (skip && cx == fx0 && cy == fy0) return 0;
    return g->cost[cy * g->w + cx];
}

/* Whether segment (x0, y0) -> (ex, ey) (cell coordinates) crosses no cell costlier than limit;
 * skip: the start's own cell is not counted (see _clear_batch). */
static int segment_clear(const Grid *g, double x0, double y0, double ex, double ey, long limit, int skip) {
    long fx0 = (long)floor(x0), fy0 = (long)floor(y0);
    if (fx0 < 0 || fx0 >= g->w || fy0 < 0 || fy0 >= g->h) return OFF_GRID <= limit;  /* as _clear_batch */
    if (!skip && g->cost[fy0 * g->w + fx0] > limit) return 0;
    double dx = ex - x0, dy = ey - y0;
    long fex = (long)floor(ex), fey = (long)floor(ey);
    if (cell_cost(g, fex, fey, skip, fx0, fy0) > limit) return 0;
    long nx = labs(fex - fx0), ny = labs(fey - fy0);
    for (long j = 0; j < nx; j++) {
        long k = dx > 0 ? fx0 + 1 + j : fx0 - j;
        long yc = (long)floor(y0 + dy * (((double)k - x0) / dx));
        if (cell_cost(g, k - 1, yc, skip, fx0, fy0) > limit) return 0;
        if (cell_cost(g, k, yc, skip, fx0, fy0) > limit) return 0;
    }
    for (long j = 0; j < ny; j++) {
        long k = dy > 0 ? fy0 + 1 + j : fy0 - j;
        long xc = (long)floor(x0 + dx * (((double)k - y0) / dy));
        if (cell_cost(g, xc, k - 1, skip, fx0, fy0) > limit) return 0;
        if (cell_cost(g, xc, k, skip, fx0, fy0) > limit) return 0;
    }
    return 1;
}

static PyObject *prune_indices(PyObject *self, PyObject *args) {
    Py_buffer cost_b, pts_b, own_b;
    Py_ssize_t h, w, n;
    long max_cost;
    int use_max;
    if (!PyArg_ParseTuple(args, "y*nny*y*nlp", &cost_b, &h, &w, &pts_b, &own_b, &n, &max_cost, &use_max))
        return NULL;
    PyObject *result = NULL;
    long *lim = NULL, *keep = NULL;
    if (h < 0 || w < 0 || n < 0 || cost_b.len != h * w || pts_b.len != n * 2 * (Py_ssize_t)sizeof(double)
        || own_b.len != n * (Py_ssize_t)sizeof(int64_t)) {
        PyErr_SetString(PyExc_ValueError, "prune_indices: buffer sizes do not match the shapes");
        goto done;
    }
    if (n == 0) { result = PyList_New(0); goto done; }
    Grid g = {(const uint8_t *)cost_b.buf, (long)h, (long)w};
    const double *p = (const double *)pts_b.buf;
    const int64_t *own = (const int64_t *)own_b.buf;
    int skip = !use_max;
    long last = (long)n - 1, nk = 0, i = 0;
    lim = malloc(sizeof(long) * (size_t)n);
    keep = malloc(sizeof(long) * (size_t)n);
    if (!lim || !keep) { PyErr_NoMemory(); goto done; }
    keep[nk++] = 0;
    Py_BEGIN_ALLOW_THREADS
    while (i < last) {
        if (use_max) {
            for (long m = 0; m <= last - i; m++) lim[m] = max_cost;
        } else {  /* lim[m]: highest cost on i+1..i+m (lim[0]: the point's own) */
            long top = (long)own[i + 1];
            lim[0] = (long)own[i];
            for (long m = 1; m <= last - i; m++) {
                if ((long)own[i + m] > top) top = (long)own[i + m];
                lim[m] = top;
            }
        }
        double x0 = p[2 * i], y0 = p[2 * i + 1];
        /* gallop: i+1, i+2, i+4, ... below last; the first is always accepted */
        long js[64], cnt = 0;
        for (int b = 0; b < 63 && (1L << b) <= last - i; b++) {
            long v = i + (1L << b);
            if (v < last) js[cnt++] = v;
        }
        if (cnt == 0) { keep[nk++] = last; break; }
        long firstbad = -1;
        for (long q = 1; q < cnt; q++) {
            long j = js[q];
            if (!segment_clear(&g, x0, y0, p[2 * j], p[2 * j + 1], lim[j - i], skip)) { firstbad = q; break; }
        }
        long lo, hi;
        if (firstbad < 0) {
            if (segment_clear(&g, x0, y0, p[2 * last], p[2 * last + 1], lim[last - i], skip)) {
                keep[nk++] = last;
                break;
            }
            lo = js[cnt - 1];
            hi = last;
        } else {
            lo = js[firstbad - 1];
            hi = js[firstbad];
        }
        while (hi - lo > 1) {  /* refine with up to PROBES probes a round, as prune_path does */
            long probe[PROBES + 1], np_ = 0;
            if (hi - lo <= PROBES + 1) {
                for (long t = lo + 1; t < hi; t++) probe[np_++] = t;
            } else {
                double step = (double)(hi - lo) / (double)(PROBES + 1);
                for (int k = 1; k <= PROBES; k++) {
                    long v = (long)((double)k * step + (double)lo);
                    if (np_ == 0 || v != probe[np_ - 1]) probe[np_++] = v;
                }
            }
            long bad = -1;
            for (long t = 0; t < np_; t++) {
                long j = probe[t];
                if (!segment_clear(&g, x0, y0, p[2 * j], p[2 * j + 1], lim[j - i], skip)) { bad = t; break; }
            }
            if (bad < 0) {
                lo = probe[np_ - 1];
            } else {
                hi = probe[bad];
                if (bad > 0) lo = probe[bad - 1];
            }
        }
        keep[nk++] = lo;
        i = lo;
    }
    Py_END_ALLOW_THREADS
    result = PyList_New(nk);
    if (!result) goto done;
    for (long k = 0; k < nk; k++) {
        PyObject *v = PyLong_FromLong(keep[k]);
        if (!v) { Py_CLEAR(result); goto done; }
        PyList_SET_ITEM(result, k, v);
    }
done:
    free(lim);
    free(keep);
    PyBuffer_Release(&cost_b);
    PyBuffer_Release(&pts_b);
    PyBuffer_Release(&own_b);
    return result;
}

static PyMethodDef methods[] = {
    {"prune_indices", prune_indices, METH_VARARGS,
     "prune_indices(cost, h, w, cell_points, own, n, max_cost, use_max) -> list of kept indices.\n\n"
     "cost: (h, w) uint8, C order; cell_points: (n, 2) float64 cell coordinates (x, y), finite;\n"
     "own: (n,) int64, the cost at each point; use_max false: prune_path's default limit."},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_prune",
                                    "planning.string_pull.prune_path's search, compiled (see _prune.c).", -1, methods};

PyMODINIT_FUNC PyInit__prune(void) { return PyModule_Create(&module); }
