/* The arguments of the C kernels' methods (header only): numpy arrays as C-contiguous buffers
 * of a given item kind and size, refused with a ValueError naming the argument otherwise, and
 * the argument count and integers of a fast call.  Shared by world_service/_kernel.c and
 * agent_worker/_tabular.c, which read and write the arrays the Python side owns, in place.
 * Also what the two need to compile alike with GCC, Clang and MSVC.
 */
#ifndef IGRL_BUFFERS_H
#define IGRL_BUFFERS_H

#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdint.h>
#include <string.h>

/* A hint that the memory at p is read soon (speed only): GCC's and Clang's builtin, nothing
 * where the compiler has none (MSVC). */
#if defined(__GNUC__) || defined(__clang__)
#define IGRL_PREFETCH(p) __builtin_prefetch(p)
#else
#define IGRL_PREFETCH(p) ((void)0)
#endif

/* No fused multiply-add contraction, which would change results bit for bit: GCC and Clang
 * are given -ffp-contract=off (setup.py); MSVC's /fp:precise contracts by default before
 * Visual Studio 2022 17.0, so it is refused here whatever the version. */
#if defined(_MSC_VER) && !defined(__clang__)
#pragma fp_contract(off)
#endif

/* Whether a buffer's items are of `kind` ('i' signed, 'u' unsigned, 'b' bool, 'f' double) and
 * `size` bytes. */
static inline int igrl_format_is(const Py_buffer *v, char kind, Py_ssize_t size)
{
    const char *f = v->format ? v->format : "B";
    if (*f == '<' || *f == '=' || *f == '@' || *f == '!' || *f == '>')
        f++;
    if (v->itemsize != size || f[1] != '\0')
        return 0;
    switch (kind) {
    case 'i': return strchr("bhilq", *f) != NULL;
    case 'u': return strchr("BHILQ", *f) != NULL;
    case 'b': return *f == '?';
    case 'f': return *f == 'd';
    }
    return 0;
}

/* Get a C-contiguous buffer of n items of the given kind and size; 0, or -1 with an error set
 * (and nothing held). */
static inline int igrl_get_view(PyObject *obj, Py_buffer *view, const char *name, char kind, Py_ssize_t size,
                                Py_ssize_t n, int writable)
{
    if (PyObject_GetBuffer(obj, view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0)) < 0)
        return -1;
    if (!igrl_format_is(view, kind, size) || view->len != n * size) {
        PyErr_Format(PyExc_ValueError, "%s: expected %zd items of kind %c, size %zd (got format %s, %zd bytes)",
                     name, n, kind, size, view->format ? view->format : "B", view->len);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

/* A fast call's argument count: 0, or -1 with a TypeError showing the method's `usage`. */
static inline int igrl_nargs(Py_ssize_t nargs, Py_ssize_t expected, const char *usage)
{
    if (nargs == expected)
        return 0;
    PyErr_SetString(PyExc_TypeError, usage);
    return -1;
}

/* A kernel's methods run only once its initialisation succeeded: 0, or -1 with a RuntimeError
   (a failed re-initialisation has released what the methods would read). */
static inline int igrl_ready(int ready)
{
    if (ready)
        return 0;
    PyErr_SetString(PyExc_RuntimeError, "this kernel is not set up: its initialisation failed or never ran");
    return -1;
}

/* A Python integer as int64: 0, or -1 with an error set. */
static inline int igrl_int64(PyObject *obj, int64_t *value)
{
    *value = PyLong_AsLongLong(obj);
    return *value == -1 && PyErr_Occurred() ? -1 : 0;
}

#endif
