"""2D spot walk in a wedge hopper: two plane walls through the (virtual) apex at angles ±θ_w
from the upward axis, the orifice arc r = r_in about the apex at the bottom, the top arc
r = r_out. Positions are (x, q) with q = z − z_apex, so the apex is the origin; polar
coordinates r = |(x, q)|, θ = atan2(x, q) (from the upward axis, positive toward +x).

Spots start on the orifice arc, uniform in θ, walk by the seed rule ΔR = L (d̂ + ξ) or the
slip-line rule (from a table of step parameters, ``walk_box_rule``), are mirrored by the
walls and reflected radially by the orifice arc, and leave once they reach the top arc.
Every part of a step is credited at the folded midpoint of its straight path (as in
``walk2d``): its share of occupancy, and its displacement (reflected with the midpoint)
resolved on the midpoint's r̂ and θ̂, on a polar (r, θ) grid.
"""
import numpy as np

from .fold import bin_index
from .jit import kernel
from .steps import part_sizes
from .walk_box_rule import table_part, table_row_at


@kernel
def fold_into_wedge(x, q, vx, vq, ex, eq, r_in):
    """Fold the point (x, q) into |θ| ≤ θ_w, r ≥ r_in: mirror images in the walls (the
    lines through the apex along (±ex, eq) = (±sin θ_w, cos θ_w)) until inside them, then
    r → 2 r_in − r along the ray if inside the orifice arc. The vector (vx, vq) is reflected
    with the point. Returns (x, q, vx, vq)."""
    for _ in range(10000):          # each pair of mirrors turns θ by 4θ_w toward the wedge
        if x * eq - q * ex > 0.0:   # beyond the right wall's line (θ > θ_w)
            wx, wq = ex, eq
        elif -x * eq - q * ex > 0.0:
            wx, wq = -ex, eq
        else:
            break
        a = 2.0 * (x * wx + q * wq)
        x, q = a * wx - x, a * wq - q
        b = 2.0 * (vx * wx + vq * wq)
        vx, vq = b * wx - vx, b * wq - vq
    r = np.sqrt(x * x + q * q)
    if r < r_in:
        if r == 0.0:
            return 0.0, r_in, vx, -vq
        ux = x / r
        uq = q / r
        scale = (2.0 * r_in - r) / r
        x *= scale
        q *= scale
        vr = 2.0 * (vx * ux + vq * uq)
        vx -= vr * ux
        vq -= vr * uq
    return x, q, vx, vq


@kernel
def walk_hopper(rng, n_spots, step, backward, substeps, rule, wedge, table, bins, sums,
                max_steps):
    """Walk ``n_spots`` spots by ``rule`` (``steps.SEED_RULE`` or ``SLIPLINE_RULE``) in the
    wedge, each step in ``substeps`` parts (``steps.part_sizes``; the slip-line rule's
    backward fraction ``backward``).

    ``wedge`` = (θ_w, r_in, r_out); ``table`` = (values, r0, θ0, hr, hθ): the rule's step
    parameters (``steps.row_of``; vectors in (x, z) components) on polar nodes
    (r0 + i hr, θ0 + j hθ), read by ``walk_box_rule.table_row_at`` at the spot's (r, θ);
    ``bins`` = (r0, θ0, hr, hθ) of ``sums[ir, iθ]``, which accumulates (occupancy,
    ΔR·r̂, ΔR·θ̂) at the parts' folded midpoints, 1/n of a step of occupancy per part. A
    spot's first part is a uniform fraction of a part (as in ``walk_box_rule``). A spot
    still inside after ``max_steps`` steps is stopped and counted as stuck.

    Returns (spots exited, spots stuck, parts taken).
    """
    half_angle, r_in, r_out = wedge
    values, t_r0, t_t0, t_hr, t_ht = table
    b_r0, b_t0, b_hr, b_ht = bins
    inv_n, inv_root, part, length, back = part_sizes(step, backward, substeps)
    inv_hr = 1.0 / b_hr
    inv_ht = 1.0 / b_ht
    nr = sums.shape[0]
    nt = sums.shape[1]
    ex = np.sin(half_angle)
    eq = np.cos(half_angle)
    max_parts = max_steps * substeps
    exited = 0
    stuck = 0
    parts = 0
    for _ in range(n_spots):
        theta = half_angle * (2.0 * rng.random() - 1.0)
        x = r_in * np.sin(theta)
        q = r_in * np.cos(theta)
        fraction = rng.random()
        n = 0
        while True:
            if n == max_parts:
                stuck += 1
                break
            row = table_row_at(values, t_r0, t_t0, t_hr, t_ht, np.sqrt(x * x + q * q),
                               np.arctan2(x, q))
            sx, sz, weight = table_part(rng, rule, row, inv_n, inv_root, part, length, back, n,
                                        fraction)
            n += 1
            mx, mq, vx, vq = fold_into_wedge(x + 0.5 * sx, q + 0.5 * sz, sx, sz, ex, eq, r_in)
            rm = np.sqrt(mx * mx + mq * mq)
            if rm < r_out:
                ir = bin_index(rm, b_r0, inv_hr, nr)
                it = bin_index(np.arctan2(mx, mq), b_t0, inv_ht, nt)
                sums[ir, it, 0] += weight
                sums[ir, it, 1] += (vx * mx + vq * mq) / rm
                sums[ir, it, 2] += (vx * mq - vq * mx) / rm
            x, q, _, _ = fold_into_wedge(x + sx, q + sz, 0.0, 0.0, ex, eq, r_in)
            if x * x + q * q >= r_out * r_out:
                exited += 1
                break
        parts += n
    return exited, stuck, parts
