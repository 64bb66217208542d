/* FMI 2.0 co-simulation runtime for the project's Python FMUs.
 *
 * It loads the same Python shell class as pythonfmu's binary (resources/<slavemodule>.py, a
 * pythonfmu Fmi2Slave subclass forwarding to a cosim Block) and replaces only the C side, whose
 * per-call cost pythonfmu spends in looking each method up by name, building each value reference
 * with Py_BuildValue and calling Python to fetch the log queue after every call
 * (`python -m benchmarks.plant` prints both binaries' costs).
 *
 * Here: bound methods are looked up once; Real values are read from and written to the block's
 * `values` list (indexed by value reference) without a Python call; a NaN or an out-of-range
 * reference falls back to the shell's set_real, which records the error for the next doStep;
 * the log queue is a list checked by its length.
 *
 * The host process must provide the Python C API (fmpy in the interpreter that built the FMU),
 * as for pythonfmu's binary. Every entry point takes the GIL, so any thread may call it.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#ifdef COSIM_LIBPYTHON
#include <dlfcn.h>
#endif

#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "block_do_step.h"
#include "list_float.h"

typedef struct {
    PyObject *slave;        /* the shell instance */
    PyObject *block;        /* slave.block */
    PyObject *log_queue;    /* slave.log_queue: pythonfmu appends LogMsg objects, never rebinds it */
    PyObject *do_step;      /* bound methods */
    PyObject *set_real;
    PyObject *block_do_step;    /* block.do_step and the shell's _failed: the per-step call */
    PyObject *failed;
    int plain_step;         /* the block keeps Block's do_step: run in C (block_do_step.h) */
    PyObject *ser_state;    /* state last serialised (a reference held, so its address stays unique) */
    PyObject *ser_bytes;
    PyObject *strings;      /* the last fmi2GetString's values: valid until the next call */
    PyObject *settable;     /* block.settable_real: per value reference, may fmi2SetReal write it */
    PyObject *states;       /* addresses of the FMU states this instance issued and not yet freed */
    fmi2CallbackFunctions cb;
    char *name;
    int logging_on;
    int init_mode;          /* between fmi2EnterInitializationMode and fmi2ExitInitializationMode */
} Instance;

static PyObject *s_values = NULL;   /* interned "values" */
static PyObject *s_pending_error = NULL, *s_start_inputs = NULL;     /* the shell's, interned */

/* -- logging ------------------------------------------------------------------------------ */
static void emit(Instance *in, fmi2Status status, const char *category, const char *msg)
{
    if (in->cb.logger == NULL || (status < fmi2Discard && !in->logging_on))
        return;
    /* the message is a printf format for the logger: double every '%' */
    size_t n = strlen(msg), k = 0;
    char *esc = (char *)malloc(2 * n + 1);
    if (esc == NULL)
        return;
    for (size_t i = 0; i < n; i++) {
        esc[k++] = msg[i];
        if (msg[i] == '%')
            esc[k++] = '%';
    }
    esc[k] = '\0';
    in->cb.logger(in->cb.componentEnvironment, in->name, status, category, esc);
    free(esc);
}

/* Forward and clear the shell's log queue (called with the GIL held). */
static fmi2Status flush_log(Instance *in)
{
    fmi2Status worst = fmi2OK;
    PyObject *q = in->log_queue;
    if (q == NULL || !PyList_Check(q) || PyList_GET_SIZE(q) == 0)
        return worst;
    Py_ssize_t n = PyList_GET_SIZE(q);
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *m = PyList_GET_ITEM(q, i);
        PyObject *st = PyObject_GetAttrString(m, "status");
        PyObject *cat = PyObject_GetAttrString(m, "category");
        PyObject *msg = PyObject_GetAttrString(m, "msg");
        long s = st ? PyLong_AsLong(st) : (long)fmi2Error;
        if (s < 0 || s > (long)fmi2Fatal)
            s = fmi2Error;
        PyObject *cs = cat ? PyObject_Str(cat) : NULL;
        PyObject *ms = msg ? PyObject_Str(msg) : NULL;
        const char *c = cs ? PyUnicode_AsUTF8(cs) : NULL;
        const char *t = ms ? PyUnicode_AsUTF8(ms) : NULL;
        PyErr_Clear();
        emit(in, (fmi2Status)s, c ? c : "logAll", t ? t : "(unprintable log message)");
        if ((fmi2Status)s > worst)
            worst = (fmi2Status)s;
        Py_XDECREF(st); Py_XDECREF(cat); Py_XDECREF(msg); Py_XDECREF(cs); Py_XDECREF(ms);
    }
    PyList_SetSlice(q, 0, n, NULL);
    PyErr_Clear();
    return worst;
}

/* Log the pending Python exception as an error of `call` and clear it. */
static fmi2Status py_error(Instance *in, const char *call)
{
    PyObject *type, *value, *tb;
    PyErr_Fetch(&type, &value, &tb);
    PyErr_NormalizeException(&type, &value, &tb);
    PyObject *s = value ? PyObject_Str(value) : NULL;
    const char *text = s ? PyUnicode_AsUTF8(s) : NULL;
    const char *tname = type ? ((PyTypeObject *)type)->tp_name : "error";
    char buf[2048];
    snprintf(buf, sizeof buf, "%s: %s: %s", call, tname, text ? text : "");
    Py_XDECREF(s); Py_XDECREF(type); Py_XDECREF(value); Py_XDECREF(tb);
    PyErr_Clear();
    if (in != NULL) {
        flush_log(in);
        emit(in, fmi2Error, "logStatusError", buf);
    }
    return fmi2Error;
}

/* Status of a shell method's result: False is an error the shell has already logged. */
static fmi2Status result_status(Instance *in, PyObject *r, const char *call)
{
    if (r == NULL)
        return py_error(in, call);
    fmi2Status st = (r == Py_False) ? fmi2Error : fmi2OK;
    Py_DECREF(r);
    fmi2Status lg = flush_log(in);
    return (st == fmi2OK && lg == fmi2Warning) ? fmi2Warning : st;
}

/* Handles are checked before use: an instance pointer must be one fmi2Instantiate returned and
 * fmi2FreeInstance has not freed, a state pointer one this instance issued (a foreign or stale
 * pointer is refused with fmi2Error instead of being dereferenced). */
static PyObject *live = NULL;       /* set of the addresses of live instances */

static int in_set(PyObject *set, void *p)
{
    if (set == NULL || p == NULL)
        return 0;
    PyObject *k = PyLong_FromVoidPtr(p);
    int r = k ? PySet_Contains(set, k) : -1;
    Py_XDECREF(k);
    if (r < 0)
        PyErr_Clear();
    return r == 1;
}

static int set_add(PyObject **set, void *p)
{
    if (*set == NULL && (*set = PySet_New(NULL)) == NULL)
        return -1;
    PyObject *k = PyLong_FromVoidPtr(p);
    int r = k ? PySet_Add(*set, k) : -1;
    Py_XDECREF(k);
    return r;
}

static void set_discard(PyObject *set, void *p)
{
    if (set == NULL)
        return;
    PyObject *k = PyLong_FromVoidPtr(p);
    if (k == NULL || PySet_Discard(set, k) < 0)
        PyErr_Clear();
    Py_XDECREF(k);
}

#define ENTER(c) Instance *in = (Instance *)(c); \
    if (in == NULL) return fmi2Error; \
    PyGILState_STATE gil_ = PyGILState_Ensure(); \
    if (!in_set(live, in)) { PyGILState_Release(gil_); return fmi2Error; }
#define LEAVE(st) do { fmi2Status st_ = (st); PyGILState_Release(gil_); return st_; } while (0)

/* -- instantiation ------------------------------------------------------------------------ */
static char *uri_to_path(const char *uri)
{
    const char *p = uri;
    if (strncmp(p, "file://", 7) == 0) {
        p += 7;
        if (strncmp(p, "localhost/", 10) == 0)
            p += 9;
    } else if (strncmp(p, "file:", 5) == 0) {
        p += 5;
    }
    size_t n = strlen(p);
    char *out = (char *)malloc(n + 1);
    if (out == NULL)
        return NULL;
    size_t k = 0;
    for (size_t i = 0; i < n; i++) {
        if (p[i] == '%' && i + 2 < n && isxdigit((unsigned char)p[i + 1]) &&
            isxdigit((unsigned char)p[i + 2])) {
            char hex[3] = {p[i + 1], p[i + 2], 0};
            out[k++] = (char)strtol(hex, NULL, 16);
            i += 2;
        } else {
            out[k++] = p[i];
        }
    }
    while (k > 1 && out[k - 1] == '/')
        k--;
    out[k] = '\0';
    return out;
}

static int read_module_name(const char *resources, char *name, size_t size)
{
    char path[4096];
    snprintf(path, sizeof path, "%s/slavemodule.txt", resources);
    FILE *f = fopen(path, "r");
    if (f == NULL)
        return 0;
    size_t n = fread(name, 1, size - 1, f);
    fclose(f);
    name[n] = '\0';
    while (n > 0 && (name[n - 1] == '\n' || name[n - 1] == '\r' || name[n - 1] == ' '))
        name[--n] = '\0';
    if (n > 3 && strcmp(name + n - 3, ".py") == 0)
        name[n - 3] = '\0';
    return n > 0;
}

static void free_instance(Instance *in)
{
    set_discard(live, in);
    Py_XDECREF(in->settable); Py_XDECREF(in->states);
    Py_XDECREF(in->slave); Py_XDECREF(in->block); Py_XDECREF(in->log_queue);
    Py_XDECREF(in->do_step); Py_XDECREF(in->set_real);
    Py_XDECREF(in->block_do_step); Py_XDECREF(in->failed);
    Py_XDECREF(in->ser_state); Py_XDECREF(in->ser_bytes); Py_XDECREF(in->strings);
    free(in->name);
    free(in);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    (void)fmuGUID;
    Instance *in = (Instance *)calloc(1, sizeof(Instance));
    if (in == NULL)
        return NULL;
    if (functions != NULL)
        in->cb = *functions;
    in->name = strdup(instanceName ? instanceName : "");
    in->logging_on = loggingOn ? 1 : 0;
    if (fmuType != fmi2CoSimulation) {
        emit(in, fmi2Error, "logStatusError", "fmi2Instantiate: only co-simulation is supported");
        free(in->name); free(in);
        return NULL;
    }
    char *res = fmuResourceLocation ? uri_to_path(fmuResourceLocation) : NULL;
    char module[512];
    if (res == NULL || !read_module_name(res, module, sizeof module)) {
        emit(in, fmi2Error, "logStatusError", "fmi2Instantiate: resources/slavemodule.txt not found");
        free(res); free(in->name); free(in);
        return NULL;
    }
    if (!Py_IsInitialized()) {     /* a host that loaded, but did not start, Python */
#ifdef COSIM_LIBPYTHON
        /* A host that is not Python may have loaded this binary RTLD_LOCAL: promote the linked
         * libpython to the global scope, where the interpreter's extension modules look up the
         * C API. */
        dlopen(COSIM_LIBPYTHON, RTLD_NOW | RTLD_GLOBAL | RTLD_NOLOAD);
#endif
        Py_InitializeEx(0);
        PyEval_SaveThread();
    }
    PyGILState_STATE gil = PyGILState_Ensure();
    int ok = 0;
    PyObject *sys_path = NULL, *rp = NULL, *mod = NULL, *cls = NULL, *args = NULL, *kw = NULL;
    if (s_values == NULL)
        s_values = PyUnicode_InternFromString("values");
    if (s_pending_error == NULL)
        s_pending_error = PyUnicode_InternFromString("pending_error");
    if (s_start_inputs == NULL)
        s_start_inputs = PyUnicode_InternFromString("start_inputs");
    sys_path = PySys_GetObject("path");             /* borrowed */
    rp = PyUnicode_DecodeFSDefault(res);
    if (sys_path == NULL || rp == NULL)
        goto done;
    /* appended, as pythonfmu's binary does: the host's installed packages win over the copies in
     * resources (whose pythonfmu, say, lacks the binaries its builder needs) */
    int has = PySequence_Contains(sys_path, rp);
    if (has == 0 && PyList_Append(sys_path, rp) != 0)
        goto done;
    if (has < 0)
        goto done;
    mod = PyImport_ImportModule(module);
    if (mod == NULL)
        goto done;
    cls = PyObject_GetAttrString(mod, module);    /* the shell class is named as its module */
    if (cls == NULL)
        goto done;
    args = PyTuple_New(0);
    kw = Py_BuildValue("{s:s,s:O,s:O}", "instance_name", in->name, "resources", rp,
                       "visible", visible ? Py_True : Py_False);
    if (args == NULL || kw == NULL)
        goto done;
    in->slave = PyObject_Call(cls, args, kw);
    if (in->slave == NULL)
        goto done;
    in->block = PyObject_GetAttrString(in->slave, "block");
    in->log_queue = PyObject_GetAttrString(in->slave, "log_queue");
    in->do_step = PyObject_GetAttrString(in->slave, "do_step");
    in->set_real = PyObject_GetAttrString(in->slave, "set_real");
    in->block_do_step = in->block ? PyObject_GetAttrString(in->block, "do_step") : NULL;
    in->failed = PyObject_GetAttrString(in->slave, "_failed");
    ok = in->block && in->log_queue && in->do_step && in->set_real && in->block_do_step && in->failed
         && s_pending_error && s_start_inputs;
    if (ok)
        ok = block_do_step_names() == 0 && (in->plain_step = block_keeps_do_step(in->block)) >= 0;
    if (ok) {
        in->settable = PyObject_GetAttrString(in->block, "settable_real");
        ok = in->settable != NULL && PyBytes_Check(in->settable) && set_add(&live, in) == 0;
    }
done:
    if (!ok)
        py_error(in, "fmi2Instantiate");
    else
        flush_log(in);
    Py_XDECREF(rp); Py_XDECREF(mod); Py_XDECREF(cls); Py_XDECREF(args); Py_XDECREF(kw);
    free(res);
    if (!ok) {
        free_instance(in);
        in = NULL;
    }
    PyGILState_Release(gil);
    return (fmi2Component)in;
}

void fmi2FreeInstance(fmi2Component c)
{
    if (c == NULL)
        return;
    PyGILState_STATE gil = PyGILState_Ensure();
    if (in_set(live, c))              /* a foreign or already freed pointer is left alone */
        free_instance((Instance *)c);
    PyGILState_Release(gil);
}

/* -- generic ------------------------------------------------------------------------------ */
/* Not an FMI function: names this binary as the project's runtime, whose calls run the block in
 * the Python of the process that loads it. A caller in that Python holds the GIL through them
 * (cosim/fmi/native/fmi2_call.c): each call takes the GIL itself, so releasing it first only
 * hands it over and back. */
int cosim_runs_in_callers_python(void) { return 1; }

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t n,
                               const fmi2String categories[])
{
    (void)n; (void)categories;
    ENTER(c);
    in->logging_on = loggingOn ? 1 : 0;
    LEAVE(fmi2OK);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    ENTER(c);
    PyObject *tol = toleranceDefined ? PyFloat_FromDouble(tolerance) : (Py_INCREF(Py_None), Py_None);
    PyObject *stop = stopTimeDefined ? PyFloat_FromDouble(stopTime) : (Py_INCREF(Py_None), Py_None);
    PyObject *r = PyObject_CallMethod(in->slave, "setup_experiment", "(dOO)", startTime, stop, tol);
    Py_XDECREF(tol); Py_XDECREF(stop);
    LEAVE(result_status(in, r, "fmi2SetupExperiment"));
}

static fmi2Status call0(fmi2Component c, const char *method, const char *call)
{
    ENTER(c);
    PyObject *r = PyObject_CallMethod(in->slave, method, NULL);
    LEAVE(result_status(in, r, call));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    ENTER(c);
    PyObject *r = PyObject_CallMethod(in->slave, "enter_initialization_mode", NULL);
    fmi2Status st = result_status(in, r, "fmi2EnterInitializationMode");
    in->init_mode = st < fmi2Error;
    LEAVE(st);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    ENTER(c);
    in->init_mode = 0;
    PyObject *r = PyObject_CallMethod(in->slave, "exit_initialization_mode", NULL);
    LEAVE(result_status(in, r, "fmi2ExitInitializationMode"));
}

fmi2Status fmi2Terminate(fmi2Component c) { return call0(c, "terminate", "fmi2Terminate"); }

static fmi2Status unsupported(fmi2Component c, const char *call)
{
    ENTER(c);
    char buf[256];
    snprintf(buf, sizeof buf, "%s is not supported by this FMU", call);
    emit(in, fmi2Error, "logStatusError", buf);
    LEAVE(fmi2Error);
}

fmi2Status fmi2Reset(fmi2Component c) { return unsupported(c, "fmi2Reset"); }

/* -- values ------------------------------------------------------------------------------- */
static PyObject *get_list(Instance *in, const char *method, const fmi2ValueReference vr[], size_t nvr);

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    ENTER(c);
    fmi2Status st = fmi2OK;
    if (in->init_mode) {
        /* Initialization Mode: the shell's get_real first computes the outputs from the inputs
           set so far (the block's values hold them only once it has) */
        PyObject *r = get_list(in, "get_real", vr, nvr);
        if (r == NULL)
            LEAVE(py_error(in, "fmi2GetReal"));
        for (size_t i = 0; i < nvr; i++)
            value[i] = PyFloat_AsDouble(PyList_GET_ITEM(r, i));
        Py_DECREF(r);
        if (PyErr_Occurred())
            LEAVE(py_error(in, "fmi2GetReal"));
        LEAVE(flush_log(in) >= fmi2Error ? fmi2Error : fmi2OK);
    }
    PyObject *values = PyObject_GetAttr(in->block, s_values);
    if (values == NULL || !PyList_Check(values)) {
        Py_XDECREF(values);
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_TypeError, "block.values is not a list");
        LEAVE(py_error(in, "fmi2GetReal"));
    }
    Py_ssize_t n = PyList_GET_SIZE(values);
    for (size_t i = 0; i < nvr; i++) {
        if ((Py_ssize_t)vr[i] >= n) {
            PyErr_Format(PyExc_IndexError, "value reference %u out of range", (unsigned)vr[i]);
            st = py_error(in, "fmi2GetReal");
            break;
        }
        PyObject *x = PyList_GET_ITEM(values, vr[i]);
        if (PyFloat_CheckExact(x)) {
            value[i] = PyFloat_AS_DOUBLE(x);
        } else {
            double d = PyFloat_AsDouble(x);
            if (d == -1.0 && PyErr_Occurred()) {
                st = py_error(in, "fmi2GetReal");
                break;
            }
            value[i] = d;
        }
    }
    Py_DECREF(values);
    LEAVE(st);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[])
{
    ENTER(c);
    PyObject *values = PyObject_GetAttr(in->block, s_values);
    int slow = (values == NULL || !PyList_Check(values));
    PyErr_Clear();
    Py_ssize_t n = slow ? 0 : PyList_GET_SIZE(values);
    const char *ok = PyBytes_AS_STRING(in->settable);
    Py_ssize_t nok = PyBytes_GET_SIZE(in->settable);
    for (size_t i = 0; i < nvr; i++) {
        if ((Py_ssize_t)vr[i] >= nok || !ok[vr[i]]) {   /* an output, a non-Real, no such reference */
            Py_XDECREF(values);
            char msg[160];
            snprintf(msg, sizeof msg, "fmi2SetReal: value reference %u is not a Real input or parameter",
                     (unsigned)vr[i]);
            emit(in, fmi2Error, "logStatusError", msg);
            LEAVE(fmi2Error);
        }
    }
    for (size_t i = 0; i < nvr && !slow; i++)
        slow = ((Py_ssize_t)vr[i] >= n) || isnan(value[i]);
    if (!slow) {
        for (size_t i = 0; i < nvr; i++)
            if (list_put_float(values, (Py_ssize_t)vr[i], value[i]) < 0) {
                Py_DECREF(values);
                LEAVE(py_error(in, "fmi2SetReal"));
            }
        Py_DECREF(values);
        LEAVE(fmi2OK);
    }
    Py_XDECREF(values);
    /* the shell's own path: it records the error (NaN, bad reference) and fails the next doStep */
    PyObject *vl = PyList_New((Py_ssize_t)nvr), *xl = PyList_New((Py_ssize_t)nvr);
    if (vl == NULL || xl == NULL) {
        Py_XDECREF(vl); Py_XDECREF(xl);
        LEAVE(py_error(in, "fmi2SetReal"));
    }
    for (size_t i = 0; i < nvr; i++) {
        PyList_SET_ITEM(vl, i, PyLong_FromUnsignedLong(vr[i]));
        PyList_SET_ITEM(xl, i, PyFloat_FromDouble(value[i]));
    }
    PyObject *r = PyObject_CallFunctionObjArgs(in->set_real, vl, xl, NULL);
    Py_DECREF(vl); Py_DECREF(xl);
    if (r == NULL)
        LEAVE(py_error(in, "fmi2SetReal"));
    Py_DECREF(r);
    flush_log(in);
    LEAVE(fmi2OK);
}

static PyObject *vr_list(const fmi2ValueReference vr[], size_t nvr)
{
    PyObject *l = PyList_New((Py_ssize_t)nvr);
    for (size_t i = 0; l != NULL && i < nvr; i++)
        PyList_SET_ITEM(l, i, PyLong_FromUnsignedLong(vr[i]));
    return l;
}

/* Integer, Boolean, String values go through the shell's typed methods (not in the hot loop). */
static PyObject *get_list(Instance *in, const char *method, const fmi2ValueReference vr[], size_t nvr)
{
    PyObject *l = vr_list(vr, nvr);
    if (l == NULL)
        return NULL;
    PyObject *r = PyObject_CallMethod(in->slave, method, "(O)", l);
    Py_DECREF(l);
    if (r != NULL && (!PyList_Check(r) || PyList_GET_SIZE(r) != (Py_ssize_t)nvr)) {
        Py_DECREF(r);
        PyErr_Format(PyExc_TypeError, "%s did not return a list of %zu values", method, nvr);
        return NULL;
    }
    return r;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[])
{
    ENTER(c);
    PyObject *r = get_list(in, "get_integer", vr, nvr);
    if (r == NULL)
        LEAVE(py_error(in, "fmi2GetInteger"));
    for (size_t i = 0; i < nvr; i++)
        value[i] = (fmi2Integer)PyLong_AsLong(PyList_GET_ITEM(r, i));
    Py_DECREF(r);
    if (PyErr_Occurred())
        LEAVE(py_error(in, "fmi2GetInteger"));
    LEAVE(flush_log(in) >= fmi2Error ? fmi2Error : fmi2OK);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[])
{
    ENTER(c);
    PyObject *r = get_list(in, "get_boolean", vr, nvr);
    if (r == NULL)
        LEAVE(py_error(in, "fmi2GetBoolean"));
    for (size_t i = 0; i < nvr; i++) {
        int t = PyObject_IsTrue(PyList_GET_ITEM(r, i));
        value[i] = t > 0 ? fmi2True : fmi2False;
    }
    Py_DECREF(r);
    if (PyErr_Occurred())
        LEAVE(py_error(in, "fmi2GetBoolean"));
    LEAVE(flush_log(in) >= fmi2Error ? fmi2Error : fmi2OK);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[])
{
    ENTER(c);
    PyObject *r = get_list(in, "get_string", vr, nvr);
    if (r == NULL)
        LEAVE(py_error(in, "fmi2GetString"));
    PyObject *strs = PyList_New((Py_ssize_t)nvr);
    for (size_t i = 0; strs != NULL && i < nvr; i++) {
        PyObject *s = PyObject_Str(PyList_GET_ITEM(r, i));
        const char *u = s ? PyUnicode_AsUTF8(s) : NULL;
        value[i] = u ? u : "";
        PyList_SET_ITEM(strs, i, s ? s : (Py_INCREF(Py_None), Py_None));
    }
    Py_DECREF(r);
    Py_XSETREF(in->strings, strs);     /* the UTF-8 buffers live as long as the list */
    if (PyErr_Occurred())
        LEAVE(py_error(in, "fmi2GetString"));
    LEAVE(flush_log(in) >= fmi2Error ? fmi2Error : fmi2OK);
}

static fmi2Status set_list(fmi2Component c, const char *method, const char *call,
                           const fmi2ValueReference vr[], size_t nvr, PyObject *(*make)(size_t, const void *),
                           const void *value)
{
    ENTER(c);
    PyObject *l = vr_list(vr, nvr), *xl = PyList_New((Py_ssize_t)nvr);
    if (l == NULL || xl == NULL) {
        Py_XDECREF(l); Py_XDECREF(xl);
        LEAVE(py_error(in, call));
    }
    for (size_t i = 0; i < nvr; i++)
        PyList_SET_ITEM(xl, i, make(i, value));
    PyObject *r = PyObject_CallMethod(in->slave, method, "(OO)", l, xl);
    Py_DECREF(l); Py_DECREF(xl);
    if (r == NULL)
        LEAVE(py_error(in, call));
    Py_DECREF(r);
    LEAVE(flush_log(in) >= fmi2Error ? fmi2Error : fmi2OK);
}

static PyObject *make_int(size_t i, const void *v) { return PyLong_FromLong(((const fmi2Integer *)v)[i]); }
static PyObject *make_bool(size_t i, const void *v) { return PyBool_FromLong(((const fmi2Boolean *)v)[i]); }
static PyObject *make_str(size_t i, const void *v)
{
    const char *s = ((const fmi2String *)v)[i];
    return PyUnicode_FromString(s ? s : "");
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    return set_list(c, "set_integer", "fmi2SetInteger", vr, nvr, make_int, value);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    return set_list(c, "set_boolean", "fmi2SetBoolean", vr, nvr, make_bool, value);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    return set_list(c, "set_string", "fmi2SetString", vr, nvr, make_str, value);
}

/* -- stepping ----------------------------------------------------------------------------- */
/* The shell's do_step (cosim/fmi/export.py) written out for the per-step call: with no error
 * deferred to this step and no start inputs left to apply, the block's do_step is called here and
 * an Exception goes to the shell's _failed (which logs it and returns False), as the shell does;
 * otherwise the shell's do_step runs. */
static PyObject *step_block(Instance *in, PyObject *t, PyObject *h)
{
    PyObject *pending = PyObject_GetAttr(in->slave, s_pending_error);
    PyObject *starts = pending ? PyObject_GetAttr(in->slave, s_start_inputs) : NULL;
    int direct = pending == Py_None && starts != NULL && PyObject_Not(starts) == 1;
    Py_XDECREF(pending); Py_XDECREF(starts);
    if (!direct) {
        PyErr_Clear();
        return PyObject_CallFunctionObjArgs(in->do_step, t, h, NULL);
    }
    PyObject *r = in->plain_step ? block_do_step(in->block, t, h)
                                 : PyObject_CallFunctionObjArgs(in->block_do_step, t, h, NULL);
    if (r != NULL || !PyErr_ExceptionMatches(PyExc_Exception))
        return r;
    PyObject *type, *value, *tb;
    PyErr_Fetch(&type, &value, &tb);
    PyErr_NormalizeException(&type, &value, &tb);
    if (tb != NULL && value != NULL)
        PyException_SetTraceback(value, tb);
    r = value ? PyObject_CallFunctionObjArgs(in->failed, value, NULL) : NULL;
    Py_XDECREF(type); Py_XDECREF(value); Py_XDECREF(tb);
    return r;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    ENTER(c);
    PyObject *t = PyFloat_FromDouble(currentCommunicationPoint);
    PyObject *h = PyFloat_FromDouble(communicationStepSize);
    PyObject *r = (t && h) ? step_block(in, t, h) : NULL;
    Py_XDECREF(t); Py_XDECREF(h);
    LEAVE(result_status(in, r, "fmi2DoStep"));
}

fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep"); }

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[],
                                        size_t nUnknown, const fmi2ValueReference vKnown[],
                                        size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown; (void)nUnknown; (void)vKnown; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}

/* fmi2Get*Status: no asynchronous doStep here, so nothing to report */
#define UNSUPPORTED_STATUS(fn, T)                                           \
    fmi2Status fn(fmi2Component c, const fmi2StatusKind s, T *value)       \
    {                                                                       \
        (void)s; (void)value;                                               \
        return unsupported(c, #fn);                                         \
    }
UNSUPPORTED_STATUS(fmi2GetStatus, fmi2Status)
UNSUPPORTED_STATUS(fmi2GetRealStatus, fmi2Real)
UNSUPPORTED_STATUS(fmi2GetIntegerStatus, fmi2Integer)
UNSUPPORTED_STATUS(fmi2GetBooleanStatus, fmi2Boolean)
UNSUPPORTED_STATUS(fmi2GetStringStatus, fmi2String)

/* -- FMU state: the shell's own snapshot object (Exudyn coordinates, learned weights) ------- */
static fmi2Status bad_state(Instance *in, const char *call)
{
    char msg[160];
    snprintf(msg, sizeof msg, "%s: not an FMU state of this instance (foreign or already freed)", call);
    emit(in, fmi2Error, "logStatusError", msg);
    return fmi2Error;
}

/* Drop one issued state (NULL: none): forget its address, release its reference. */
static void release_state(Instance *in, fmi2FMUstate st)
{
    if (st == NULL)
        return;
    if ((PyObject *)st == in->ser_state) {
        Py_CLEAR(in->ser_state);
        Py_CLEAR(in->ser_bytes);
    }
    set_discard(in->states, st);
    Py_DECREF((PyObject *)st);
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    ENTER(c);
    if (FMUstate == NULL || (*FMUstate != NULL && !in_set(in->states, *FMUstate)))
        LEAVE(bad_state(in, "fmi2GetFMUstate"));
    PyObject *s = PyObject_CallMethod(in->slave, "_get_fmu_state", NULL);
    if (s == NULL)
        LEAVE(py_error(in, "fmi2GetFMUstate"));
    if (set_add(&in->states, s) != 0) {
        Py_DECREF(s);
        LEAVE(py_error(in, "fmi2GetFMUstate"));
    }
    release_state(in, *FMUstate);           /* an existing state is overwritten (FMI 2.0, 2.1.8) */
    *FMUstate = (fmi2FMUstate)s;
    LEAVE(flush_log(in) >= fmi2Error ? fmi2Error : fmi2OK);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    ENTER(c);
    if (FMUstate == NULL) {
        emit(in, fmi2Error, "logStatusError", "fmi2SetFMUstate: no state given");
        LEAVE(fmi2Error);
    }
    if (!in_set(in->states, FMUstate))
        LEAVE(bad_state(in, "fmi2SetFMUstate"));
    PyObject *r = PyObject_CallMethod(in->slave, "_set_fmu_state", "(O)", (PyObject *)FMUstate);
    if (r == NULL)
        LEAVE(py_error(in, "fmi2SetFMUstate"));
    Py_DECREF(r);
    LEAVE(flush_log(in) >= fmi2Error ? fmi2Error : fmi2OK);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    ENTER(c);
    if (FMUstate != NULL && *FMUstate != NULL) {
        if (!in_set(in->states, *FMUstate))
            LEAVE(bad_state(in, "fmi2FreeFMUstate"));
        release_state(in, *FMUstate);
        *FMUstate = NULL;
    }
    LEAVE(fmi2OK);
}

/* Bytes of `state`, cached for the Size / Serialize pair the importer calls one after the other. */
static PyObject *state_bytes(Instance *in, PyObject *state)
{
    if (state != in->ser_state || in->ser_bytes == NULL) {
        PyObject *b = PyObject_CallMethod(in->slave, "_fmu_state_to_bytes", "(O)", state);
        if (b == NULL)
            return NULL;
        if (!PyBytes_Check(b)) {
            Py_DECREF(b);
            PyErr_SetString(PyExc_TypeError, "_fmu_state_to_bytes did not return bytes");
            return NULL;
        }
        Py_INCREF(state);
        Py_XSETREF(in->ser_state, state);
        Py_XSETREF(in->ser_bytes, b);
    }
    return in->ser_bytes;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    ENTER(c);
    if (FMUstate != NULL && !in_set(in->states, FMUstate))
        LEAVE(bad_state(in, "fmi2SerializedFMUstateSize"));
    PyObject *b = FMUstate ? state_bytes(in, (PyObject *)FMUstate) : NULL;
    if (b == NULL) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "no state given");
        LEAVE(py_error(in, "fmi2SerializedFMUstateSize"));
    }
    *size = (size_t)PyBytes_GET_SIZE(b);
    LEAVE(fmi2OK);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size)
{
    ENTER(c);
    if (FMUstate != NULL && !in_set(in->states, FMUstate))
        LEAVE(bad_state(in, "fmi2SerializeFMUstate"));
    PyObject *b = FMUstate ? state_bytes(in, (PyObject *)FMUstate) : NULL;
    if (b == NULL) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "no state given");
        LEAVE(py_error(in, "fmi2SerializeFMUstate"));
    }
    if ((size_t)PyBytes_GET_SIZE(b) > size) {
        emit(in, fmi2Error, "logStatusError", "fmi2SerializeFMUstate: buffer too small");
        LEAVE(fmi2Error);
    }
    memcpy(serializedState, PyBytes_AS_STRING(b), (size_t)PyBytes_GET_SIZE(b));
    LEAVE(fmi2OK);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    ENTER(c);
    if (FMUstate == NULL || (*FMUstate != NULL && !in_set(in->states, *FMUstate)))
        LEAVE(bad_state(in, "fmi2DeSerializeFMUstate"));
    if (serializedState == NULL && size > 0) {
        emit(in, fmi2Error, "logStatusError", "fmi2DeSerializeFMUstate: no bytes given");
        LEAVE(fmi2Error);
    }
    PyObject *b = PyBytes_FromStringAndSize((const char *)serializedState, (Py_ssize_t)size);
    PyObject *s = b ? PyObject_CallMethod(in->slave, "_fmu_state_from_bytes", "(O)", b) : NULL;
    Py_XDECREF(b);
    if (s == NULL)
        LEAVE(py_error(in, "fmi2DeSerializeFMUstate"));
    if (set_add(&in->states, s) != 0) {
        Py_DECREF(s);
        LEAVE(py_error(in, "fmi2DeSerializeFMUstate"));
    }
    release_state(in, *FMUstate);
    *FMUstate = (fmi2FMUstate)s;
    LEAVE(fmi2OK);
}
