/* cosim_fmi2_call: the master's hot FMI 2.0 calls (fmi2SetReal, fmi2DoStep, fmi2GetReal) from C,
 * a per-instance logger, and the recorder's row copy (put_row).
 *
 * A ctypes call spends most of its cost on its own argument conversion and GIL handling
 * (`python -m benchmarks.plant` prints both call paths' costs). Function pointers, the component and the
 * value-reference and value buffers are passed as addresses (the FMU component's preallocated
 * ctypes arrays).
 *
 * The GIL is released around fmi2DoStep, as ctypes does, so a long native step does not block other
 * threads (the step watchdog, Dask's heartbeats); set / get are short and keep it.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"

/* -- logger: hands the FMU's message, with the instance's componentEnvironment, to one Python
 * dispatcher. The message is never used as a format: an FMU (pythonfmu's binary among them) may
 * pass text it did not write ("%s%n" in a string parameter) as the format, and formatting it would
 * read arguments that were never passed. So the message is copied as text, with the one escape
 * that needs no argument, "%%", read as "%" (the own runtime escapes every '%' so); conversions
 * with arguments ("%g") are shown literally, as fmpy's own logger does. fmpy's logger proxy keeps a single global
 * target, so with several FMUs every message went to the last instance's logger (and to a freed
 * callback once that instance was gone). */
static PyObject *dispatch = NULL;   /* callable(env: int, status: int, category: str, message: str) */

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    (void)instance;
    char buf[4096];
    size_t k = 0;
    const char *src = message ? message : "";
    for (size_t i = 0; src[i] != '\0' && k + 1 < sizeof buf; i++) {
        buf[k++] = src[i];
        if (src[i] == '%' && src[i + 1] == '%')
            i++;
    }
    buf[k] = '\0';
    PyGILState_STATE gil = PyGILState_Ensure();
    if (dispatch != NULL) {
        PyObject *e = PyLong_FromVoidPtr(env);
        PyObject *c = PyUnicode_DecodeUTF8(category ? category : "", (Py_ssize_t)strlen(category ? category : ""), "replace");
        PyObject *m = PyUnicode_DecodeUTF8(buf, (Py_ssize_t)strlen(buf), "replace");
        PyObject *r = (e && c && m) ? PyObject_CallFunction(dispatch, "OiOO", e, (int)status, c, m) : NULL;
        Py_XDECREF(e); Py_XDECREF(c); Py_XDECREF(m); Py_XDECREF(r);
        if (r == NULL)
            PyErr_Clear();   /* a logger must not raise into the FMU */
    }
    PyGILState_Release(gil);
}

/* set_log_dispatch(callable) -> the address of the C logger to put in fmi2CallbackFunctions */
static PyObject *set_log_dispatch(PyObject *self, PyObject *callable)
{
    (void)self;
    if (!PyCallable_Check(callable)) {
        PyErr_SetString(PyExc_TypeError, "set_log_dispatch: a callable is required");
        return NULL;
    }
    Py_INCREF(callable);
    Py_XSETREF(dispatch, callable);
    return PyLong_FromVoidPtr((void *)logger);
}

static int addresses(PyObject *const *args, Py_ssize_t n, void **out)
{
    for (Py_ssize_t i = 0; i < n; i++) {
        out[i] = PyLong_AsVoidPtr(args[i]);
        if (out[i] == NULL && PyErr_Occurred())
            return 0;
    }
    return 1;
}

/* The leading (fn, component, vr, buffer, n) of set_real / get_real. */
static int port_args(PyObject *const *args, Py_ssize_t nargs, Py_ssize_t want, const char *usage,
                     void **a, Py_ssize_t *n)
{
    if (nargs != want) {
        PyErr_SetString(PyExc_TypeError, usage);
        return 0;
    }
    if (!addresses(args, 4, a))
        return 0;
    *n = PyLong_AsSsize_t(args[4]);
    return !(*n < 0 && PyErr_Occurred());
}

/* set_real(fn, component, vr, buffer, n, values) -> status: the n values (a sequence of floats)
 * are copied into buffer (n doubles), then fn(component, vr, n, buffer). */
static PyObject *set_real(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    void *a[4];
    Py_ssize_t n;
    if (!port_args(args, nargs, 6, "set_real(fn, component, vr, buffer, n, values)", a, &n))
        return NULL;
    PyObject *seq = PySequence_Fast(args[5], "values must be a sequence");
    if (seq == NULL)
        return NULL;
    if (PySequence_Fast_GET_SIZE(seq) != n) {
        PyErr_Format(PyExc_ValueError, "%zd values given for %zd value references",
                     PySequence_Fast_GET_SIZE(seq), n);
        Py_DECREF(seq);
        return NULL;
    }
    PyObject **items = PySequence_Fast_ITEMS(seq);
    fmi2Real *buf = (fmi2Real *)a[3];
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *x = items[i];
        double d = PyFloat_CheckExact(x) ? PyFloat_AS_DOUBLE(x) : PyFloat_AsDouble(x);
        if (d == -1.0 && PyErr_Occurred()) {
            Py_DECREF(seq);
            return NULL;
        }
        buf[i] = d;
    }
    Py_DECREF(seq);
    fmi2Status st = ((fmi2SetRealTYPE *)a[0])((fmi2Component)a[1], (const fmi2ValueReference *)a[2],
                                               (size_t)n, buf);
    return PyLong_FromLong((long)st);
}

/* get_real(fn, component, vr, buffer, n) -> list of n floats, or the status (an int) on failure. */
static PyObject *get_real(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    void *a[4];
    Py_ssize_t n;
    if (!port_args(args, nargs, 5, "get_real(fn, component, vr, buffer, n)", a, &n))
        return NULL;
    fmi2Real *buf = (fmi2Real *)a[3];
    fmi2Status st = ((fmi2GetRealTYPE *)a[0])((fmi2Component)a[1], (const fmi2ValueReference *)a[2],
                                               (size_t)n, buf);
    if (st > fmi2Warning)
        return PyLong_FromLong((long)st);
    PyObject *out = PyList_New(n);
    if (out == NULL)
        return NULL;
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *f = PyFloat_FromDouble(buf[i]);
        if (f == NULL) {
            Py_DECREF(out);
            return NULL;
        }
        PyList_SET_ITEM(out, i, f);
    }
    return out;
}

/* do_step(fn, component, t, h, no_set_prior) -> status */
static PyObject *do_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    void *a[2];
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError, "do_step(fn, component, t, h, no_set_prior)");
        return NULL;
    }
    if (!addresses(args, 2, a))
        return NULL;
    double t = PyFloat_AsDouble(args[2]), h = PyFloat_AsDouble(args[3]);
    int no_prior = PyObject_IsTrue(args[4]);
    if (PyErr_Occurred())
        return NULL;
    fmi2Status st;
    Py_BEGIN_ALLOW_THREADS
    st = ((fmi2DoStepTYPE *)a[0])((fmi2Component)a[1], t, h, no_prior ? fmi2True : fmi2False);
    Py_END_ALLOW_THREADS
    return PyLong_FromLong((long)st);
}

/* put_row(owner, base, nrows, ncols, row, t, values): the recorder's row ``row`` of a chunk of
 * nrows x ncols doubles at address base (owned by ``owner``, the chunk array the caller keeps) set
 * to t followed by the ncols - 1 values (a list or tuple of floats). */
static PyObject *put_row(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 7) {
        PyErr_SetString(PyExc_TypeError, "put_row(owner, base, nrows, ncols, row, t, values)");
        return NULL;
    }
    double *base = (double *)PyLong_AsVoidPtr(args[1]);
    Py_ssize_t nrows = PyLong_AsSsize_t(args[2]), ncols = PyLong_AsSsize_t(args[3]);
    Py_ssize_t row = PyLong_AsSsize_t(args[4]);
    double t = PyFloat_AsDouble(args[5]);
    if (PyErr_Occurred())
        return NULL;
    if (row < 0 || row >= nrows) {
        PyErr_SetString(PyExc_IndexError, "put_row: row outside the chunk");
        return NULL;
    }
    PyObject *seq = args[6];
    if (!PyList_Check(seq) && !PyTuple_Check(seq)) {
        PyErr_SetString(PyExc_TypeError, "put_row: values must be a list or a tuple");
        return NULL;
    }
    if (PySequence_Fast_GET_SIZE(seq) != ncols - 1) {
        PyErr_Format(PyExc_ValueError, "put_row: %zd values for %zd columns",
                     PySequence_Fast_GET_SIZE(seq), ncols - 1);
        return NULL;
    }
    PyObject **items = PySequence_Fast_ITEMS(seq);
    double *dst = base + row * ncols;
    dst[0] = t;
    for (Py_ssize_t i = 0; i < ncols - 1; i++) {
        PyObject *x = items[i];
        double d = PyFloat_CheckExact(x) ? PyFloat_AS_DOUBLE(x) : PyFloat_AsDouble(x);
        if (d == -1.0 && PyErr_Occurred())
            return NULL;
        dst[i + 1] = d;
    }
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"set_real", (PyCFunction)(void (*)(void))set_real, METH_FASTCALL, "fmi2SetReal from a sequence"},
    {"get_real", (PyCFunction)(void (*)(void))get_real, METH_FASTCALL, "fmi2GetReal into a list"},
    {"do_step", (PyCFunction)(void (*)(void))do_step, METH_FASTCALL, "fmi2DoStep, GIL released"},
    {"set_log_dispatch", set_log_dispatch, METH_O, "route FMU log messages; returns the logger's address"},
    {"put_row", (PyCFunction)(void (*)(void))put_row, METH_FASTCALL, "the recorder's row from a sequence"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "cosim_fmi2_call",
                                    "The master's hot FMI 2.0 calls from C.", -1, methods,
                                    NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit_cosim_fmi2_call(void) { return PyModule_Create(&module); }
