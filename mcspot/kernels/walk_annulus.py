"""2D spot walks in a closed annulus R_i < r < R_o with reflecting walls (Couette cell).

The stress field enters through a table of ψ(r) (the major principal stress angle from r̂,
linearly interpolated); the bias is b = −r̂ (toward the inner wall, along ∇P). Each spot
step is taken as ``substeps`` equal parts (1: the seed paper's walk). Each part is
credited, like the box walk, at a point of its path: a fraction ``credit_fraction`` along it
(0.5, the midpoint rule; 0 credits the start point, which tests use to show why not): 1/n of
a unit of time to the occupancy and the part's displacement, in the (r̂, θ̂) frame of the
credit point, to the flux. Walls reflect radially: r → 2R − r at fixed angle; a credit
point beyond a wall is reflected the same way, with the radial component flipped.
"""
import numpy as np

from .jit import kernel
from .steps import (mcp_drift_direction, seed_rule_moments, seed_rule_substep, slipline_rule_moments,
                    slipline_rule_step, slipline_substep)

SEED_RULE = 0
SLIPLINE_RULE = 1


@kernel
def table_lookup(table, origin, spacing, r):
    """Linear interpolation in a table on a uniform grid, clamped at its ends."""
    t = (r - origin) / spacing
    last = table.shape[0] - 1
    if t <= 0.0:
        return table[0]
    if t >= last:
        return table[last]
    i = int(t)
    f = t - i
    return table[i] * (1.0 - f) + table[i + 1] * f


@kernel
def reflect_radially(r, r_in, r_out):
    """Radius folded into [r_in, r_out] and the ±1 parity of the radial direction."""
    if r > r_out:
        return 2.0 * r_out - r, -1.0
    if r < r_in:
        return 2.0 * r_in - r, -1.0
    return r, 1.0


@kernel
def annulus_step(rule, psi, sin_phi, eps, step, backward, substeps, rng):
    """One part of a spot step, as (radial, azimuthal) components at the spot."""
    if rule == SEED_RULE:
        d_r, d_t = mcp_drift_direction(psi, sin_phi, -1.0, 0.0)
        return seed_rule_substep(d_r, d_t, step, substeps, rng.standard_normal(),
                                 rng.standard_normal())
    length, back = slipline_substep(step, backward, substeps)
    return slipline_rule_step(psi, eps, -1.0, 0.0, length, back, rng.random(), rng.random())


@kernel
def walk_annulus(rng, rule, x_start, y_start, burn_in, steps, substeps, step, backward,
                 r_in, r_out, psi_table, table_r0, table_dr, sin_phi, eps, credit_fraction,
                 bins_r0, bins_hr, bins_htheta, sums):
    """Walk each spot from (x_start[k], y_start[k]) for ``burn_in`` unrecorded and ``steps``
    recorded spot steps. ``sums[ir, itheta]`` accumulates (occupancy, ΔR_r, ΔR_θ).
    Returns the number of recorded spot steps."""
    nr = sums.shape[0]
    nt = sums.shape[1]
    two_pi = 2.0 * np.pi
    inv_n = 1.0 / substeps
    start_recording = burn_in * substeps
    total = (burn_in + steps) * substeps
    for k in range(x_start.shape[0]):
        x = x_start[k]
        y = y_start[k]
        for t in range(total):
            r = np.sqrt(x * x + y * y)
            erx = x / r
            ery = y / r
            psi = table_lookup(psi_table, table_r0, table_dr, r)
            s_r, s_t = annulus_step(rule, psi, sin_phi, eps, step, backward, substeps, rng)
            dx = s_r * erx - s_t * ery
            dy = s_r * ery + s_t * erx
            if t >= start_recording:
                cx = x + credit_fraction * dx
                cy = y + credit_fraction * dy
                rc = np.sqrt(cx * cx + cy * cy)
                folded, parity = reflect_radially(rc, r_in, r_out)
                ux = cx / rc
                uy = cy / rc
                ir = min(max(int((folded - bins_r0) / bins_hr), 0), nr - 1)
                it = 0
                if nt > 1:
                    theta = np.arctan2(cy, cx)
                    if theta < 0.0:
                        theta += two_pi
                    it = min(int(theta / bins_htheta), nt - 1)
                sums[ir, it, 0] += inv_n
                sums[ir, it, 1] += parity * (dx * ux + dy * uy)
                sums[ir, it, 2] += dy * ux - dx * uy
            x += dx
            y += dy
            re = np.sqrt(x * x + y * y)
            folded, _ = reflect_radially(re, r_in, r_out)
            if folded != re:
                x *= folded / re
                y *= folded / re
    return x_start.shape[0] * steps


@kernel
def annulus_moment_field(rule, psi_table, table_r0, table_dr, radii, sin_phi, eps, step,
                         backward, substeps):
    """Mean and covariance of one spot step (all its parts) at each radius, in the local
    (r̂, θ̂) frame, for the continuum: shape (len(radii), 5) = m_r, m_θ, C_rr, C_rθ, C_θθ.
    ψ comes from the same table lookup as in ``walk_annulus``."""
    out = np.empty((radii.shape[0], 5))
    for k in range(radii.shape[0]):
        psi = table_lookup(psi_table, table_r0, table_dr, radii[k])
        if rule == SEED_RULE:
            d_r, d_t = mcp_drift_direction(psi, sin_phi, -1.0, 0.0)
            m = seed_rule_moments(d_r, d_t, step)
        else:
            m = slipline_rule_moments(psi, eps, -1.0, 0.0, step, backward, substeps)
        for j in range(5):
            out[k, j] = m[j]
    return out
