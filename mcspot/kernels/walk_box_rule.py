"""2D spot walks in the silo's box by either walk rule, in parts of a step, from a table of
step parameters on nodes: the slip-line rule in the silo's Mohr-Coulomb field, and the
seed rule in parts there. Reflecting side walls and bottom, absorbing top, midpoint
credits, as ``walk2d.walk_box`` (whose fold, ``box_step``, it uses); no tracers and no
face tally. The wedge hopper's walk (``walk_hopper``) reads its rows the same way.

A table row holds the rule's five step parameters (``steps.row_of``): the seed rule's
(d_x, d_z, 0, 0, 0) or the slip-line rule's (α̂_x, α̂_z, β̂_x, β̂_z, p_α), each line turned
along the bias (``steps.slipline_choice``). Between nodes the row is interpolated
bilinearly, in the walk and in the continuum's moments alike.
"""
import numpy as np

from .fold import bin_index
from .jit import inline_kernel, kernel
from .steps import bilinear_cell, part_sizes, rule_moments, rule_part
from .walk2d import box_step


@kernel
def table_row_at(values, x0, z0, hx, hz, x, z):
    """The row at (x, z): bilinear between the nodes (x0 + i hx, z0 + j hz), clamped to
    the node box; a tuple of its five values."""
    i, j, w00, w10, w01, w11 = bilinear_cell(x0, z0, hx, hz, values.shape[0],
                                             values.shape[1], x, z)
    a = values[i, j]
    b = values[i + 1, j]
    c = values[i, j + 1]
    d = values[i + 1, j + 1]
    return (w00 * a[0] + w10 * b[0] + w01 * c[0] + w11 * d[0],
            w00 * a[1] + w10 * b[1] + w01 * c[1] + w11 * d[1],
            w00 * a[2] + w10 * b[2] + w01 * c[2] + w11 * d[2],
            w00 * a[3] + w10 * b[3] + w01 * c[3] + w11 * d[3],
            w00 * a[4] + w10 * b[4] + w01 * c[4] + w11 * d[4])


@inline_kernel
def table_part(rng, rule, row, inv_n, inv_root, part, length, back, n, fraction):
    """Part ``n`` of a spot's walk from its table row (``steps.rule_part``): (its two
    components, its occupancy weight 1/n), the first part (n = 0) scaled by ``fraction``."""
    sx, sz = rule_part(rng, rule, row, 1.0, inv_root, part, length, back)
    if n == 0:
        return sx * fraction, sz * fraction, inv_n * fraction
    return sx, sz, inv_n


@kernel
def walk_box_table(rng, n_spots, step, backward, substeps, rule, box, table, bins, sums,
                   max_steps):
    """Walk ``n_spots`` spots by ``rule`` (``steps.SEED_RULE`` or ``SLIPLINE_RULE``), each
    step in ``substeps`` parts (``steps.part_sizes``), with the step parameters of
    ``table`` = (values, x0, z0, hx, hz), values[i, j] a row, and the slip-line rule's
    backward fraction ``backward``. ``box`` and ``bins`` as in ``walk2d.walk_box``;
    ``sums[ix, iz]`` accumulates (occupancy, ΔR_x, ΔR_z) at the parts' folded midpoints,
    1/n of a step of occupancy per part.

    A spot's first part is a uniform fraction u of a part (credited with u/n): a spot enters
    at a uniformly random moment of its first part, so that where the slip lines are uniform,
    and every part rises by the same height, the heights the spots pass are not one lattice
    common to all of them (a lattice that the bins would alias).

    Returns (spots exited, spots stuck, parts taken); a spot is stuck after ``max_steps``
    steps."""
    x_left, x_right, z_bottom, z_top, inject_lo, inject_hi = box
    values, t_x0, t_z0, t_hx, t_hz = table
    bins_x0, bins_z0, bins_hx, bins_hz = bins
    inv_n, inv_root, part, length, back = part_sizes(step, backward, substeps)
    inv_hx = 1.0 / bins_hx
    inv_hz = 1.0 / bins_hz
    max_parts = max_steps * substeps
    exited = 0
    stuck = 0
    parts = 0
    for _ in range(n_spots):
        x = inject_lo + (inject_hi - inject_lo) * rng.random()
        z = z_bottom
        fraction = rng.random()
        n = 0
        while True:
            if n == max_parts:
                stuck += 1
                break
            sx, sz, weight = table_part(rng, rule, table_row_at(values, t_x0, t_z0, t_hx, t_hz,
                                                                 x, z),
                                        inv_n, inv_root, part, length, back, n, fraction)
            n += 1
            xe, ze, mx, mz, px, pz = box_step(x, z, sx, sz, x_left, x_right, z_bottom)
            if mz < z_top:
                ix = bin_index(mx, bins_x0, inv_hx, sums.shape[0])
                iz = bin_index(mz, bins_z0, inv_hz, sums.shape[1])
                sums[ix, iz, 0] += weight
                sums[ix, iz, 1] += px * sx
                sums[ix, iz, 2] += pz * sz
            if ze >= z_top:
                exited += 1
                break
            x = xe
            z = ze
        parts += n
    return exited, stuck, parts


@kernel
def table_moment_field(values, x0, z0, hx, hz, rule, step, backward, substeps, xs, zs):
    """Mean and covariance of one step (all its ``substeps`` parts) of ``rule`` at points
    (xs[k], zs[k]) from the same interpolated rows as ``walk_box_table``: shape
    (len(xs), 5) = m_x, m_z, C_xx, C_xz, C_zz."""
    out = np.empty((xs.shape[0], 5))
    for k in range(xs.shape[0]):
        m = rule_moments(rule, table_row_at(values, x0, z0, hx, hz, xs[k], zs[k]), 1.0, step,
                         backward, substeps)
        for j in range(5):
            out[k, j] = m[j]
    return out
