"""numba compilation flags, in one place.

``fastmath`` stays off: kernels are under regression tests that compare bit for bit.
``cache`` is on, and numba re-compiles a cached kernel only when its own file changes: after
editing a kernel that kernels in other files call (``tracers.move_tracers`` from
``walk2d.walk_box``, the step functions of ``steps.py``), delete
``mcspot/kernels/__pycache__/*.nb*``, or the callers keep the old code (the NumPy-reference
tests then fail).
"""
from numba import njit

JIT_FLAGS = dict(cache=True, nogil=True, fastmath=False, error_model="numpy")


def kernel(func):
    """Compile ``func`` with the project's flags."""
    return njit(**JIT_FLAGS)(func)


def inline_kernel(func):
    """``kernel``, inlined into its callers at numba's IR level: for the small helpers of
    the tracer update, called per tracer, where a call with array arguments would pay for
    reference counting each time (measured: the tracer update 2.4x slower). Inlining does
    not make array arguments free everywhere: an array, or a tuple of arrays, passed to an
    inlined helper at every walk part measured the walk 30 % slower (``steps.rule_part``
    takes the table row's values, ``tracers.flush_tracers`` runs only on a full buffer)."""
    return njit(inline="always", **JIT_FLAGS)(func)
