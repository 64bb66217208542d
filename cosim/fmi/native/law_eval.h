/* What law_call.c and plant_step.c share: the signature of a CasADi-generated law (one flat
 * input, one flat output) and the copy of a Python value into its input buffer. */
#ifndef COSIM_LAW_EVAL_H
#define COSIM_LAW_EVAL_H

#include <Python.h>

#include <string.h>

typedef int (*casadi_law)(const double **arg, double **res, long long *iw, double *w, int mem);

/* Copy one input (a float, a C-contiguous float64 buffer such as a NumPy array, or a sequence of
 * floats) to x[*k], advancing *k; 0 with an exception set on a bad input or overflow of nx. */
static inline int law_put(PyObject *o, double *x, Py_ssize_t nx, Py_ssize_t *k)
{
    if (PyFloat_CheckExact(o)) {
        if (*k >= nx)
            goto overflow;
        x[(*k)++] = PyFloat_AS_DOUBLE(o);
        return 1;
    }
    if (PyObject_CheckBuffer(o)) {
        Py_buffer view;
        if (PyObject_GetBuffer(o, &view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) != 0)
            return 0;
        int ok = view.itemsize == 8 && (view.format == NULL || strcmp(view.format, "d") == 0);
        Py_ssize_t n = view.len / 8;
        int fits = *k + n <= nx;
        if (ok && fits) {
            memcpy(x + *k, view.buf, (size_t)view.len);
            *k += n;
        }
        PyBuffer_Release(&view);
        if (!ok) {
            PyErr_SetString(PyExc_TypeError, "law input: a buffer of float64 expected");
            return 0;
        }
        if (!fits)
            goto overflow;
        return 1;
    }
    if (PyList_Check(o) || PyTuple_Check(o)) {
        Py_ssize_t n = PySequence_Fast_GET_SIZE(o);
        PyObject **items = PySequence_Fast_ITEMS(o);
        if (*k + n > nx)
            goto overflow;
        for (Py_ssize_t i = 0; i < n; i++) {
            double v = PyFloat_AsDouble(items[i]);
            if (v == -1.0 && PyErr_Occurred())
                return 0;
            x[(*k)++] = v;
        }
        return 1;
    }
    {
        double v = PyFloat_AsDouble(o);   /* an int or a NumPy scalar */
        if (v == -1.0 && PyErr_Occurred())
            return 0;
        if (*k >= nx)
            goto overflow;
        x[(*k)++] = v;
        return 1;
    }
overflow:
    PyErr_SetString(PyExc_ValueError, "law input: more values than the law's input holds");
    return 0;
}

#endif
