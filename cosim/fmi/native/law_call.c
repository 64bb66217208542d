/* cosim_law_call: evaluate a compiled law (CasADi-generated C, one flat input and one flat output)
 * from Python without ctypes.
 *
 * A ctypes call spends more on converting its five arguments than a small law spends computing
 * (`cosim.codegen.FastFunction`), and filling the input buffer from NumPy slices costs as much
 * again. Here one METH_FASTCALL call copies the inputs into the buffer, evaluates the law and
 * returns the wanted part of the output as a list. The law's buffers (arg, res, iw, w and the flat
 * input x and output y) are preallocated by the caller and passed as addresses; the first argument
 * is their owner, unused here: a caller that binds the addresses (functools.partial) binds the
 * owner with them, so the buffers live as long as the bound call.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <string.h>

#include "law_eval.h"
#include "list_float.h"

static int addresses(PyObject *const *args, Py_ssize_t n, void **out)
{
    for (Py_ssize_t i = 0; i < n; i++) {
        out[i] = PyLong_AsVoidPtr(args[i]);
        if (out[i] == NULL && PyErr_Occurred())
            return 0;
    }
    return 1;
}

static int evaluate(void **a)
{
    return ((casadi_law)a[0])((const double **)a[1], (double **)a[2], (long long *)a[3],
                              (double *)a[4], 0);
}

/* call(owner, law, arg, res, iw, w) -> the law's status (0: evaluated) */
static PyObject *call(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    void *a[5];
    if (nargs != 6) {
        PyErr_SetString(PyExc_TypeError, "call(owner, law, arg, res, iw, w)");
        return NULL;
    }
    if (!addresses(args + 1, 5, a))
        return NULL;
    return PyLong_FromLong((long)evaluate(a));
}

/* The i-th item of ranges (a tuple of int triples) into v; 0 with an exception naming ``what``
 * (the triple's meaning) otherwise. */
static int triple(PyObject *ranges, Py_ssize_t i, const char *what, Py_ssize_t v[3])
{
    PyObject *t = PyTuple_GET_ITEM(ranges, i);
    if (!PyTuple_Check(t) || PyTuple_GET_SIZE(t) != 3) {
        PyErr_Format(PyExc_TypeError, "a tuple of %s triples expected", what);
        return 0;
    }
    for (int k = 0; k < 3; k++)
        v[k] = PyLong_AsSsize_t(PyTuple_GET_ITEM(t, k));
    return !PyErr_Occurred();
}

/* Copy y[a:b] to x[c:c+b-a] for each (a, b, c) of carry (a tuple of int triples), within the
 * buffers' sizes; 0 with an exception set otherwise. */
static int carry_over(PyObject *carry, double *x, Py_ssize_t nx, const double *y, Py_ssize_t ny)
{
    if (!PyTuple_Check(carry)) {
        PyErr_SetString(PyExc_TypeError, "carry: a tuple of (y_from, y_to, x_at) expected");
        return 0;
    }
    for (Py_ssize_t i = 0; i < PyTuple_GET_SIZE(carry); i++) {
        Py_ssize_t v[3];
        if (!triple(carry, i, "carry (y_from, y_to, x_at)", v))
            return 0;
        Py_ssize_t a = v[0], b = v[1], c = v[2];
        if (a < 0 || a > b || b > ny || c < 0 || c + (b - a) > nx) {
            PyErr_SetString(PyExc_ValueError, "carry: a range outside the law's buffers");
            return 0;
        }
        memmove(x + c, y + a, (size_t)(b - a) * sizeof(double));
    }
    return 1;
}

/* Write y[a:b] as floats into target[d:d + b - a] for each (d, a, b) of runs (a tuple of int
 * triples), within the list's and the output's sizes; 0 with an exception set otherwise. */
static int scatter(PyObject *runs, PyObject *target, const double *y, Py_ssize_t ny)
{
    if (!PyTuple_Check(runs) || !PyList_Check(target)) {
        PyErr_SetString(PyExc_TypeError, "into: a tuple of (to, y_from, y_to) and a list expected");
        return 0;
    }
    Py_ssize_t nt = PyList_GET_SIZE(target);
    for (Py_ssize_t i = 0; i < PyTuple_GET_SIZE(runs); i++) {
        Py_ssize_t v[3];
        if (!triple(runs, i, "into (to, y_from, y_to)", v))
            return 0;
        Py_ssize_t d = v[0], a = v[1], b = v[2];
        if (a < 0 || a > b || b > ny || d < 0 || d + (b - a) > nt) {
            PyErr_SetString(PyExc_ValueError, "into: a range outside the output or the list");
            return 0;
        }
        for (Py_ssize_t j = a; j < b; j++)
            if (list_put_float(target, d + j - a, y[j]) < 0)
                return 0;
    }
    return 1;
}

/* The common part of fill_call, fill_call_carry and fill_call_into: (owner, law, arg, res, iw,
 * w, x, nx, y, ny, [carry,] [runs, target,] lo, hi, *inputs); the owner only keeps the buffers
 * alive. */
static PyObject *fill_eval(PyObject *const *args, Py_ssize_t nargs, int with_carry, int with_into)
{
    void *a[6];
    Py_ssize_t head = 11 + (with_carry ? 1 : 0) + (with_into ? 2 : 0);
    args++;
    nargs--;
    if (nargs < head) {
        PyErr_SetString(PyExc_TypeError, with_into
                        ? "fill_call_into(owner, law, arg, res, iw, w, x, nx, y, ny, carry, runs, target, lo, hi, *inputs)"
                        : with_carry
                        ? "fill_call_carry(owner, law, arg, res, iw, w, x, nx, y, ny, carry, lo, hi, *inputs)"
                        : "fill_call(owner, law, arg, res, iw, w, x, nx, y, ny, lo, hi, *inputs)");
        return NULL;
    }
    if (!addresses(args, 6, a))
        return NULL;
    Py_ssize_t nx = PyLong_AsSsize_t(args[6]);
    double *y = (double *)PyLong_AsVoidPtr(args[7]);
    Py_ssize_t ny = PyLong_AsSsize_t(args[8]);
    PyObject *carry = with_carry ? args[9] : NULL;
    Py_ssize_t lo = PyLong_AsSsize_t(args[head - 2]), hi = PyLong_AsSsize_t(args[head - 1]);
    if (PyErr_Occurred())
        return NULL;
    if (lo < 0 || lo > hi || hi > ny) {
        PyErr_SetString(PyExc_ValueError, "law output: the range lo:hi is not within the output");
        return NULL;
    }
    double *x = (double *)a[5];
    Py_ssize_t k = 0;
    for (Py_ssize_t i = head; i < nargs; i++)
        if (!law_put(args[i], x, nx, &k))
            return NULL;
    if (evaluate(a) != 0) {
        PyErr_SetString(PyExc_RuntimeError, "compiled law: evaluation failed");
        return NULL;
    }
    if (carry != NULL && !carry_over(carry, x, nx, y, ny))
        return NULL;
    if (with_into && !scatter(args[head - 4], args[head - 3], y, ny))
        return NULL;
    PyObject *out = PyList_New(hi - lo);
    if (out == NULL)
        return NULL;
    for (Py_ssize_t i = lo; i < hi; i++) {
        PyObject *f = PyFloat_FromDouble(y[i]);
        if (f == NULL) {
            Py_DECREF(out);
            return NULL;
        }
        PyList_SET_ITEM(out, i - lo, f);
    }
    return out;
}

/* fill_call(owner, law, arg, res, iw, w, x, nx, y, ny, lo, hi, *inputs) -> list(y[lo:hi])
 * The inputs are written one after another from x[0] (x[k:] beyond them is left as it is), the
 * law is evaluated, and y[lo:hi] is returned as a list of floats. */
static PyObject *fill_call(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    return fill_eval(args, nargs, 0, 0);
}

/* fill_call_carry(owner, law, arg, res, iw, w, x, nx, y, ny, carry, lo, hi, *inputs): fill_call,
 * and after the evaluation y[a:b] is copied to x[c:] for each (a, b, c) of carry (a law's state
 * that its next evaluation starts from). */
static PyObject *fill_call_carry(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    return fill_eval(args, nargs, 1, 0);
}

/* fill_call_into(owner, law, arg, res, iw, w, x, nx, y, ny, carry, runs, target, lo, hi, *inputs):
 * fill_call_carry, and then y[a:b] is written into the list target at d for each (d, a, b) of
 * runs (a law's outputs straight into a block's values). */
static PyObject *fill_call_into(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    return fill_eval(args, nargs, 1, 1);
}

static PyMethodDef methods[] = {
    {"call", (PyCFunction)(void (*)(void))call, METH_FASTCALL, "evaluate a compiled law"},
    {"fill_call", (PyCFunction)(void (*)(void))fill_call, METH_FASTCALL,
     "fill the law's input, evaluate it, return a part of its output as a list"},
    {"fill_call_carry", (PyCFunction)(void (*)(void))fill_call_carry, METH_FASTCALL,
     "fill_call, then copy parts of the output back into the input"},
    {"fill_call_into", (PyCFunction)(void (*)(void))fill_call_into, METH_FASTCALL,
     "fill_call_carry, then write parts of the output into a list"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "cosim_law_call",
                                    "Compiled laws evaluated from C.", -1, methods,
                                    NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit_cosim_law_call(void) { return PyModule_Create(&module); }
