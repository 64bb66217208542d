/* A float written into a Python list where the list alone holds the float there: set in place.
 *
 * A block's values list is rewritten every step (its inputs by the master or the FMU's
 * fmi2SetReal, its outputs by its laws). Where the list holds the only reference to the float at
 * an index, no other code can see that float change, so its value is set in place instead of a
 * new float replacing it; a float held elsewhere too (shared with a tuple, a snapshot of the list,
 * a constant) is replaced, as PyList_SetItem would. */
#ifndef COSIM_LIST_FLOAT_H
#define COSIM_LIST_FLOAT_H

#include <Python.h>

/* list[i] = v for a list and an index within it; 0, or -1 with an exception set */
static inline int list_put_float(PyObject *list, Py_ssize_t i, double v)
{
    PyObject *o = PyList_GET_ITEM(list, i);
    if (o != NULL && PyFloat_CheckExact(o) && Py_REFCNT(o) == 1) {
        ((PyFloatObject *)o)->ob_fval = v;
        return 0;
    }
    PyObject *f = PyFloat_FromDouble(v);
    if (f == NULL)
        return -1;
    PyList_SetItem(list, i, f);    /* steals f, releases the old item */
    return 0;
}

#endif
