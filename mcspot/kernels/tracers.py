"""Grain tracers moved by spot steps: influence functions and cell lists.

A spot step ΔR credited at point m (the folded midpoint, see ``walk2d.box_step``) moves each
tracer p with |p − m| < R by Δp = −w(|p − m|) ΔR, all tracers from their positions before
the step. Tracers are kept in a cell list (cells at least R wide, doubly linked lists per
cell, updated whenever a tracer changes cell), so a step costs the tracers in the 3×3 cells
around m, not all tracers.

Tracer state, as arrays: positions ``tx``, ``tz``; ``exit_step`` (−1 while inside, else the
global spot step at which the tracer left through the orifice); the cell list ``head``
(per cell, first tracer or −1), ``nxt``, ``prv``, ``cell``; ``near``, a scratch buffer.
"""
import numpy as np

from .jit import kernel
from .fold import bin_index, reflect_into

UNIFORM = 0
GAUSSIAN = 1


@kernel
def influence(kind, r2, radius2, w0, inv_two_sigma2):
    """w at squared distance ``r2``: ``w0`` inside the radius (uniform), or
    ``w0 exp(−r2 / 2σ²)`` (Gaussian truncated at the radius); 0 outside."""
    if r2 >= radius2:
        return 0.0
    if kind == UNIFORM:
        return w0
    return w0 * np.exp(-r2 * inv_two_sigma2)


@kernel
def influence_field(kind, r2, radius2, w0, inv_two_sigma2):
    """``influence`` at every squared distance of the flat array ``r2`` (for the continuum
    side, which smooths the bare fields with the same w)."""
    out = np.empty(r2.shape[0])
    for k in range(r2.shape[0]):
        out[k] = influence(kind, r2[k], radius2, w0, inv_two_sigma2)
    return out


@kernel
def cell_index(x, z, x0, z0, inv_h, ncx, ncz):
    return bin_index(x, x0, inv_h, ncx) * ncz + bin_index(z, z0, inv_h, ncz)


@kernel
def link(i, c, head, nxt, prv, cell):
    first = head[c]
    nxt[i] = first
    prv[i] = -1
    if first >= 0:
        prv[first] = i
    head[c] = i
    cell[i] = c


@kernel
def unlink(i, head, nxt, prv, cell):
    c = cell[i]
    if prv[i] >= 0:
        nxt[prv[i]] = nxt[i]
    else:
        head[c] = nxt[i]
    if nxt[i] >= 0:
        prv[nxt[i]] = prv[i]
    cell[i] = -1


@kernel
def build_cells(tx, tz, exit_step, x0, z0, h, ncx, ncz, head, nxt, prv, cell):
    """Put every tracer still inside into its cell (``head`` of length ncx·ncz)."""
    head[:] = -1
    inv_h = 1.0 / h
    for i in range(tx.shape[0]):
        cell[i] = -1
        if exit_step[i] < 0:
            link(i, cell_index(tx[i], tz[i], x0, z0, inv_h, ncx, ncz), head, nxt, prv, cell)


@kernel
def gather(mx, mz, radius, tx, tz, head, nxt, x0, z0, inv_h, ncx, ncz, near):
    """Indices of the tracers within ``radius`` of (mx, mz) into ``near``; returns how many.

    All are gathered before any moves: a tracer moved into a cell not yet visited must not
    move twice."""
    ci = bin_index(mx, x0, inv_h, ncx)
    cj = bin_index(mz, z0, inv_h, ncz)
    reach = int(np.ceil(radius * inv_h))
    radius2 = radius * radius
    found = 0
    for a in range(max(ci - reach, 0), min(ci + reach + 1, ncx)):
        for b in range(max(cj - reach, 0), min(cj + reach + 1, ncz)):
            i = head[a * ncz + b]
            while i >= 0:
                rx = tx[i] - mx
                rz = tz[i] - mz
                if rx * rx + rz * rz < radius2:
                    near[found] = i
                    found += 1
                i = nxt[i]
    return found


@kernel
def relink(i, x, z, head, nxt, prv, cell, x0, z0, inv_h, ncx, ncz):
    """Tracer ``i`` now at (x, z): into its new cell's list if it changed cell."""
    c = cell_index(x, z, x0, z0, inv_h, ncx, ncz)
    if c != cell[i]:
        unlink(i, head, nxt, prv, cell)
        link(i, c, head, nxt, prv, cell)


@kernel
def move_tracers(mx, mz, dx, dz, kind, radius, w0, inv_two_sigma2,
                 tx, tz, exit_step, head, nxt, prv, cell, x0, z0, h, ncx, ncz, near,
                 x_left, x_right, z_bottom, z_top, exit_lo, exit_hi, step_index,
                 tsums, bins_x0, bins_z0, inv_hx, inv_hz):
    """Move the tracers near credit point (mx, mz) by −w ΔR for the step ΔR = (dx, dz).

    Tracers stay between the walls and above the bottom (mirror reflection); one that
    crosses the bottom within [exit_lo, exit_hi] is discharged: its ``exit_step`` becomes
    ``step_index`` and it leaves the cell list. One pushed above ``z_top`` is reflected
    back. ``tsums[ix, iz]`` accumulates the displacements, in the bin of the tracer's
    position before the move. Returns the number of tracers moved.
    """
    inv_h = 1.0 / h
    radius2 = radius * radius
    found = gather(mx, mz, radius, tx, tz, head, nxt, x0, z0, inv_h, ncx, ncz, near)
    for k in range(found):
        i = near[k]
        rx = tx[i] - mx
        rz = tz[i] - mz
        w = influence(kind, rx * rx + rz * rz, radius2, w0, inv_two_sigma2)
        ix = bin_index(tx[i], bins_x0, inv_hx, tsums.shape[0])
        iz = bin_index(tz[i], bins_z0, inv_hz, tsums.shape[1])
        tsums[ix, iz, 0] -= w * dx
        tsums[ix, iz, 1] -= w * dz
        x = tx[i] - w * dx
        z = tz[i] - w * dz
        if not x_left <= x <= x_right:
            x, _ = reflect_into(x, x_left, x_right)
        if z < z_bottom:
            if exit_lo <= x <= exit_hi:
                tx[i] = x
                tz[i] = z
                exit_step[i] = step_index
                unlink(i, head, nxt, prv, cell)
                continue
            z = 2.0 * z_bottom - z
        elif z > z_top:
            z = 2.0 * z_top - z
        tx[i] = x
        tz[i] = z
        relink(i, x, z, head, nxt, prv, cell, x0, z0, inv_h, ncx, ncz)
    return found


@kernel
def polar_bin(x, y, r, bins_r0, inv_hr, nr, htheta, nt):
    """(radial, azimuthal) bin of the point (x, y) at radius r: radial bins from
    ``bins_r0`` of width 1/inv_hr, ``nt`` azimuthal bins of ``htheta`` from θ = 0."""
    ir = min(max(int((r - bins_r0) * inv_hr), 0), nr - 1)
    it = 0
    if nt > 1:
        theta = np.arctan2(y, x)
        if theta < 0.0:
            theta += 2.0 * np.pi
        it = min(int(theta / htheta), nt - 1)
    return ir, it


@kernel
def move_tracers_annulus(mx, my, dx, dy, kind, radius, w0, inv_two_sigma2,
                         tx, ty, head, nxt, prv, cell, x0, y0, h, ncx, ncy, near,
                         r_in, r_out, tsums, bins_r0, inv_hr, htheta):
    """Move the tracers near credit point (mx, my) by −w ΔR for the step ΔR = (dx, dy)
    (Cartesian), inside the annulus r_in < r < r_out (radial reflection, r → 2R − r).
    ``tsums[ir, itheta]`` accumulates the displacements' (r̂, θ̂) components, in the bin and
    frame of the tracer's position before the move. Returns the number of tracers moved."""
    inv_h = 1.0 / h
    radius2 = radius * radius
    found = gather(mx, my, radius, tx, ty, head, nxt, x0, y0, inv_h, ncx, ncy, near)
    nr = tsums.shape[0]
    nt = tsums.shape[1]
    for k in range(found):
        i = near[k]
        x = tx[i]
        y = ty[i]
        rx = x - mx
        ry = y - my
        w = influence(kind, rx * rx + ry * ry, radius2, w0, inv_two_sigma2)
        r = np.sqrt(x * x + y * y)
        ux = x / r
        uy = y / r
        ir, it = polar_bin(x, y, r, bins_r0, inv_hr, nr, htheta, nt)
        px = -w * dx
        py = -w * dy
        tsums[ir, it, 0] += px * ux + py * uy
        tsums[ir, it, 1] += py * ux - px * uy
        x += px
        y += py
        e = np.sqrt(x * x + y * y)
        if e > r_out:
            x *= (2.0 * r_out - e) / e
            y *= (2.0 * r_out - e) / e
        elif e < r_in:
            x *= (2.0 * r_in - e) / e
            y *= (2.0 * r_in - e) / e
        tx[i] = x
        ty[i] = y
        relink(i, x, y, head, nxt, prv, cell, x0, y0, inv_h, ncx, ncy)
    return found


@kernel
def record_sample(samples, k, tx, tz, exit_step):
    """Positions into ``samples[k]`` (NaN for discharged tracers)."""
    for i in range(tx.shape[0]):
        if exit_step[i] < 0:
            samples[k, i, 0] = tx[i]
            samples[k, i, 1] = tz[i]
        else:
            samples[k, i, 0] = np.nan
            samples[k, i, 1] = np.nan
