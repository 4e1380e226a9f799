"""Closed 3D box walks: walls at x_left, x_right, bottom z_bottom and surface z_top all
reflecting, periodic along y (the linear split-bottom cell). Nothing depends on y, so the
state is (x, z) and the y displacement is only credited to the flux.

Each spot step, seed rule ΔR = L (d(x) + ξ) in 3D with d tabulated over x (nearest node), is
taken in ``substeps`` equal parts, each credited at its (folded) midpoint like the 2D walks:
1/n of a unit of time to the occupancy and the part's displacement to the flux.
"""
import numpy as np

from .jit import kernel
from .steps import linear_cell_drift, seed_rule_step
from .fold import bin_index, reflect_into


@kernel
def walk_closed_box(rng, x_start, z_start, burn_in, steps, substeps, step,
                    x_left, x_right, z_bottom, z_top, drift_table, table_x0, table_dx,
                    bins_x0, bins_z0, bins_hx, bins_hz, sums):
    """Walk each spot from (x_start[k], z_start[k]); ``sums[ix, iz]`` accumulates
    (occupancy, ΔR_x, ΔR_y, ΔR_z) over the ``steps`` recorded spot steps after ``burn_in``.
    Returns the number of recorded spot steps."""
    nx = sums.shape[0]
    nz = sums.shape[1]
    inv_hx = 1.0 / bins_hx
    inv_hz = 1.0 / bins_hz
    inv_dx = 1.0 / table_dx
    last = drift_table.shape[0] - 1
    inv_n = 1.0 / substeps
    inv_root = 1.0 / np.sqrt(substeps)
    part = step * inv_root
    start_recording = burn_in * substeps
    for k in range(x_start.shape[0]):
        x = x_start[k]
        z = z_start[k]
        for t in range((burn_in + steps) * substeps):
            i = min(max(int((x - table_x0) * inv_dx + 0.5), 0), last)
            # a part is a seed-rule step of L/√n with drift d/√n: L (d/n + ξ/√n)
            sx, sz = seed_rule_step(drift_table[i, 0] * inv_root, drift_table[i, 2] * inv_root,
                                    part, rng.standard_normal(), rng.standard_normal())
            sy, _ = seed_rule_step(drift_table[i, 1] * inv_root, 0.0, part,
                                   rng.standard_normal(), 0.0)
            if t >= start_recording:
                mx, px = reflect_into(x + 0.5 * sx, x_left, x_right)
                mz, pz = reflect_into(z + 0.5 * sz, z_bottom, z_top)
                ix = bin_index(mx, bins_x0, inv_hx, nx)
                iz = bin_index(mz, bins_z0, inv_hz, nz)
                sums[ix, iz, 0] += inv_n
                sums[ix, iz, 1] += px * sx
                sums[ix, iz, 2] += sy
                sums[ix, iz, 3] += pz * sz
            x, _ = reflect_into(x + sx, x_left, x_right)
            z, _ = reflect_into(z + sz, z_bottom, z_top)
    return x_start.shape[0] * steps


@kernel
def linear_cell_table(xs, alpha, shear_drift, shear_width):
    """The drift vector at the nodes ``xs``, shape (len(xs), 3)."""
    out = np.empty((xs.shape[0], 3))
    for k in range(xs.shape[0]):
        out[k, 0], out[k, 1], out[k, 2] = linear_cell_drift(xs[k], alpha, shear_drift,
                                                            shear_width)
    return out
