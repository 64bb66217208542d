/* cosim_plant_step: the Panda plant's per-step path (plant.block.PandaPlant.step) in one C call.
 *
 * The Python step on the compiled laws is a fixed sequence: the torque law, the joint load into
 * Exudyn, one SolveSteps, GetSystemState, the step kernel, and the bookkeeping of what one step
 * hands the next (the guard's last torques, the robot rates' last sample, the sensor's random
 * stream, offsets and filter, the mid-step contact load). Here the same sequence runs on the same
 * objects, read and written as the Python reads and writes them, so that both paths leave the
 * plant in the same state bit for bit (tests/plant/test_native_step.py).
 *
 * step(plan, block, t, h) returns False, having changed nothing, wherever the step is not the
 * plain one: a first step or one after a restore, another step size, a torque clip or breach, a
 * non-finite torque, a breath or a block of the sensor's random numbers that starts within the
 * step. The Python step then runs as it would without this module. A breached state after the
 * step and a failed Exudyn step call the block's and the solver's Python (_breached,
 * step_failed), which raise the same errors as the Python step.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <math.h>
#include <string.h>

#define BLOCK_STEP_PLAN "cosim_plant_step.plan"
#include "block_step.h"
#include "list_float.h"

/* the attributes the step reads and writes, interned at import */
enum {
    A_values, A_carried, A_guard, A_prev, A_saturated, A_time_saturated, A_model, A_mid, A_rates,
    A_in_x, A_t_last, A_cycle, A_tau_last, A_period, A_t_prev, A_solver, A_h, A_solve, A_mbs,
    A_sim, A_get_sys, A_breathing, A_breath, A_on, A_starts, A_sensor, A_active, A_k, A_buf,
    A_drift_rate, A_sqrt_h, A_noise_std, A_alpha, A_started, A_offset, A_out, A_substep, A_t_end,
    A_tau, A_tau_c, A_contact_on, A_dirty, A_fresh, A_set_joint_load, A_omega, A_com_velocity,
    A_end_state, A_breached, A_step_failed, N_ATTR
};
static const char *ATTR_NAMES[N_ATTR] = {
    "values", "_carried", "guard", "prev", "saturated", "time_saturated", "model", "_mid", "rates",
    "_in_x", "_t_last", "_cycle", "_tau_last", "period", "_t_prev", "solver", "_h", "_solve", "mbs",
    "sim", "_get_sys", "breathing", "_breath", "on", "_starts", "sensor", "active", "_k", "_buf",
    "drift_rate", "_sqrt_h", "noise_std", "_alpha", "started", "offset", "out", "substep", "_t_end",
    "_tau", "_tau_c", "contact_on", "_dirty", "_fresh", "set_joint_load", "_omega", "_com_velocity",
    "_end_state", "_breached", "step_failed"};
static PyObject *ATTR[N_ATTR];

/* the step kernel's inputs written per step, from its input's start: q, qd, the surface at the
 * mid-step, hh, h, the surface at the step's end, the sensor's 12 normals, drift, 2 noise
 * deviations, filter factor, first, the applied torques, the time since the rates' last sample */
#define KERNEL_STEP_INPUTS 45
/* the torque law: tau, the reference torques, the period, the contact load -> applied (7),
 * utilisation (7), acted, applied + load (7) */
#define TORQUE_INPUTS 22
#define TORQUE_OUTPUTS 22

typedef struct {
    StepCount count;                   /* first: block_step.h reads it */
    Law torque, kernel;
    Py_ssize_t (*carry)[3], n_carry;   /* kernel y[a:b] -> x[c:] */
    Py_ssize_t (*runs)[3], n_runs;     /* kernel y[a:b] -> values[d:] */
    Py_ssize_t lo;                     /* the read-back part's start in the kernel's output */
    Py_ssize_t i_tau, i_applied, i_util, i_saturated, i_time_saturated, n_values;
    /* inside the read-back part */
    Py_ssize_t rb_load, rb_breach, rb_offset, rb_omega, rb_com, rb_filtered;
    PyObject *owners;                  /* the laws' buffers' owners, kept alive */
    PyObject *load;                    /* the joint-load list handed to Exudyn (joint_load) */
} Plan;

static void plan_free(PyObject *capsule)
{
    Plan *p = PyCapsule_GetPointer(capsule, BLOCK_STEP_PLAN);
    if (p == NULL)
        return;
    Py_XDECREF(p->owners);
    Py_XDECREF(p->load);
    free(p->carry);
    free(p->runs);
    free(p);
}

/* plan(owners, torque_law, kernel, carry, runs, lo, indices, read_back) -> capsule
 * torque_law, kernel: (law, arg, res, iw, w, x, nx, y, ny); carry: ((y_from, y_to, x_at), ...);
 * runs: ((to, y_from, y_to), ...); lo: the kernel's read-back start; indices: (tau, applied,
 * utilisation, saturated, time_saturated, len(values)) in the block's values; read_back: (load,
 * breach, offset, omega, com_velocity, filtered) inside the read-back part. */
static PyObject *plan(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 8) {
        PyErr_SetString(PyExc_TypeError, "plan(owners, torque_law, kernel, carry, runs, lo, indices, read_back)");
        return NULL;
    }
    PyObject *capsule;
    Plan *p = plan_new(sizeof(Plan), plan_free, &capsule);
    if (p == NULL)
        return NULL;
    Py_INCREF(args[0]);
    p->owners = args[0];
    Py_ssize_t *carry, *runs;
    if (!law_from(args[1], &p->torque) || !law_from(args[2], &p->kernel)
        || !int_rows(args[3], 3, &carry, &p->n_carry))
        goto fail;
    p->carry = (Py_ssize_t(*)[3])carry;
    if (!int_rows(args[4], 3, &runs, &p->n_runs))
        goto fail;
    p->runs = (Py_ssize_t(*)[3])runs;
    p->lo = PyLong_AsSsize_t(args[5]);
    PyObject *ix = args[6], *rb = args[7];
    if (!PyTuple_Check(ix) || PyTuple_GET_SIZE(ix) != 6 || !PyTuple_Check(rb) || PyTuple_GET_SIZE(rb) != 6) {
        PyErr_SetString(PyExc_TypeError, "indices and read_back: 6 ints each");
        goto fail;
    }
    Py_ssize_t *ixs[6] = {&p->i_tau, &p->i_applied, &p->i_util, &p->i_saturated,
                          &p->i_time_saturated, &p->n_values};
    Py_ssize_t *rbs[6] = {&p->rb_load, &p->rb_breach, &p->rb_offset, &p->rb_omega, &p->rb_com,
                          &p->rb_filtered};
    for (int i = 0; i < 6; i++) {
        *ixs[i] = PyLong_AsSsize_t(PyTuple_GET_ITEM(ix, i));
        *rbs[i] = PyLong_AsSsize_t(PyTuple_GET_ITEM(rb, i));
    }
    if (PyErr_Occurred())
        goto fail;
    /* every range within its buffer, checked once */
    int ok = p->torque.nx >= TORQUE_INPUTS && p->torque.ny >= TORQUE_OUTPUTS
             && p->kernel.nx >= KERNEL_STEP_INPUTS && p->lo >= 0
             && p->lo + p->rb_breach < p->kernel.ny && p->lo + p->rb_load + 7 <= p->kernel.ny
             && p->lo + p->rb_offset + 6 <= p->kernel.ny && p->lo + p->rb_omega + 3 <= p->kernel.ny
             && p->lo + p->rb_com + 3 <= p->kernel.ny && p->lo + p->rb_filtered + 6 <= p->kernel.ny;
    Py_ssize_t top[3] = {p->i_tau + 7, p->i_applied + 7, p->i_util + 7};
    for (int i = 0; i < 3; i++)
        ok = ok && top[i] <= p->n_values;
    ok = ok && p->i_saturated < p->n_values && p->i_time_saturated < p->n_values
         && p->i_tau >= 0 && p->i_applied >= 0 && p->i_util >= 0 && p->i_saturated >= 0
         && p->i_time_saturated >= 0;
    ok = ok && law_ranges_fit(&p->kernel, (const Py_ssize_t(*)[3])p->carry, p->n_carry,
                              (const Py_ssize_t(*)[3])p->runs, p->n_runs, p->n_values);
    if (!ok) {
        PyErr_SetString(PyExc_ValueError, "plan: a range outside the laws' buffers or the values");
        goto fail;
    }
    return capsule;
fail:
    Py_DECREF(capsule);
    return NULL;
}

/* -- reading and writing Python objects ------------------------------------------------------ */

/* the references a step holds, released at its end */
#define MAX_HELD 64
typedef struct {
    PyObject *o[MAX_HELD];
    int n;
} Held;

static PyObject *hold(Held *held, PyObject *o)
{
    if (o == NULL)
        return NULL;
    if (held->n == MAX_HELD) {     /* more than the step takes: a bug here, not a bad input */
        Py_DECREF(o);
        PyErr_SetString(PyExc_SystemError, "cosim_plant_step: too many references held");
        return NULL;
    }
    held->o[held->n++] = o;
    return o;
}

static void release(Held *held)
{
    while (held->n > 0)
        Py_DECREF(held->o[--held->n]);
}

/* The objects' attributes are read and written in their instance dicts (the plan's builder checks
 * that no class of theirs defines one of these names, so the dict is where each lives): a dict
 * lookup with an interned key, where PyObject_GetAttr would look the name up in the type first. */

/* o.__dict__, held */
static PyObject *dict_of(Held *held, PyObject *o)
{
    return hold(held, PyObject_GenericGetDict(o, NULL));
}

/* d[name], held; NULL without an exception where it is missing */
static PyObject *get(Held *held, PyObject *d, int a)
{
    PyObject *v = PyDict_GetItemWithError(d, ATTR[a]);
    if (v == NULL)
        return NULL;
    Py_INCREF(v);
    return hold(held, v);
}

/* a truth attribute: 1 or 0, 0 if it is missing, -1 on an exception */
static int get_true(PyObject *d, int a)
{
    PyObject *f = PyDict_GetItemWithError(d, ATTR[a]);
    if (f == NULL)
        return PyErr_Occurred() ? -1 : 0;
    return PyObject_IsTrue(f);
}

static int set(PyObject *d, int a, PyObject *v)
{
    return PyDict_SetItem(d, ATTR[a], v);
}

/* set, stealing v (NULL: the exception that made it) */
static int set_new(PyObject *d, int a, PyObject *v)
{
    if (v == NULL)
        return -1;
    int r = PyDict_SetItem(d, ATTR[a], v);
    Py_DECREF(v);
    return r;
}

static int set_float(PyObject *d, int a, double v)
{
    return set_new(d, a, PyFloat_FromDouble(v));
}

/* n floats of an exact list or tuple into out: 1, or 0 if it is not one of n floats (or their
 * subclasses, a NumPy float64 among them) */
static int floats_of(PyObject *s, double *out, Py_ssize_t n)
{
    if (!(PyList_CheckExact(s) || PyTuple_CheckExact(s)) || PySequence_Fast_GET_SIZE(s) != n)
        return 0;
    PyObject **items = PySequence_Fast_ITEMS(s);
    for (Py_ssize_t i = 0; i < n; i++) {
        if (!PyFloat_Check(items[i]))      /* a NumPy float64 too */
            return 0;
        out[i] = PyFloat_AS_DOUBLE(items[i]);
    }
    return 1;
}

/* the 12 standard normals of the sensor's step at k of its block (a float64 vector): 1 and w, or 0
 * where the block is not such a vector or does not hold them (a new block is the Python's) */
static int normals_at(PyObject *block, Py_ssize_t k, double *w)
{
    Py_buffer v;
    if (PyList_Check(block) || PyObject_GetBuffer(block, &v, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) {
        PyErr_Clear();
        return 0;
    }
    int ok = v.ndim == 1 && v.itemsize == sizeof(double) && v.format != NULL
             && strcmp(v.format, "d") == 0 && k >= 0 && (k + 12) * (Py_ssize_t)sizeof(double) <= v.len;
    if (ok)
        memcpy(w, (const char *)v.buf + k * sizeof(double), 12 * sizeof(double));
    PyBuffer_Release(&v);
    return ok;
}

static PyObject *list_of(const double *v, Py_ssize_t n)
{
    PyObject *l = PyList_New(n);
    if (l == NULL)
        return NULL;
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *f = PyFloat_FromDouble(v[i]);
        if (f == NULL) {
            Py_DECREF(l);
            return NULL;
        }
        PyList_SET_ITEM(l, i, f);
    }
    return l;
}

/* the list of the 7 joint loads v (N m) for SetObjectParameter, a new reference: the plan's own
 * list rewritten in place where nothing else holds it (Exudyn reads it in the call and keeps
 * none), else a new one, which the plan keeps from then on */
static PyObject *joint_load(Plan *p, const double *v)
{
    if (p->load != NULL && Py_REFCNT(p->load) == 1) {
        for (Py_ssize_t i = 0; i < 7; i++)
            if (list_put_float(p->load, i, v[i]) < 0)
                return NULL;
    } else {
        PyObject *l = list_of(v, 7);
        if (l == NULL)
            return NULL;
        Py_XSETREF(p->load, l);
    }
    Py_INCREF(p->load);
    return p->load;
}

/* d[name] = a list of the n floats v. The list there is rewritten in place where the dict alone
 * holds it (and each float where the list alone holds it, list_float.h): nothing else can see the
 * change. A list held elsewhere too (a Python step's local, the model's contact load) is
 * replaced. */
static int set_list(PyObject *d, int a, const double *v, Py_ssize_t n)
{
    PyObject *o = PyDict_GetItemWithError(d, ATTR[a]);
    if (o != NULL && PyList_CheckExact(o) && Py_REFCNT(o) == 1 && PyList_GET_SIZE(o) == n) {
        for (Py_ssize_t i = 0; i < n; i++)
            if (list_put_float(o, i, v[i]) < 0)
                return -1;
        return 0;
    }
    if (o == NULL && PyErr_Occurred())
        return -1;
    return set_new(d, a, list_of(v, n));
}

static PyObject *tuple_of(const double *v, Py_ssize_t n)
{
    PyObject *t = PyTuple_New(n);
    if (t == NULL)
        return NULL;
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *f = PyFloat_FromDouble(v[i]);
        if (f == NULL) {
            Py_DECREF(t);
            return NULL;
        }
        PyTuple_SET_ITEM(t, i, f);
    }
    return t;
}

/* values[at:at + n] = the items of the tuple or list s (the same objects, as a slice assignment) */
static void put_items(PyObject *values, Py_ssize_t at, PyObject *s, Py_ssize_t n)
{
    PyObject **items = PySequence_Fast_ITEMS(s);
    for (Py_ssize_t i = 0; i < n; i++) {
        Py_INCREF(items[i]);
        PyList_SetItem(values, at + i, items[i]);
    }
}

/* plant.breathing.Breathing.at(t) (``breathing``: its dict) within its current breath: 1 and s, s_dot; 0 where the Python
 * must find the breath (t beyond it); -1 on an exception */
static int surface_at(PyObject *breathing, PyObject *breath, double t, double *s)
{
    double b[4];
    if (!floats_of(breath, b, 4))
        return 0;
    if (!(b[0] <= t && t < b[1])) {
        int on = get_true(breathing, A_on);
        if (on < 0)
            return -1;
        if (on) {
            PyObject *starts = PyDict_GetItemWithError(breathing, ATTR[A_starts]);
            if (starts == NULL)
                return PyErr_Occurred() ? -1 : 0;
            int still = PyList_CheckExact(starts) && PyList_GET_SIZE(starts) > 0
                        && PyFloat_Check(PyList_GET_ITEM(starts, 0))
                        && t <= PyFloat_AS_DOUBLE(PyList_GET_ITEM(starts, 0));
            if (!still)
                return 0;
        }
        s[0] = s[1] = 0.0;    /* STILL */
        return 1;
    }
    double phase = b[2] * (t - b[0]);
    s[0] = 0.5 * b[3] * (1.0 - cos(phase));
    s[1] = 0.5 * b[3] * b[2] * sin(phase);
    return 1;
}

/* -- the step -------------------------------------------------------------------------------- */

#define FALLBACK do { done = 0; goto out; } while (0)
#define CHECK(c) do { int c_ = (c); if (c_ < 0) goto error; if (!c_) FALLBACK; } while (0)
/* a read: NULL is an exception, or a missing attribute (the Python takes the step) */
#define OWN(x) do { if ((x) == NULL) { if (PyErr_Occurred()) goto error; FALLBACK; } } while (0)
/* a new object made after the first write: NULL is an exception */
#define NEW(x) do { if ((x) == NULL) goto error; } while (0)

/* step(plan, block, t, h) -> True (the step is done) or False (nothing changed: the Python does it) */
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
    double t = PyFloat_AsDouble(args[2]), h = PyFloat_AsDouble(args[3]);
    if (PyErr_Occurred())
        return NULL;
    Held held = {.n = 0};
    int done = 0;
    PyObject *blk, *values, *guard, *model, *mid, *rates, *solver, *breathing, *sensor, *o;
    PyObject *tau_last, *noise_std, *buf = NULL, *set_joint_load, *solve, *mbs, *sim, *get_sys;
    double normals[12];
    PyObject *time_saturated, *t_last_obj, *solver_obj;
    double tau[7], load[7], ref[7], sm[2], sb[2], x;
    Py_ssize_t k = 0;

    /* everything the step reads, before anything is written */
    OWN(blk = dict_of(&held, args[1]));
    OWN(values = get(&held, blk, A_values));
    if (!PyList_CheckExact(values) || PyList_GET_SIZE(values) != p->n_values)
        FALLBACK;
    double sum = 0.0;
    for (int j = 0; j < 7; j++) {
        o = PyList_GET_ITEM(values, p->i_tau + j);
        if (!PyFloat_CheckExact(o))
            FALLBACK;
        tau[j] = PyFloat_AS_DOUBLE(o);
        sum += tau[j];
    }
    if (sum - sum != 0.0)
        FALLBACK;
    CHECK(get_true(blk, A_carried));
    OWN(o = get(&held, blk, A_guard));
    OWN(guard = dict_of(&held, o));
    OWN(o = get(&held, guard, A_prev));
    if (o == Py_None)
        FALLBACK;
    int saturated = get_true(guard, A_saturated);
    CHECK(saturated < 0 ? -1 : !saturated);
    OWN(time_saturated = get(&held, guard, A_time_saturated));
    double hh = 0.5 * h;        /* one internal step (the plan's condition) */
    OWN(mid = get(&held, blk, A_mid));
    if (!PyTuple_CheckExact(mid) || PyTuple_GET_SIZE(mid) != 2
        || !PyFloat_Check(PyTuple_GET_ITEM(mid, 0)) || PyFloat_AS_DOUBLE(PyTuple_GET_ITEM(mid, 0)) != hh
        || !floats_of(PyTuple_GET_ITEM(mid, 1), load, 7))
        FALLBACK;
    double t_end = t + h, t_last, cycle, period;
    OWN(o = get(&held, blk, A_rates));
    OWN(rates = dict_of(&held, o));
    CHECK(get_true(rates, A_in_x));
    CHECK(dict_float(rates, ATTR[A_t_last], &t_last));
    CHECK(dict_float(rates, ATTR[A_cycle], &cycle));
    if (!(t_last <= t_end - cycle))
        FALLBACK;
    CHECK(dict_float(rates, ATTR[A_period], &period));
    OWN(t_last_obj = get(&held, rates, A_t_last));
    OWN(tau_last = get(&held, rates, A_tau_last));
    if (!floats_of(tau_last, ref, 7))
        FALLBACK;
    OWN(solver_obj = get(&held, blk, A_solver));
    OWN(solver = dict_of(&held, solver_obj));
    CHECK(dict_float(solver, ATTR[A_h], &x));
    if (x != h)
        FALLBACK;
    OWN(solve = get(&held, solver, A_solve));
    OWN(mbs = get(&held, solver, A_mbs));
    OWN(sim = get(&held, solver, A_sim));
    OWN(get_sys = get(&held, solver, A_get_sys));
    OWN(o = get(&held, blk, A_breathing));
    OWN(breathing = dict_of(&held, o));
    OWN(o = get(&held, breathing, A_breath));
    CHECK(surface_at(breathing, o, t_end + hh, sm));
    CHECK(surface_at(breathing, o, t_end, sb));
    OWN(o = get(&held, blk, A_sensor));
    OWN(sensor = dict_of(&held, o));
    CHECK(dict_float(sensor, ATTR[A_h], &x));
    if (x != h)
        FALLBACK;
    int active = get_true(sensor, A_active);
    if (active < 0)
        goto error;
    if (active) {
        OWN(o = get(&held, sensor, A_k));
        k = PyLong_AsSsize_t(o);
        if (k == -1 && PyErr_Occurred())
            goto error;
        OWN(buf = get(&held, sensor, A_buf));
        if (!normals_at(buf, k, normals))
            FALLBACK;
    }
    double drift, sqrt_h, alpha, ns[2];
    CHECK(dict_float(sensor, ATTR[A_drift_rate], &drift));
    CHECK(dict_float(sensor, ATTR[A_sqrt_h], &sqrt_h));
    CHECK(dict_float(sensor, ATTR[A_alpha], &alpha));
    OWN(noise_std = get(&held, sensor, A_noise_std));
    if (!floats_of(noise_std, ns, 2))
        FALLBACK;
    int started = get_true(sensor, A_started);
    if (started < 0)
        goto error;
    OWN(o = get(&held, blk, A_model));
    OWN(model = dict_of(&held, o));
    int contact = get_true(model, A_contact_on);
    if (contact < 0)
        goto error;
    OWN(set_joint_load = get(&held, model, A_set_joint_load));

    /* the torque law; a clip or a breach is the Python's (the guard's accounting) */
    double *tx = p->torque.x, *ty = p->torque.y;
    double t0 = clock_start(&p->count);
    memcpy(tx, tau, sizeof tau);
    memcpy(tx + 7, ref, sizeof ref);
    tx[14] = period;
    memcpy(tx + 15, load, sizeof load);
    if (law_eval(&p->torque) != 0) {
        PyErr_SetString(PyExc_RuntimeError, "compiled torque law: evaluation failed");
        goto error;
    }
    clock_stop(&p->count, t0);
    if (ty[14] != 0.0)
        FALLBACK;

    /* the step: from here on every write is the Python step's, in its order */
    PyObject *applied, *total, *r, *st;
    /* the model's internal step, h / substeps: h at one internal step (the plan's condition) */
    if (set_float(model, A_substep, h) < 0 || set_float(blk, A_t_end, t_end) < 0)
        goto error;
    NEW(applied = hold(&held, tuple_of(ty, 7)));
    if (set(guard, A_prev, applied) < 0 || set(model, A_tau, applied) < 0
        || (contact && set(model, A_tau_c, PyTuple_GET_ITEM(mid, 1)) < 0)
        || set(model, A_dirty, Py_False) < 0)
        goto error;
    NEW(total = hold(&held, joint_load(p, ty + 15)));
    NEW(hold(&held, PyObject_CallOneArg(set_joint_load, total)));
    if (set(model, A_fresh, Py_True) < 0)
        goto error;
    put_items(values, p->i_applied, applied, 7);
    for (int j = 0; j < 7; j++)
        if (list_put_float(values, p->i_util + j, ty[7 + j]) < 0)
            goto error;
    if (list_put_float(values, p->i_saturated, 0.0) < 0)   /* not saturated: else the Python's step */
        goto error;
    Py_INCREF(time_saturated);
    PyList_SetItem(values, p->i_time_saturated, time_saturated);

    {
        PyObject *sargs[2] = {mbs, sim};
        NEW(r = hold(&held, PyObject_Vectorcall(solve, sargs, 2, NULL)));
    }
    int ok = PyObject_IsTrue(r);
    if (ok < 0)
        goto error;
    if (!ok) {
        PyObject *failed = hold(&held, PyObject_GetAttr(solver_obj, ATTR[A_step_failed]));
        if (failed != NULL) {
            PyObject *fargs[2] = {args[2], args[3]};
            Py_XDECREF(PyObject_Vectorcall(failed, fargs, 2, NULL));
        }
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_RuntimeError, "Exudyn step failed");
        goto error;
    }
    NEW(st = hold(&held, PyObject_CallNoArgs(get_sys)));
    if (!PyList_CheckExact(st) || PyList_GET_SIZE(st) < 2) {
        PyErr_SetString(PyExc_TypeError, "GetSystemState: a list [q, q_t, ...] expected");
        goto error;
    }

    /* the step kernel */
    double *kx = p->kernel.x, *ky = p->kernel.y;
    t0 = clock_start(&p->count);
    for (int i = 0; i < 2; i++) {      /* q, then qd: 7 each */
        Py_ssize_t n = 0;
        if (!law_put(PyList_GET_ITEM(st, i), kx + 7 * i, 7, &n))
            goto error;
        if (n != 7) {
            PyErr_SetString(PyExc_ValueError, "GetSystemState: 7 joint coordinates expected");
            goto error;
        }
    }
    kx[14] = sm[0];
    kx[15] = sm[1];
    kx[16] = hh;
    kx[17] = h;
    kx[18] = sb[0];
    kx[19] = sb[1];
    if (active) {
        memcpy(kx + 20, normals, sizeof normals);
        if (set_new(sensor, A_k, PyLong_FromSsize_t(k + 12)) < 0)
            goto error;
    } else {
        memset(kx + 20, 0, 12 * sizeof(double));
    }
    kx[32] = drift * sqrt_h;
    kx[33] = ns[0];
    kx[34] = ns[1];
    kx[35] = alpha;
    kx[36] = started ? 0.0 : 1.0;
    memcpy(kx + 37, ty, 7 * sizeof(double));
    kx[44] = t_end - t_last;
    if (law_eval(&p->kernel) != 0) {
        PyErr_SetString(PyExc_RuntimeError, "compiled step kernel: evaluation failed");
        goto error;
    }
    law_carry(&p->kernel, (const Py_ssize_t(*)[3])p->carry, p->n_carry);
    for (Py_ssize_t i = 0; i < p->n_runs; i++)
        for (Py_ssize_t j = p->runs[i][1]; j < p->runs[i][2]; j++)
            if (list_put_float(values, p->runs[i][0] + j - p->runs[i][1], ky[j]) < 0)
                goto error;
    clock_stop(&p->count, t0);

    /* what the step hands the next */
    const double *rb = ky + p->lo;
    PyObject *new_mid;
    NEW(o = list_of(rb + p->rb_load, 7));
    NEW(new_mid = Py_BuildValue("(dN)", hh, o));
    if (set_new(blk, A_mid, new_mid) < 0 || set_list(blk, A_omega, rb + p->rb_omega, 3) < 0
        || set_list(blk, A_com_velocity, rb + p->rb_com, 3) < 0
        || set_list(sensor, A_offset, rb + p->rb_offset, 6) < 0
        || set_list(sensor, A_out, rb + p->rb_filtered, 6) < 0
        || set(sensor, A_started, Py_True) < 0
        || set(rates, A_t_prev, t_last_obj) < 0 || set_float(rates, A_t_last, t_end) < 0
        || set(rates, A_tau_last, applied) < 0)
        goto error;
    p->count.taken++;
    done = 1;
    if (rb[p->rb_breach] != 0.0) {        /* the step kernel found a limit breached */
        NEW(o = hold(&held, PyObject_GetAttr(args[1], ATTR[A_breached])));
        PyObject *bargs[2] = {args[2], args[3]};
        NEW(hold(&held, PyObject_Vectorcall(o, bargs, 2, NULL)));
    } else if (set(blk, A_end_state, Py_None) < 0) {
        goto error;
    }
out:
    release(&held);
    return PyBool_FromLong(done);
error:
    release(&held);
    return NULL;
}

static PyMethodDef methods[] = {
    {"plan", (PyCFunction)(void (*)(void))plan, METH_FASTCALL, "a Panda plant's compiled laws and layout"},
    {"step", (PyCFunction)(void (*)(void))step, METH_FASTCALL,
     "one step of the Panda plant's per-step path, or False where the Python must take it"},
    BLOCK_STEP_METHODS,
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "cosim_plant_step",
                                    "The Panda plant's per-step path in C.", -1, methods,
                                    NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit_cosim_plant_step(void)
{
    /* A_breached and A_step_failed, the last two, are methods: looked up on the object */
    PyObject *m = PyModule_Create(&module);
    if (m != NULL && !intern_names(m, ATTR_NAMES, ATTR, N_ATTR, A_breached))
        Py_CLEAR(m);
    return m;
}
