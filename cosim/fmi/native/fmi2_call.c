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
#include <stdint.h>
#include <string.h>

#include "fmi2Functions.h"
#include "block_do_step.h"
#include "list_float.h"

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

/* do_step(fn, component, t, h, no_set_prior[, in_python]) -> status; the GIL is released around
 * the call unless in_python: an FMU of the project's runtime (cosim_runs_in_callers_python) takes
 * it in each call itself */
static PyObject *do_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    void *a[2];
    if (nargs != 5 && nargs != 6) {
        PyErr_SetString(PyExc_TypeError, "do_step(fn, component, t, h, no_set_prior[, in_python])");
        return NULL;
    }
    if (!addresses(args, 2, a))
        return NULL;
    double t = PyFloat_AsDouble(args[2]), h = PyFloat_AsDouble(args[3]);
    int no_prior = PyObject_IsTrue(args[4]);
    if (PyErr_Occurred())
        return NULL;
    int held = nargs > 5 ? PyObject_IsTrue(args[5]) : 0;
    if (PyErr_Occurred())
        return NULL;
    fmi2Status st;
    if (held) {
        st = ((fmi2DoStepTYPE *)a[0])((fmi2Component)a[1], t, h, no_prior ? fmi2True : fmi2False);
    } else {
        Py_BEGIN_ALLOW_THREADS
        st = ((fmi2DoStepTYPE *)a[0])((fmi2Component)a[1], t, h, no_prior ? fmi2True : fmi2False);
        Py_END_ALLOW_THREADS
    }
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

/* put_inputs(values, runs, vals, n) -> bool: an in-process block's Real inputs written as
 * cosim.components.inprocess writes them in Python: every value as float(), their sum (sum() over
 * floats) not NaN and n values, then values[dst] = xs[a:b] for every (dst, a, b) of runs (dst a
 * slice of the list values, step 1). False, with nothing written, for a NaN or another count: the
 * caller then hands the values to the block's set_real. */
static PyObject *put_inputs(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 4 || !PyList_Check(args[0]) || !PyList_Check(args[1])) {
        PyErr_SetString(PyExc_TypeError, "put_inputs(values: list, runs: list, vals, n)");
        return NULL;
    }
    PyObject *values = args[0], *runs = args[1];
    Py_ssize_t n = PyLong_AsSsize_t(args[3]);
    if (n == -1 && PyErr_Occurred())
        return NULL;
    PyObject *seq = PySequence_Fast(args[2], "put_inputs: vals must be a sequence");
    if (seq == NULL)
        return NULL;
    Py_ssize_t m = PySequence_Fast_GET_SIZE(seq);
    PyObject **items = PySequence_Fast_ITEMS(seq), *stack[64];
    PyObject **xs = m <= 64 ? stack : PyMem_Malloc((size_t)m * sizeof(PyObject *));
    PyObject *result = NULL;
    Py_ssize_t done = 0;
    if (xs == NULL) {
        PyErr_NoMemory();
        goto out;
    }
    double sum = 0.0;
    for (; done < m; done++) {
        PyObject *x = items[done];
        if (PyFloat_CheckExact(x))
            Py_INCREF(x);
        else if ((x = PyNumber_Float(x)) == NULL)
            goto out;
        xs[done] = x;
        sum += PyFloat_AS_DOUBLE(x);
    }
    if (!(sum == sum) || m != n) {
        result = Py_False;
        Py_INCREF(result);
        goto out;
    }
    Py_ssize_t size = PyList_GET_SIZE(values), nr = PyList_GET_SIZE(runs);
    for (Py_ssize_t r = 0; r < nr; r++) {       /* checked before anything is written */
        PyObject *run = PyList_GET_ITEM(runs, r);
        Py_ssize_t start, stop, step, a, b;
        if (!PyTuple_Check(run) || PyTuple_GET_SIZE(run) != 3 || !PySlice_Check(PyTuple_GET_ITEM(run, 0))
            || PySlice_Unpack(PyTuple_GET_ITEM(run, 0), &start, &stop, &step) < 0
            || (a = PyLong_AsSsize_t(PyTuple_GET_ITEM(run, 1))) < 0
            || (b = PyLong_AsSsize_t(PyTuple_GET_ITEM(run, 2))) < 0) {
            if (!PyErr_Occurred())
                PyErr_SetString(PyExc_TypeError, "put_inputs: a run is (slice, a, b)");
            goto out;
        }
        if (step != 1 || start < 0 || stop - start != b - a || stop > size || b > m) {
            PyErr_SetString(PyExc_ValueError, "put_inputs: a run outside the values or the inputs");
            goto out;
        }
    }
    for (Py_ssize_t r = 0; r < nr; r++) {
        PyObject *run = PyList_GET_ITEM(runs, r);
        Py_ssize_t start, stop, step;
        PySlice_Unpack(PyTuple_GET_ITEM(run, 0), &start, &stop, &step);
        Py_ssize_t a = PyLong_AsSsize_t(PyTuple_GET_ITEM(run, 1));
        for (Py_ssize_t j = 0; j < stop - start; j++) {
            PyObject *old = PyList_GET_ITEM(values, start + j);
            Py_INCREF(xs[a + j]);
            PyList_SET_ITEM(values, start + j, xs[a + j]);
            Py_XDECREF(old);
        }
    }
    result = Py_True;
    Py_INCREF(result);
out:
    for (Py_ssize_t i = 0; i < done; i++)
        Py_DECREF(xs[i]);
    if (xs != stack)
        PyMem_Free(xs);
    Py_DECREF(seq);
    return result;
}

/* -- one in-process block's exchange in the fixed-step loop -----------------------------------
 * A block row (setReal's address 0) holds the cosim.block.Block object (borrowed: the loop's owner
 * keeps its component), its input indices into ``values`` with a buffer for the inputs and its
 * output indices. What cosim.master.fixed_step's exchange does for a BlockComponent: the inputs
 * from y as floats into block.values (put_inputs' write), block.do_step(t, h), the outputs read
 * back into y. Returns 0 stepped, 1 the inputs refused as put_inputs refuses them (a NaN among
 * them, an index beyond values), -1 with the Python exception set (values not a list: the
 * Block contract's list). */
static PyObject *s_values = NULL;

/* blk.values (a new reference), or NULL with an exception set: missing, or not a list */
static PyObject *block_values(PyObject *blk)
{
    PyObject *values = PyObject_GetAttr(blk, s_values);
    if (values != NULL && !PyList_Check(values)) {
        Py_DECREF(values);
        PyErr_SetString(PyExc_TypeError, "block values: a list expected");
        return NULL;
    }
    return values;
}

static int block_row(PyObject *blk, const long long *sl, long long n_in, double *in_buf,
                     const long long *in_idx, const long long *out_idx, long long n_out,
                     const double *y_in, double *y_out, double t, double hp, int *stepped)
{
    *stepped = 0;
    PyObject *values = block_values(blk);
    if (values == NULL)
        return -1;
    Py_ssize_t size = PyList_GET_SIZE(values);
    double sum = 0.0;
    for (long long j = 0; j < n_in; j++) {
        in_buf[j] = y_in[sl[j]];
        sum += in_buf[j];
        if (in_idx[j] < 0 || in_idx[j] >= size) {
            Py_DECREF(values);
            return 1;
        }
    }
    if (!(sum == sum)) {
        Py_DECREF(values);
        return 1;
    }
    for (long long j = 0; j < n_in; j++)
        if (list_put_float(values, (Py_ssize_t)in_idx[j], in_buf[j]) < 0) {
            Py_DECREF(values);
            return -1;
        }
    Py_DECREF(values);
    PyObject *tf = PyFloat_FromDouble(t);
    PyObject *hf = tf ? PyFloat_FromDouble(hp) : NULL;
    PyObject *r = hf ? call_do_step(blk, tf, hf) : NULL;
    Py_XDECREF(tf); Py_XDECREF(hf);
    if (r == NULL)
        return -1;
    Py_DECREF(r);
    *stepped = 1;
    values = block_values(blk);       /* a step may rebind it */
    if (values == NULL)
        return -1;
    size = PyList_GET_SIZE(values);
    for (long long j = 0; j < n_out; j++) {
        if (out_idx[j] < 0 || out_idx[j] >= size) {
            Py_DECREF(values);
            PyErr_SetString(PyExc_IndexError, "list index out of range");
            return -1;
        }
        double x = PyFloat_AsDouble(PyList_GET_ITEM(values, (Py_ssize_t)out_idx[j]));
        if (x == -1.0 && PyErr_Occurred()) {
            Py_DECREF(values);
            return -1;
        }
        y_out[j] = x;
    }
    Py_DECREF(values);
    return 0;
}

/* -- the fixed-step loop over FMU rows ---------------------------------------------------------
 * run_rows(owner, spec, t0, h, k_stop, n_total, every) -> code: the plain Gauss-Seidel exchange of
 * cosim.master.fixed_step (constant extrapolation, every due component an FMU on this call path)
 * for base steps k .. k_stop - 1, with the master's checks after each exchange and its recorder row.
 * ``spec`` is a tuple of addresses (int) of the caller's arrays (cosim/master/native_loop.py
 * builds them and ``owner`` keeps them alive):
 *   0 rows_ptr  (R x 8 uint64: setReal, getReal, doStep, component, in vr, in values, out vr, out values;
 *                a block row: 0, 0, 0, the block, in indices, in values, out indices, 0)
 *   1 rows_int  (R x 6 int64: n_in, first input slot in in_slots, n_out, a (y offset), m, flags:
 *                ROW_NO_SET_PRIOR, and ROW_IN_PYTHON for an FMU of the project's runtime, stepped
 *                with the GIL held as do_step's in_python)
 *   2 in_slots  (int64: the inputs' positions in y)
 *   3 due_off   (L + 1 int64), 4 due_rows (int64): rows due at k with k % L == i are
 *                due_rows[due_off[i] .. due_off[i + 1]]
 *   5 y         (N doubles: the master's signal vector), 6 n (N)
 *   7 lim_slot (int64), 8 lim_lo, 9 lim_hi (doubles: -inf / +inf for no bound), 10 n_limits
 *   11 rec_map (int64: y position of each recorded column), 12 rec_base, 13 rec_rows, 14 rec_cols
 *   15 t_last, 16 t_prev (R doubles), 17 counts (R int64: doStep calls)
 *   18 state (int64: [k, recorder row, rows recorded, failed row, failed call, status], in/out), 19 L
 * Codes: 0 reached k_stop; 1 an FMI call failed (state: row, call 0 set / 1 step / 2 get, status;
 * state k: the step); 2 the exchange of step k is done and the master must check it (a non-finite
 * sum of y or a safety limit crossed; not counted, not recorded); 3 the recorder's chunk is full
 * (after step k - 1's row). A block row's refused inputs are code 1 with call 0 and status -1. A
 * pending signal (Ctrl-C) raises with state k the steps done; an exception from a block raises
 * with state k, its row, the call (1 its do_step, 2 the outputs' read) and status -1. */
enum { ROW_NO_SET_PRIOR = 1, ROW_IN_PYTHON = 2 };

static PyObject *run_rows(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 7 || !PyTuple_Check(args[1]) || PyTuple_GET_SIZE(args[1]) != 20) {
        PyErr_SetString(PyExc_TypeError, "run_rows(owner, spec (20 addresses), t0, h, k_stop, n_total, every)");
        return NULL;
    }
    void *a[20];
    if (!addresses(PySequence_Fast_ITEMS(args[1]), 20, a))
        return NULL;
    double t0 = PyFloat_AsDouble(args[2]), h = PyFloat_AsDouble(args[3]);
    long long k_stop = PyLong_AsLongLong(args[4]), n_total = PyLong_AsLongLong(args[5]);
    long long every = PyLong_AsLongLong(args[6]);
    if (PyErr_Occurred())
        return NULL;
    const unsigned long long *rp = (const unsigned long long *)a[0];
    const long long *ri = (const long long *)a[1], *in_slots = (const long long *)a[2];
    const long long *due_off = (const long long *)a[3], *due_rows = (const long long *)a[4];
    double *y = (double *)a[5];
    long long n = (long long)(size_t)a[6], nl = (long long)(size_t)a[10];
    const long long *lim_slot = (const long long *)a[7];
    const double *lo = (const double *)a[8], *hi = (const double *)a[9];
    const long long *rec_map = (const long long *)a[11];
    double *rec = (double *)a[12];
    long long rec_rows = (long long)(size_t)a[13], rec_cols = (long long)(size_t)a[14];
    double *t_last = (double *)a[15], *t_prev = (double *)a[16];
    long long *counts = (long long *)a[17], *st = (long long *)a[18];
    long long L = (long long)(size_t)a[19];
    if (L < 1 || every < 1) {
        PyErr_SetString(PyExc_ValueError, "run_rows: period and record interval must be >= 1");
        return NULL;
    }
    if (s_values == NULL && (s_values = PyUnicode_InternFromString("values")) == NULL)
        return NULL;
    if (block_do_step_names() < 0)
        return NULL;
    for (long long k = st[0]; k < k_stop; k++) {
        if (PyErr_CheckSignals() != 0)
            return NULL;
        double t = t0 + (double)k * h;
        long long i = k % L;
        for (long long d = due_off[i]; d < due_off[i + 1]; d++) {
            long long r = due_rows[d];
            const unsigned long long *p = rp + 8 * r;
            const long long *q = ri + 6 * r;
            fmi2Component c = (fmi2Component)(uintptr_t)p[3];
            double hp = (double)q[4] * h;
            fmi2Status s;
            if (p[0] == 0) {        /* an in-process block */
                int stepped;
                int b = block_row((PyObject *)(uintptr_t)p[3], in_slots + q[1], q[0],
                                  (double *)(uintptr_t)p[5], (const long long *)(uintptr_t)p[4],
                                  (const long long *)(uintptr_t)p[6], q[2], y, y + q[3], t, hp, &stepped);
                if (b != 0) {
                    st[0] = k; st[3] = r; st[4] = b > 0 ? 0 : stepped ? 2 : 1; st[5] = -1;
                    if (stepped)
                        counts[r]++;
                    return b < 0 ? NULL : PyLong_FromLong(1);
                }
                counts[r]++;
                t_prev[r] = t_last[r];
                t_last[r] = t + hp;
                continue;
            }
            if (q[0] > 0) {
                fmi2Real *buf = (fmi2Real *)(uintptr_t)p[5];
                const long long *sl = in_slots + q[1];
                for (long long j = 0; j < q[0]; j++)
                    buf[j] = y[sl[j]];
                s = ((fmi2SetRealTYPE *)(uintptr_t)p[0])(c, (const fmi2ValueReference *)(uintptr_t)p[4],
                                                        (size_t)q[0], buf);
                if (s > fmi2Warning) {
                    st[0] = k; st[3] = r; st[4] = 0; st[5] = s;
                    return PyLong_FromLong(1);
                }
            }
            fmi2Boolean no_prior = q[5] & ROW_NO_SET_PRIOR ? fmi2True : fmi2False;
            if (q[5] & ROW_IN_PYTHON) {
                s = ((fmi2DoStepTYPE *)(uintptr_t)p[2])(c, t, hp, no_prior);
            } else {
                Py_BEGIN_ALLOW_THREADS
                s = ((fmi2DoStepTYPE *)(uintptr_t)p[2])(c, t, hp, no_prior);
                Py_END_ALLOW_THREADS
            }
            if (s > fmi2Warning) {
                st[0] = k; st[3] = r; st[4] = 1; st[5] = s;
                return PyLong_FromLong(1);
            }
            counts[r]++;
            if (q[2] > 0) {
                fmi2Real *buf = (fmi2Real *)(uintptr_t)p[7];
                s = ((fmi2GetRealTYPE *)(uintptr_t)p[1])(c, (const fmi2ValueReference *)(uintptr_t)p[6],
                                                        (size_t)q[2], buf);
                if (s > fmi2Warning) {
                    st[0] = k; st[3] = r; st[4] = 2; st[5] = s;
                    return PyLong_FromLong(1);
                }
                memcpy(y + q[3], buf, (size_t)q[2] * sizeof(double));
            }
            t_prev[r] = t_last[r];
            t_last[r] = t + hp;
        }
        /* the master's checks: the sum as Python's sum() over a list of floats, then the limits */
        double sum = 0.0;
        for (long long j = 0; j < n; j++)
            sum += y[j];
        int check = (sum - sum != 0.0);
        for (long long j = 0; j < nl && !check; j++) {
            double x = y[lim_slot[j]];
            check = x > hi[j] || x < lo[j];
        }
        if (check) {
            st[0] = k;
            return PyLong_FromLong(2);
        }
        long long k1 = k + 1;
        st[0] = k1;
        if (k1 % every == 0 || k1 == n_total) {
            double *dst = rec + st[1] * rec_cols;
            dst[0] = t0 + (double)k1 * h;
            for (long long j = 0; j < rec_cols - 1; j++)
                dst[j + 1] = y[rec_map[j]];
            st[2]++;
            if (++st[1] == rec_rows)
                return PyLong_FromLong(3);
        }
    }
    return PyLong_FromLong(0);
}

static int block_step_args(PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 3 || !PyFloat_Check(args[1]) || !PyFloat_Check(args[2])) {
        PyErr_SetString(PyExc_TypeError, "(block, t: float, h: float) expected");
        return -1;
    }
    return block_do_step_names();
}

/* block_step(block, t, h): what run_rows calls for a block row's step (block_do_step.h) */
static PyObject *block_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    return block_step_args(args, nargs) < 0 ? NULL : call_do_step(args[0], args[1], args[2]);
}

/* block_do_step(block, t, h): Block.do_step's body in C, whatever the block's class */
static PyObject *block_do_step_py(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    return block_step_args(args, nargs) < 0 ? NULL : block_do_step(args[0], args[1], args[2]);
}

static PyMethodDef methods[] = {
    {"block_step", (PyCFunction)(void (*)(void))block_step, METH_FASTCALL,
     "a block's do_step as run_rows calls it"},
    {"block_do_step", (PyCFunction)(void (*)(void))block_do_step_py, METH_FASTCALL,
     "Block.do_step's body in C"},
    {"set_real", (PyCFunction)(void (*)(void))set_real, METH_FASTCALL, "fmi2SetReal from a sequence"},
    {"get_real", (PyCFunction)(void (*)(void))get_real, METH_FASTCALL, "fmi2GetReal into a list"},
    {"do_step", (PyCFunction)(void (*)(void))do_step, METH_FASTCALL, "fmi2DoStep, GIL released"},
    {"set_log_dispatch", set_log_dispatch, METH_O, "route FMU log messages; returns the logger's address"},
    {"put_row", (PyCFunction)(void (*)(void))put_row, METH_FASTCALL, "the recorder's row from a sequence"},
    {"put_inputs", (PyCFunction)(void (*)(void))put_inputs, METH_FASTCALL,
     "an in-process block's Real inputs from a sequence"},
    {"run_rows", (PyCFunction)(void (*)(void))run_rows, METH_FASTCALL, "the plain fixed-step loop over FMU and block rows"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "cosim_fmi2_call",
                                    "The master's hot FMI 2.0 calls from C.", -1, methods,
                                    NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit_cosim_fmi2_call(void) { return PyModule_Create(&module); }
