/* Block.do_step (cosim/block.py) run in C by the callers that step a block every communication
 * step: the master's C loop (fmi2_call.c) and the FMU runtime (fmi2_pyslave.c).
 *
 * It makes the same attribute reads, calls and write as the Python method, in the same order,
 * without the Python frame. It runs only for a block whose class keeps Block's own do_step: where
 * ``type(blk).do_step is type(blk).plain_do_step`` (cosim.block.Block publishes the method under
 * both names) and the instance does not rebind ``do_step``. Any other block's do_step is called.
 * The error cases (not initialised, a step size that is not positive) call the Python method,
 * which raises its own error. Callers hold the GIL. */
#ifndef COSIM_BLOCK_DO_STEP_H
#define COSIM_BLOCK_DO_STEP_H

#include <Python.h>

static PyObject *bd_names[6];
enum { BD_DO_STEP, BD_PLAIN, BD_INITIALIZED, BD_NATIVE_STEP, BD_STEP, BD_TIME };

/* the names interned once: 0, or -1 with an exception set */
static int block_do_step_names(void)
{
    static const char *names[6] = {"do_step", "plain_do_step", "initialized", "native_step", "step",
                                   "time"};
    for (int i = 0; i < 6; i++)
        if (bd_names[i] == NULL && (bd_names[i] = PyUnicode_InternFromString(names[i])) == NULL)
            return -1;
    return 0;
}

/* 1 where blk runs Block's own do_step (see above), 0 where it does not, -1 with an exception */
static int block_keeps_do_step(PyObject *blk)
{
    PyObject *type = (PyObject *)Py_TYPE(blk);
    PyObject *plain = PyObject_GetAttr(type, bd_names[BD_PLAIN]);
    if (plain == NULL) {
        if (!PyErr_ExceptionMatches(PyExc_AttributeError))
            return -1;
        PyErr_Clear();
        return 0;
    }
    PyObject *own = PyObject_GetAttr(type, bd_names[BD_DO_STEP]);
    int keeps = own == plain;
    Py_DECREF(plain);
    Py_XDECREF(own);
    if (own == NULL)
        return -1;
    if (keeps && Py_TYPE(blk)->tp_dictoffset != 0) {     /* an instance attribute do_step */
        PyObject *d = PyObject_GenericGetDict(blk, NULL);
        if (d == NULL)
            return -1;
        PyObject *v = PyDict_GetItemWithError(d, bd_names[BD_DO_STEP]);
        Py_DECREF(d);
        if (v == NULL && PyErr_Occurred())
            return -1;
        keeps = v == NULL;
    }
    return keeps;
}

/* Block.do_step(blk, t, h) for a block that keeps it (t, h: floats): a new reference to True, or
 * NULL with the exception the Python method raises */
static PyObject *block_do_step(PyObject *blk, PyObject *t, PyObject *h)
{
    PyObject *o = PyObject_GetAttr(blk, bd_names[BD_INITIALIZED]);
    if (o == NULL)
        return NULL;
    int init = PyObject_IsTrue(o);
    Py_DECREF(o);
    if (init < 0)
        return NULL;
    double tv = PyFloat_AsDouble(t), hv = PyFloat_AsDouble(h);
    if (PyErr_Occurred())
        return NULL;
    if (!init || !(hv > 0.0))
        return PyObject_CallMethodObjArgs(blk, bd_names[BD_DO_STEP], t, h, NULL);
    PyObject *native = PyObject_GetAttr(blk, bd_names[BD_NATIVE_STEP]);
    if (native == NULL)
        return NULL;
    PyObject *args[3] = {blk, t, h};
    int done = 0;
    if (native != Py_None) {
        PyObject *r = PyObject_Vectorcall(native, args, 3, NULL);
        Py_DECREF(native);
        if (r == NULL)
            return NULL;
        done = PyObject_IsTrue(r);
        Py_DECREF(r);
        if (done < 0)
            return NULL;
    } else {
        Py_DECREF(native);
    }
    if (!done) {
        PyObject *r = PyObject_VectorcallMethod(bd_names[BD_STEP], args, 3, NULL);
        if (r == NULL)
            return NULL;
        Py_DECREF(r);
    }
    PyObject *end = PyFloat_FromDouble(tv + hv);
    if (end == NULL)
        return NULL;
    int bad = PyObject_SetAttr(blk, bd_names[BD_TIME], end);
    Py_DECREF(end);
    if (bad < 0)
        return NULL;
    Py_RETURN_TRUE;
}

/* blk.do_step(t, h): Block's own in C where the block keeps it, else the block's method */
static PyObject *call_do_step(PyObject *blk, PyObject *t, PyObject *h)
{
    int keeps = block_keeps_do_step(blk);
    if (keeps < 0)
        return NULL;
    if (keeps)
        return block_do_step(blk, t, h);
    return PyObject_CallMethodObjArgs(blk, bd_names[BD_DO_STEP], t, h, NULL);
}

#endif
