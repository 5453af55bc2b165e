"""The twin of protocol/buffers.h for the kernels' numpy twins (world_service/_kernel_py.py,
agent_worker/_tabular_py.py): arguments taken, and refused, as the C kernels take them."""

from __future__ import annotations

import operator

import numpy as np

INT_BITS, SSIZE_BITS, INT64_BITS = 32, 64, 64  # C's int, Py_ssize_t and int64_t


def integer(value, bits: int) -> int:
    """An integer argument as the C takes it (through __index__, refused when it does not fit)."""
    value = operator.index(value)
    if not -(1 << (bits - 1)) <= value < 1 << (bits - 1):
        raise OverflowError("int too big to convert")
    return value


def view(obj, name: str, kind: str, size: int, n: int, writable: bool) -> np.ndarray:
    """`obj` as igrl_get_view (protocol/buffers.h) takes it: a C-contiguous buffer of n items of `kind`
    ('i' signed, 'u' unsigned, 'b' bool, 'f' double) and `size` bytes, or the same error; a flat view of it."""
    if isinstance(obj, np.ndarray):
        array = np.asarray(obj)
    else:
        try:
            array = np.asarray(memoryview(obj))
        except TypeError:
            raise TypeError(f"a bytes-like object is required, not '{type(obj).__name__}'") from None
    if not array.flags.c_contiguous:
        raise ValueError("ndarray is not C-contiguous")
    if writable and not array.flags.writeable:
        raise ValueError("buffer source array is read-only")
    dtype = array.dtype
    if dtype.kind != kind or dtype.itemsize != size or array.size != n:
        raise ValueError(f"{name}: expected {n} items of kind {kind}, size {size} "
                         f"(got format {memoryview(array).format}, {array.nbytes} bytes)")
    if not dtype.isnative:  # buffers.h skips the byte-order character: the C reads the bytes as native
        array = array.view(dtype.newbyteorder("="))
    return array.reshape(-1)


def check_ready(ready: bool) -> None:
    """igrl_ready: a kernel runs only once its initialisation succeeded."""
    if not ready:
        raise RuntimeError("this kernel is not set up: its initialisation failed or never ran")
