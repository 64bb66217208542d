/* cosim_controller_step: the controller's step (controller.block.ControllerBlock.step on its
 * compiled inner sample) in one C call.
 *
 * A step is a fixed sequence per inner sample on the grid t0 + k T_in within it: at every N-th a
 * planner sample first, then the port inputs and the time since the planner sample into the
 * compiled law's input, the law, its carried state back into its input, its outputs into the
 * block's values, the barrier margin's minimum, the sample count. Here the same sequence runs on
 * the same objects, read and written as the Python reads and writes them (in their instance
 * dicts: the plan's builder checks that no class of theirs defines one of these names as a
 * descriptor), so that both paths leave the controller in the same state bit for bit
 * (tests/controller/test_native_step.py). The planner sample is the block's own Python method,
 * called from here: its switching logic has that one definition.
 *
 * step(plan, block, t, h) returns False, having changed nothing, where an input is not a float;
 * the Python step then runs as it would without this module.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <math.h>
#include <string.h>

#define BLOCK_STEP_PLAN "cosim_controller_step.plan"
#include "block_step.h"
#include "list_float.h"

enum { A_values, A_st, A_Tin, A_t0, A_N, A_T, A_k, A_kp, A_t_k, A_margin_min, A_planner_sample, N_ATTR };
static const char *ATTR_NAMES[N_ATTR] = {"values", "_st", "_Tin", "_t0", "_N", "_T", "k", "kp", "t_k",
                                         "margin_min", "_planner_sample"};
static PyObject *ATTR[N_ATTR];

typedef struct {
    StepCount count;                   /* first: block_step.h reads it */
    Law law;
    Py_ssize_t (*carry)[3], n_carry;   /* y[a:b] -> x[c:] */
    Py_ssize_t (*runs)[3], n_runs;     /* y[a:b] -> values[d:] */
    Py_ssize_t *inputs, n_inputs;      /* the values read into x[0:n_inputs], then dt */
    Py_ssize_t i_margin, n_values;
    PyObject *owner;                   /* the law's buffers' owner, kept alive */
} Plan;

static void plan_free(PyObject *capsule)
{
    Plan *p = PyCapsule_GetPointer(capsule, BLOCK_STEP_PLAN);
    if (p == NULL)
        return;
    Py_XDECREF(p->owner);
    free(p->carry);
    free(p->runs);
    free(p->inputs);
    free(p);
}

/* plan(owner, law, carry, runs, inputs, margin, n_values) -> capsule
 * law: (law, arg, res, iw, w, x, nx, y, ny) as ints; carry: ((y_from, y_to, x_at), ...); runs:
 * ((to, y_from, y_to), ...); inputs: the value indices read into the law's input before dt;
 * margin: blf.margin's index in the values; n_values: their number. */
static PyObject *plan(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 7) {
        PyErr_SetString(PyExc_TypeError, "plan(owner, law, carry, runs, inputs, margin, n_values)");
        return NULL;
    }
    PyObject *capsule;
    Plan *p = plan_new(sizeof(Plan), plan_free, &capsule);
    if (p == NULL)
        return NULL;
    Py_INCREF(args[0]);
    p->owner = args[0];
    Py_ssize_t *carry, *runs;
    if (!law_from(args[1], &p->law) || !int_rows(args[2], 3, &carry, &p->n_carry))
        goto fail;
    p->carry = (Py_ssize_t(*)[3])carry;
    if (!int_rows(args[3], 3, &runs, &p->n_runs))
        goto fail;
    p->runs = (Py_ssize_t(*)[3])runs;
    if (!int_rows(args[4], 1, &p->inputs, &p->n_inputs))
        goto fail;
    p->i_margin = PyLong_AsSsize_t(args[5]);
    p->n_values = PyLong_AsSsize_t(args[6]);
    if (PyErr_Occurred())
        goto fail;
    int ok = p->n_inputs + 1 <= p->law.nx && p->i_margin >= 0 && p->i_margin < p->n_values
             && law_ranges_fit(&p->law, (const Py_ssize_t(*)[3])p->carry, p->n_carry,
                               (const Py_ssize_t(*)[3])p->runs, p->n_runs, p->n_values);
    for (Py_ssize_t i = 0; ok && i < p->n_inputs; i++)
        ok = p->inputs[i] >= 0 && p->inputs[i] < p->n_values;
    if (!ok) {
        PyErr_SetString(PyExc_ValueError, "plan: a range outside the law's buffers or the values");
        goto fail;
    }
    return capsule;
fail:
    Py_DECREF(capsule);
    return NULL;
}

/* an int in dict d: 1 and *v, 0 if it is missing or not an int, -1 on an exception */
static int get_int(PyObject *d, int a, long long *v)
{
    PyObject *f = PyDict_GetItemWithError(d, ATTR[a]);
    if (f == NULL)
        return PyErr_Occurred() ? -1 : 0;
    if (!PyLong_CheckExact(f))
        return 0;
    *v = PyLong_AsLongLong(f);
    return (*v == -1 && PyErr_Occurred()) ? -1 : 1;
}

static int set_int(PyObject *d, int a, long long v)
{
    PyObject *o = PyLong_FromLongLong(v);
    if (o == NULL)
        return -1;
    int r = PyDict_SetItem(d, ATTR[a], o);
    Py_DECREF(o);
    return r;
}

#define CHECK(c) do { int c_ = (c); if (c_ < 0) goto error; if (!c_) goto out; } while (0)

/* step(plan, block, t, h) -> True (the step's samples are done) or False (nothing changed:
 * the Python does the step) */
static PyObject *step(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 4) {
        PyErr_SetString(PyExc_TypeError, "step(plan, block, t, h)");
        return NULL;
    }
    Plan *p = PyCapsule_GetPointer(args[0], BLOCK_STEP_PLAN);
    if (p == NULL)
        return NULL;
    double t = PyFloat_AsDouble(args[2]);
    if (t == -1.0 && PyErr_Occurred())
        return NULL;
    int done = 0, held = 0;
    PyObject *bd = NULL, *sd = NULL, *st = NULL, *values = NULL;
    double Tin, t0, T, t_k, margin_min;
    long long N, k, kp;

    /* what the step reads, before anything is written */
    if ((bd = PyObject_GenericGetDict(args[1], NULL)) == NULL)
        goto error;
    values = PyDict_GetItemWithError(bd, ATTR[A_values]);
    st = values == NULL ? NULL : PyDict_GetItemWithError(bd, ATTR[A_st]);
    if (st == NULL) {
        if (PyErr_Occurred())
            goto error;
        goto out;
    }
    Py_INCREF(values);      /* held across the planner sample's Python */
    Py_INCREF(st);
    held = 1;
    if (!PyList_CheckExact(values) || PyList_GET_SIZE(values) != p->n_values)
        goto out;
    if ((sd = PyObject_GenericGetDict(st, NULL)) == NULL)
        goto error;
    CHECK(dict_float(bd, ATTR[A_Tin], &Tin));
    CHECK(dict_float(bd, ATTR[A_t0], &t0));
    CHECK(get_int(bd, A_N, &N));
    CHECK(get_int(sd, A_k, &k));
    CHECK(get_int(sd, A_kp, &kp));
    CHECK(dict_float(bd, ATTR[A_T], &T));
    CHECK(dict_float(sd, ATTR[A_t_k], &t_k));
    CHECK(dict_float(sd, ATTR[A_margin_min], &margin_min));
    if (N < 1)
        goto out;
    double t_end = t + 1e-9 * Tin;
    for (Py_ssize_t i = 0; i < p->n_inputs; i++)
        if (!PyFloat_CheckExact(PyList_GET_ITEM(values, p->inputs[i])))
            goto out;

    /* the samples, as the Python takes them */
    for (; t0 + (double)k * Tin <= t_end; k++) {
        if (k % N == 0) {        /* a planner sample: the block's Python (its one definition) */
            PyObject *tk = PyFloat_FromDouble(t0 + (double)kp * T);
            if (tk == NULL)
                goto error;
            PyObject *r = PyObject_CallMethodOneArg(args[1], ATTR[A_planner_sample], tk);
            Py_DECREF(tk);
            if (r == NULL)
                goto error;
            Py_DECREF(r);
            /* st.kp += 1, and what the sample wrote that the inner samples read */
            int got = get_int(sd, A_kp, &kp);
            if (got <= 0) {
                if (got == 0)
                    PyErr_SetString(PyExc_TypeError, "controller state: kp is not an int");
                goto error;
            }
            if (set_int(sd, A_kp, ++kp) < 0 || dict_float(sd, ATTR[A_t_k], &t_k) <= 0
                || dict_float(sd, ATTR[A_margin_min], &margin_min) <= 0) {
                if (!PyErr_Occurred())
                    PyErr_SetString(PyExc_TypeError, "controller state: t_k or margin_min is not a float");
                goto error;
            }
        }
        double tj = t0 + (double)k * Tin, t1 = clock_start(&p->count);
        double *x = p->law.x, *y = p->law.y;
        for (Py_ssize_t i = 0; i < p->n_inputs; i++) {
            PyObject *o = PyList_GET_ITEM(values, p->inputs[i]);
            if ((x[i] = PyFloat_AsDouble(o)) == -1.0 && PyErr_Occurred())
                goto error;
        }
        x[p->n_inputs] = tj - t_k;
        if (law_eval(&p->law) != 0) {
            PyErr_SetString(PyExc_RuntimeError, "compiled inner sample: evaluation failed");
            goto error;
        }
        law_carry(&p->law, (const Py_ssize_t(*)[3])p->carry, p->n_carry);
        for (Py_ssize_t i = 0; i < p->n_runs; i++)
            for (Py_ssize_t j = p->runs[i][1]; j < p->runs[i][2]; j++)
                if (list_put_float(values, p->runs[i][0] + j - p->runs[i][1], y[j]) < 0)
                    goto error;
        clock_stop(&p->count, t1);
        PyObject *marg = PyList_GET_ITEM(values, p->i_margin);
        double m = PyFloat_AsDouble(marg);
        if (m == -1.0 && PyErr_Occurred())
            goto error;
        if (m < margin_min) {
            margin_min = m;
            if (PyDict_SetItem(sd, ATTR[A_margin_min], marg) < 0)
                goto error;
        }
        if (set_int(sd, A_k, k + 1) < 0)
            goto error;
        p->count.taken++;
    }
    done = 1;
out:
    Py_XDECREF(bd);
    Py_XDECREF(sd);
    if (held) {
        Py_DECREF(values);
        Py_DECREF(st);
    }
    return PyBool_FromLong(done);
error:
    Py_XDECREF(bd);
    Py_XDECREF(sd);
    if (held) {
        Py_DECREF(values);
        Py_DECREF(st);
    }
    return NULL;
}

static PyMethodDef methods[] = {
    {"plan", (PyCFunction)(void (*)(void))plan, METH_FASTCALL, "a controller's compiled inner sample and layout"},
    {"step", (PyCFunction)(void (*)(void))step, METH_FASTCALL,
     "one step's samples, or False where the Python must take the step"},
    BLOCK_STEP_METHODS,
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "cosim_controller_step",
                                    "The controller's inner samples of a step in C.", -1, methods,
                                    NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit_cosim_controller_step(void)
{
    /* A_planner_sample, the last, is a method: looked up on the block */
    PyObject *m = PyModule_Create(&module);
    if (m != NULL && !intern_names(m, ATTR_NAMES, ATTR, N_ATTR, A_planner_sample))
        Py_CLEAR(m);
    return m;
}
