/* The Dijkstra search of planning.freespace.FreeSpace.dijkstra, compiled: the same 8-connected
 * search over the padded passable grid, with the same step costs added in the same double
 * arithmetic, so that it gives the same distances and predecessors.
 *
 * Why the same: every heap entry is a distinct key (distance, flat index) -- an index is pushed
 * again only with a strictly smaller distance -- and entries leave the heap smallest key first,
 * so any binary heap ordered on that pair pops them in the order Python's heapq does. The
 * relaxations then happen in the same order (neighbours in freespace.py's order), and each
 * distance and predecessor is set by the same strict comparisons.
 *
 * No numpy headers: the arrays come in through the buffer protocol (C-contiguous), with their
 * size as an argument, checked against the buffers' sizes. The padded grid has a ring of
 * impassable cells, so a neighbour of a passable cell is always inside it. Compile without
 * floating-point contraction (-ffp-contract=off), as the other modules.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>

typedef struct {
    double key;
    int64_t v;
} Entry;

typedef struct {
    Entry *a;
    Py_ssize_t n, cap;
} Heap;

static inline int less(const Entry *x, const Entry *y) {
    return x->key < y->key || (x->key == y->key && x->v < y->v);
}

static int push(Heap *h, double key, int64_t v) {
    if (h->n == h->cap) {
        Py_ssize_t cap = h->cap ? 2 * h->cap : 1024;
        Entry *a = realloc(h->a, (size_t)cap * sizeof(Entry));
        if (a == NULL) return -1;
        h->a = a;
        h->cap = cap;
    }
    Py_ssize_t i = h->n++;
    Entry e = {key, v};
    while (i > 0) {
        Py_ssize_t parent = (i - 1) / 2;
        if (!less(&e, &h->a[parent])) break;
        h->a[i] = h->a[parent];
        i = parent;
    }
    h->a[i] = e;
    return 0;
}

static Entry pop(Heap *h) {
    Entry top = h->a[0];
    Entry last = h->a[--h->n];
    Py_ssize_t i = 0, n = h->n;
    for (;;) {
        Py_ssize_t c = 2 * i + 1;
        if (c >= n) break;
        if (c + 1 < n && less(&h->a[c + 1], &h->a[c])) c++;
        if (!less(&h->a[c], &last)) break;
        h->a[i] = h->a[c];
        i = c;
    }
    if (n > 0) h->a[i] = last;
    return top;
}

static PyObject *search(PyObject *self, PyObject *args) {
    Py_buffer ok_b, dist_b, prev_b;
    Py_ssize_t n, width, src;
    double c, d;
    if (!PyArg_ParseTuple(args, "y*nnnddw*w*", &ok_b, &n, &width, &src, &c, &d, &dist_b, &prev_b))
        return NULL;
    PyObject *result = NULL;
    if (ok_b.len != n || dist_b.len != n * (Py_ssize_t)sizeof(double) ||
        prev_b.len != n * (Py_ssize_t)sizeof(int64_t) || width < 3 || src < 0 || src >= n) {
        PyErr_SetString(PyExc_ValueError, "search: buffer sizes do not match n, or a bad width or source");
        goto done;
    }
    const uint8_t *ok = ok_b.buf;
    double *dist = dist_b.buf;
    int64_t *prev = prev_b.buf;
    const int64_t W = width;
    const int64_t offs[8] = {1, -1, W, -W, W + 1, W - 1, -W + 1, -W - 1};
    const double cost[8] = {c, c, c, c, d, d, d, d};
    int failed = 0;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t i = 0; i < n; i++) {
        dist[i] = INFINITY;
        prev[i] = -1;
    }
    Heap heap = {NULL, 0, 0};
    dist[src] = 0.0;
    if (push(&heap, 0.0, src) < 0) failed = 1;
    while (!failed && heap.n > 0) {
        Entry e = pop(&heap);
        int64_t u = e.v;
        if (e.key > dist[u]) continue;
        for (int k = 0; k < 8; k++) {
            int64_t v = u + offs[k];
            if (v < 0 || v >= n || !ok[v]) continue;
            double nd = e.key + cost[k];
            if (nd < dist[v]) {
                dist[v] = nd;
                prev[v] = u;
                if (push(&heap, nd, v) < 0) {
                    failed = 1;
                    break;
                }
            }
        }
    }
    free(heap.a);
    Py_END_ALLOW_THREADS
    if (failed) {
        PyErr_NoMemory();
        goto done;
    }
    Py_INCREF(Py_None);
    result = Py_None;
done:
    PyBuffer_Release(&ok_b);
    PyBuffer_Release(&dist_b);
    PyBuffer_Release(&prev_b);
    return result;
}

static PyMethodDef methods[] = {
    {"search", search, METH_VARARGS,
     "search(ok, n, width, src, c, d, dist, prev) -> None.\n\n"
     "ok: (n,) uint8, the padded passable grid (rows of width cells, a ring of zeros), C order;\n"
     "src: flat index of the source; c, d: straight and diagonal step costs (m);\n"
     "dist: (n,) float64 out, distances (inf: unreachable); prev: (n,) int64 out, predecessors (-1)."},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_dijkstra",
                                    "planning.freespace.FreeSpace.dijkstra's search, compiled (see _dijkstra.c).",
                                    -1, methods};

PyMODINIT_FUNC PyInit__dijkstra(void) { return PyModule_Create(&module); }
