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
    ci = bin_index(mx, x0, inv_h, ncx)
    cj = bin_index(mz, z0, inv_h, ncz)
    reach = int(np.ceil(radius * inv_h))
    radius2 = radius * radius
    found = 0
    # gather first: a tracer moved into a cell not yet visited must not move twice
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
        c = cell_index(x, z, x0, z0, inv_h, ncx, ncz)
        if c != cell[i]:
            unlink(i, head, nxt, prv, cell)
            link(i, c, head, nxt, prv, cell)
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
