"""numba compilation flags, in one place.

``fastmath`` stays off: kernels are under regression tests that compare bit for bit.
"""
from numba import njit

JIT_FLAGS = dict(cache=True, nogil=True, fastmath=False, error_model="numpy")


def kernel(func):
    """Compile ``func`` with the project's flags."""
    return njit(**JIT_FLAGS)(func)
