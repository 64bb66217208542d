/* What plant_step.c and controller_step.c share: a block's step in C on its compiled laws.
 *
 * A step module's plan is a capsule named BLOCK_STEP_PLAN (defined before this header is
 * included) whose struct starts with a StepCount: the steps the plan took and the clock of its
 * laws, which a benchmark's breakdown switches on. The module's taken, timing and law_time read
 * and set it (BLOCK_STEP_METHODS). The laws are called through their buffers' addresses
 * (cosim.codegen.FastFunction.native_buffers). The objects a step reads and writes are read and
 * written in their instance dicts: a module interns its names and exports those it looks up there
 * as INSTANCE_ATTRIBUTES, which the plan's builder checks no class of the objects defines. */
#ifndef COSIM_BLOCK_STEP_H
#define COSIM_BLOCK_STEP_H

#include <Python.h>

#include <stdlib.h>
#include <time.h>

#include "law_eval.h"

#ifndef BLOCK_STEP_PLAN
#error "define BLOCK_STEP_PLAN (the plan capsule's name) before including block_step.h"
#endif

/* a compiled law: its entry point and buffers */
typedef struct {
    casadi_law fn;
    const double **arg;
    double **res;
    long long *iw;
    double *w, *x, *y;
    Py_ssize_t nx, ny;
} Law;

/* (law, arg, res, iw, w, x, nx, y, ny) as ints into law: 1, or 0 with an exception set */
static int law_from(PyObject *t, Law *law)
{
    if (!PyTuple_Check(t) || PyTuple_GET_SIZE(t) != 9) {
        PyErr_SetString(PyExc_TypeError, "a law: (law, arg, res, iw, w, x, nx, y, ny) expected");
        return 0;
    }
    law->fn = (casadi_law)PyLong_AsVoidPtr(PyTuple_GET_ITEM(t, 0));
    law->arg = (const double **)PyLong_AsVoidPtr(PyTuple_GET_ITEM(t, 1));
    law->res = (double **)PyLong_AsVoidPtr(PyTuple_GET_ITEM(t, 2));
    law->iw = (long long *)PyLong_AsVoidPtr(PyTuple_GET_ITEM(t, 3));
    law->w = (double *)PyLong_AsVoidPtr(PyTuple_GET_ITEM(t, 4));
    law->x = (double *)PyLong_AsVoidPtr(PyTuple_GET_ITEM(t, 5));
    law->nx = PyLong_AsSsize_t(PyTuple_GET_ITEM(t, 6));
    law->y = (double *)PyLong_AsVoidPtr(PyTuple_GET_ITEM(t, 7));
    law->ny = PyLong_AsSsize_t(PyTuple_GET_ITEM(t, 8));
    return !PyErr_Occurred();
}

static inline int law_eval(const Law *law)
{
    return law->fn(law->arg, law->res, law->iw, law->w, 0);
}

/* y[a:b] -> x[c:] for each (a, b, c) of carry (ranges checked at the plan) */
static inline void law_carry(const Law *law, const Py_ssize_t (*carry)[3], Py_ssize_t n)
{
    for (Py_ssize_t i = 0; i < n; i++)
        memmove(law->x + carry[i][2], law->y + carry[i][0],
                (size_t)(carry[i][1] - carry[i][0]) * sizeof(double));
}

/* the carry (y_from, y_to, x_at) and runs (to, y_from, y_to) within the law's buffers and n
 * values: 1, or 0 */
static int law_ranges_fit(const Law *law, const Py_ssize_t (*carry)[3], Py_ssize_t n_carry,
                          const Py_ssize_t (*runs)[3], Py_ssize_t n_runs, Py_ssize_t n_values)
{
    for (Py_ssize_t i = 0; i < n_carry; i++) {
        Py_ssize_t a = carry[i][0], b = carry[i][1], c = carry[i][2];
        if (!(a >= 0 && a <= b && b <= law->ny && c >= 0 && c + (b - a) <= law->nx))
            return 0;
    }
    for (Py_ssize_t i = 0; i < n_runs; i++) {
        Py_ssize_t d = runs[i][0], a = runs[i][1], b = runs[i][2];
        if (!(a >= 0 && a <= b && b <= law->ny && d >= 0 && d + (b - a) <= n_values))
            return 0;
    }
    return 1;
}

/* a tuple of ints (width 1) or of int tuples of ``width`` into a new array (free() it): 1, or 0
 * with an exception set */
static int int_rows(PyObject *t, int width, Py_ssize_t **out, Py_ssize_t *n)
{
    if (!PyTuple_Check(t)) {
        PyErr_SetString(PyExc_TypeError, "a tuple of ints expected");
        return 0;
    }
    *n = PyTuple_GET_SIZE(t);
    *out = calloc((size_t)(*n ? *n : 1) * (size_t)width, sizeof **out);
    if (*out == NULL) {
        PyErr_NoMemory();
        return 0;
    }
    for (Py_ssize_t i = 0; i < *n; i++) {
        PyObject *e = PyTuple_GET_ITEM(t, i);
        if (width == 1) {
            (*out)[i] = PyLong_AsSsize_t(e);
            continue;
        }
        if (!PyTuple_Check(e) || PyTuple_GET_SIZE(e) != width) {
            PyErr_Format(PyExc_TypeError, "a tuple of int %d-tuples expected", width);
            return 0;
        }
        for (int k = 0; k < width; k++)
            (*out)[i * width + k] = PyLong_AsSsize_t(PyTuple_GET_ITEM(e, k));
    }
    return !PyErr_Occurred();
}

/* a float in dict d: 1 and *v, 0 if it is missing or not a float, -1 on an exception */
static int dict_float(PyObject *d, PyObject *key, double *v)
{
    PyObject *f = PyDict_GetItemWithError(d, key);
    if (f == NULL)
        return PyErr_Occurred() ? -1 : 0;
    if (!PyFloat_Check(f))
        return 0;
    *v = PyFloat_AS_DOUBLE(f);
    return 1;
}

/* -- the plan's count and clock ------------------------------------------------------------ */

typedef struct {
    long long taken;     /* steps (or samples) done in C */
    int timed;           /* time the compiled laws (a benchmark's breakdown) */
    double law_s;        /* seconds in them while timed */
    long long law_n;     /* their calls while timed */
} StepCount;

static inline double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static inline double clock_start(const StepCount *c)
{
    return c->timed ? now_s() : 0.0;
}

static inline void clock_stop(StepCount *c, double t0)
{
    if (c->timed) {
        c->law_s += now_s() - t0;
        c->law_n++;
    }
}

/* a zeroed plan of ``size`` bytes (a struct that starts with a StepCount) in a new capsule
 * (*capsule) that ``destroy`` frees, or NULL with an exception set */
static void *plan_new(size_t size, PyCapsule_Destructor destroy, PyObject **capsule)
{
    void *p = calloc(1, size);
    if (p == NULL) {
        PyErr_NoMemory();
        return NULL;
    }
    *capsule = PyCapsule_New(p, BLOCK_STEP_PLAN, destroy);
    if (*capsule == NULL) {
        free(p);
        return NULL;
    }
    return p;
}

static StepCount *count_of(PyObject *capsule)
{
    return PyCapsule_GetPointer(capsule, BLOCK_STEP_PLAN);
}

/* taken(plan) -> the steps done in C */
static PyObject *plan_taken(PyObject *self, PyObject *capsule)
{
    (void)self;
    StepCount *c = count_of(capsule);
    return c == NULL ? NULL : PyLong_FromLongLong(c->taken);
}

/* timing(plan, on): time the compiled laws from now on (or not), from zero */
static PyObject *plan_timing(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "timing(plan, on)");
        return NULL;
    }
    StepCount *c = count_of(args[0]);
    int on = PyObject_IsTrue(args[1]);
    if (c == NULL || on < 0)
        return NULL;
    c->timed = on;
    c->law_s = 0.0;
    c->law_n = 0;
    Py_RETURN_NONE;
}

/* law_time(plan) -> (seconds, calls) in the compiled laws since timing(plan, True) */
static PyObject *plan_law_time(PyObject *self, PyObject *capsule)
{
    (void)self;
    StepCount *c = count_of(capsule);
    return c == NULL ? NULL : Py_BuildValue("(dL)", c->law_s, c->law_n);
}

#define BLOCK_STEP_METHODS \
    {"taken", (PyCFunction)plan_taken, METH_O, "the steps a plan has done in C"}, \
    {"timing", (PyCFunction)(void (*)(void))plan_timing, METH_FASTCALL, "time a plan's compiled laws"}, \
    {"law_time", (PyCFunction)plan_law_time, METH_O, "seconds and calls in a plan's compiled laws"}

/* -- names ----------------------------------------------------------------------------------- */

/* names[0:n] interned into out; then the module m gets INSTANCE_ATTRIBUTES, a tuple of the first
 * n_instance of them: 1, or 0 with an exception set */
static int intern_names(PyObject *m, const char **names, PyObject **out, int n, int n_instance)
{
    for (int i = 0; i < n; i++)
        if ((out[i] = PyUnicode_InternFromString(names[i])) == NULL)
            return 0;
    PyObject *t = PyTuple_New(n_instance);
    if (t == NULL)
        return 0;
    for (int i = 0; i < n_instance; i++) {
        Py_INCREF(out[i]);
        PyTuple_SET_ITEM(t, i, out[i]);
    }
    if (PyModule_AddObject(m, "INSTANCE_ATTRIBUTES", t) < 0) {
        Py_DECREF(t);
        return 0;
    }
    return 1;
}

#endif
