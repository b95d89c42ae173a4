"""The one decorator of the compiled core: numba ``@njit(cache=True)``.

Every equation kernel (plain functions over floats, tuples and numpy arrays) is
decorated with :func:`kernel`; the same function runs compiled or, with
``NUMBA_DISABLE_JIT=1``, as plain Python for debugging. ``error_model='numpy'``:
a division by zero gives inf/nan (caught by the envelope check as a non-finite
state) instead of raising inside compiled code.
"""
from __future__ import annotations

from numba import njit, prange  # noqa: F401  (prange re-exported for the batch loop)


def kernel(fn):
    """Compile ``fn`` lazily on first call, cached on disk (``__pycache__``)."""
    return njit(cache=True, error_model="numpy")(fn)


def parallel_kernel(fn):
    """:func:`kernel` with ``parallel=True``: ``prange`` loops run over the cores."""
    return njit(cache=True, error_model="numpy", parallel=True)(fn)
