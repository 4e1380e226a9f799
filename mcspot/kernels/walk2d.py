"""2D spot walks in a box with reflecting side walls and bottom and an absorbing top.

Spots are independent: each is walked from injection to exit. Every step is credited at
the midpoint of its path (physics notes §3): one unit of time to the occupancy, and the
displacement ΔR to the flux. Crediting both at the same point makes them obey
J = m ρ − ∇·(D ρ) exactly for Gaussian steps (docs/physics.md §2); occupancy
binned at the start of the step would be the density smeared by half a step, off by O(L).
For a step reflected by a wall the path is the broken line: it is credited at the folded
midpoint of the straight (unreflected) path, with each reflected component of ΔR flipped
(the direction of motion there). A step whose midpoint lies beyond the absorbing top is not
credited.
"""
import numpy as np

from .jit import kernel
from .steps import drift_direction, seed_rule_step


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
def walk_box_seed_rule(rng, n_spots, step,
                       x_left, x_right, z_bottom, z_top, inject_lo, inject_hi,
                       field, field_x0, field_z0, field_hx, field_hz,
                       bins_x0, bins_z0, bins_hx, bins_hz, sums, max_steps):
    """Walk ``n_spots`` spots with the seed rule ΔR = L (d̂(x) + ξ).

    Spots start at z_bottom, uniform on [inject_lo, inject_hi], and leave when they reach
    z_top. ``sums[ix, iz]`` (regular bins from (bins_x0, bins_z0) with spacings
    (bins_hx, bins_hz)) accumulates (occupancy, ΔR_x, ΔR_z) credited at step midpoints.
    A spot still inside after ``max_steps`` steps is stopped and counted as stuck.

    Returns (spots exited, spots stuck, steps taken).
    """
    nx = sums.shape[0]
    nz = sums.shape[1]
    inv_hx = 1.0 / bins_hx
    inv_hz = 1.0 / bins_hz
    constant_drift = field.shape[0] == 1 and field.shape[1] == 1
    dx, dz = drift_direction(field, field_x0, field_z0, field_hx, field_hz, 0.0, 0.0)
    exited = 0
    stuck = 0
    steps = 0
    for _ in range(n_spots):
        x = inject_lo + (inject_hi - inject_lo) * rng.random()
        z = z_bottom
        n = 0
        while True:
            if n == max_steps:
                stuck += 1
                break
            if not constant_drift:
                dx, dz = drift_direction(field, field_x0, field_z0, field_hx, field_hz, x, z)
            sx, sz = seed_rule_step(dx, dz, step, rng.standard_normal(), rng.standard_normal())
            n += 1
            xe = x + sx
            ze = z + sz
            mx = x + 0.5 * sx
            mz = z + 0.5 * sz
            px = 1.0
            pz = 1.0
            # the midpoint lies between two points inside the walls unless the end is outside
            if not x_left <= xe <= x_right:
                mx, px = reflect_into(mx, x_left, x_right)
                xe, _ = reflect_into(xe, x_left, x_right)
            if ze < z_bottom:
                ze = 2.0 * z_bottom - ze
                if mz < z_bottom:
                    mz = 2.0 * z_bottom - mz
                    pz = -1.0
            if mz < z_top:
                ix = bin_index(mx, bins_x0, inv_hx, nx)
                iz = bin_index(mz, bins_z0, inv_hz, nz)
                sums[ix, iz, 0] += 1.0
                sums[ix, iz, 1] += px * sx
                sums[ix, iz, 2] += pz * sz
            x = xe
            z = ze
            if z >= z_top:
                exited += 1
                break
        steps += n
    return exited, stuck, steps
