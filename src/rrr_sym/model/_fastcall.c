/* The per-call fast path of rrr_sym's compiled backend.
 *
 * call(address, p, out, n, *inputs) -> True, False or None
 *
 * Calls the generated C function at `address` (void f(const double *in1, ...,
 * const double *p, double *out)) with the buffers of 1 to 3 input arrays of
 * shape (n,), C-contiguous float64, the parameter vector p and the output
 * array out.  Returns False, without calling, when an input is not such an
 * array (a batch (1, n) is not: its shape differs; nor is an object of
 * another type than out, a plain ndarray, e.g. a masked array, whose buffer
 * holds the masked values too) or holds a value that is not finite; None when the output holds a value that is not finite (a
 * singular mass matrix gives NaN in the LDL^T factorisation); True
 * otherwise.  On False or None the caller takes the general path, which
 * converts, evaluates and reports the error.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>

typedef void (*fn1)(const double *, const double *, double *);
typedef void (*fn2)(const double *, const double *, const double *, double *);
typedef void (*fn3)(const double *, const double *, const double *, const double *, double *);

static int get_doubles(PyObject *obj, Py_buffer *view, Py_ssize_t count, int writable)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) != 0) {
        PyErr_Clear();
        return 0;
    }
    if (view->itemsize != 8 || view->format == NULL || strcmp(view->format, "d") != 0
        || (count >= 0 && (view->ndim != 1 || view->len != count * 8))) {
        PyBuffer_Release(view);
        return 0;
    }
    return 1;
}

static PyObject *call(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    Py_buffer views[5];
    int got = 0, ok = 1;
    Py_ssize_t i, k, n, inputs = nargs - 4;
    void *address;
    (void)self;
    if (nargs < 5 || nargs > 7) {
        PyErr_SetString(PyExc_TypeError, "call(address, p, out, n, *inputs) takes 1 to 3 inputs");
        return NULL;
    }
    address = PyLong_AsVoidPtr(args[0]);
    n = PyLong_AsSsize_t(args[3]);
    if (PyErr_Occurred()) return NULL;
    if (!get_doubles(args[1], &views[got], -1, 0)) Py_RETURN_FALSE;
    ++got;
    if (!get_doubles(args[2], &views[got], -1, 1)) ok = 0; else ++got;
    for (i = 0; ok && i < inputs; ++i) {
        if (Py_TYPE(args[4 + i]) != Py_TYPE(args[2])) { ok = 0; break; }
        if (!get_doubles(args[4 + i], &views[got], n, 0)) { ok = 0; break; }
        {
            const double *x = (const double *)views[got].buf;
            ++got;
            for (k = 0; k < n; ++k) {
                if (!isfinite(x[k])) { ok = 0; break; }
            }
        }
    }
    if (ok) {
        const double *p = (const double *)views[0].buf;
        double *out = (double *)views[1].buf;
        if (inputs == 1) {
            ((fn1)address)((const double *)views[2].buf, p, out);
        } else if (inputs == 2) {
            ((fn2)address)((const double *)views[2].buf, (const double *)views[3].buf, p, out);
        } else {
            ((fn3)address)((const double *)views[2].buf, (const double *)views[3].buf,
                           (const double *)views[4].buf, p, out);
        }
    }
    if (ok) {
        const double *out = (const double *)views[1].buf;
        Py_ssize_t size = views[1].len / 8;
        for (k = 0; k < size; ++k) {
            if (!isfinite(out[k])) { ok = 2; break; }
        }
    }
    for (i = 0; i < got; ++i) PyBuffer_Release(&views[i]);
    if (ok == 1) Py_RETURN_TRUE;
    if (ok == 2) Py_RETURN_NONE;
    Py_RETURN_FALSE;
}

static PyMethodDef methods[] = {
    {"call", (PyCFunction)(void (*)(void))call, METH_FASTCALL, "call(address, p, out, n, *inputs) -> True, False or None"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_rrr_sym_fastcall", NULL, -1, methods,
                                    NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__rrr_sym_fastcall(void)
{
    return PyModule_Create(&module);
}
