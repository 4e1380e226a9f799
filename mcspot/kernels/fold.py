"""Reflections, bin lookup and nearest-node lookup shared by the walk and tracer kernels."""
from .jit import kernel


@kernel
def reflect_into(y, lo, hi):
    """Fold ``y`` into [lo, hi] by mirror reflections; returns (folded y, ±1 parity)."""
    if lo <= y <= hi:
        return y, 1.0
    width = hi - lo
    t = (y - lo) % (2.0 * width)
    if t <= width:
        return lo + t, 1.0
    return lo + 2.0 * width - t, -1.0


@kernel
def bin_index(y, origin, inverse_spacing, n):
    """Index of the bin holding ``y``; points on or past the end edges go to the end bins."""
    # branch-free clamp; int() truncates toward zero, so (-1, 0) already maps to bin 0
    return min(max(int((y - origin) * inverse_spacing), 0), n - 1)


@kernel
def nearest_node(y, origin, inverse_spacing, n):
    """Index of the node of a uniform table (n nodes from ``origin``) nearest to ``y``,
    clamped to the table."""
    return min(max(int((y - origin) * inverse_spacing + 0.5), 0), n - 1)
