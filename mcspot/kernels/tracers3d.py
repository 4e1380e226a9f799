"""Grain tracers in the closed 3D box (linear split-bottom cell): walls at x_left, x_right,
bottom z_bottom and surface z_top reflecting, periodic along y with period ``length``.

A walk part ΔR credited at m moves each tracer p with |p − m| < R (nearest periodic image
in y) by Δp = −w(|p − m|) ΔR, all tracers from their positions before the part.

Neighbour search: a cell list of cells at least R on a side, as doubly linked lists, so
that a tracer within R of m lies in the 3 × 3 × 3 cells around m's cell. A part first
gathers the tracers within R (positions before the part), then moves them and relinks
those that changed cell. ``cells`` = (head, nxt, prv, cell_of, hits, hit_w, geo, dims):
head[c] the first tracer of cell c (−1: empty), nxt/prv the list links, cell_of the cell of
each tracer, hits/hit_w scratch for the gathered tracers and their w; geo = (x0, z0, hx,
hy, hz, length), dims = (ncx, ncy, ncz); cell (a, b, c) = (a·ncy + b)·ncz + c
(``physics.tracers.box_cells_3d`` builds it); the kernels read geo and dims once, into a
``CellGrid3D`` (``cell_grid``).
"""
from collections import namedtuple

from .jit import inline_kernel, kernel
from .fold import bin_index, reflect_into
from .tracers import anchor_at, influence

CellGrid3D = namedtuple("CellGrid3D", ["x0", "z0", "inv_hx", "inv_hy", "inv_hz", "length",
                                       "ncx", "ncy", "ncz"])
# the closed box of ``move_tracers_box3d`` (a plain tuple in this order works too)
ClosedBox = namedtuple("ClosedBox", ["x_left", "x_right", "z_bottom", "z_top"])


@inline_kernel
def cell_grid(cells):
    """The cell geometry of a 3D cell list, by name: a ``CellGrid3D``."""
    _, _, _, _, _, _, geo, dims = cells
    return CellGrid3D(geo[0], geo[1], 1.0 / geo[2], 1.0 / geo[3], 1.0 / geo[4], geo[5],
                      dims[0], dims[1], dims[2])


@inline_kernel
def period_of(cells):
    """The period along y of a 3D cell list (the tracers' and the spots')."""
    _, _, _, _, _, _, geo, _ = cells
    return geo[5]


@inline_kernel
def cell_of_point(x, y, z, grid):
    a = bin_index(x, grid.x0, grid.inv_hx, grid.ncx)
    b = bin_index(y, 0.0, grid.inv_hy, grid.ncy)
    c = bin_index(z, grid.z0, grid.inv_hz, grid.ncz)
    return (a * grid.ncy + b) * grid.ncz + c


@inline_kernel
def link(i, c, head, nxt, prv, cell_of):
    nxt[i] = head[c]
    prv[i] = -1
    if head[c] >= 0:
        prv[head[c]] = i
    head[c] = i
    cell_of[i] = c


@inline_kernel
def unlink(i, head, nxt, prv, cell_of):
    if prv[i] >= 0:
        nxt[prv[i]] = nxt[i]
    else:
        head[cell_of[i]] = nxt[i]
    if nxt[i] >= 0:
        prv[nxt[i]] = prv[i]


@kernel
def build_cells_3d(tx, ty, tz, cells):
    """Link every tracer into the cell of its position."""
    head, nxt, prv, cell_of, _, _, _, _ = cells
    grid = cell_grid(cells)
    head[:] = -1
    for i in range(tx.shape[0] - 1, -1, -1):
        link(i, cell_of_point(tx[i], ty[i], tz[i], grid), head, nxt, prv, cell_of)


@inline_kernel
def periodic_offset(d, length):
    """``d`` (|d| ≤ length) as its nearest periodic image."""
    if d > 0.5 * length:
        return d - length
    if d < -0.5 * length:
        return d + length
    return d


@kernel
def move_tracers_box3d(parts, part_ids, n_parts, influence_params, tracers, cells, box, tsums,
                       bins):
    """Move the tracers for each of the buffered parts parts[:n_parts], in order: part k is
    ΔR = (parts[k, 3], parts[k, 4], parts[k, 5]) credited at (parts[k, 0], parts[k, 1],
    parts[k, 2]), of spot part_ids[k, 1] (``kernels.tracers.buffer_credit``; the walks
    buffer them: a call per part pays numba's reference counting of its array arguments).
    The tracers within R of the credit point move by −w ΔR: mirrored in the walls, the
    bottom and the surface of ``box`` = (x_left, x_right, z_bottom, z_top) (a ``ClosedBox``
    or a plain tuple), y taken modulo
    the period.
    ``influence_params`` = (kind, R, w0, 1/2σ²), ``tracers`` = (tx, ty, tz, anchor).
    ``tsums[ix, iz]`` (``bins`` = (x0, z0, 1/hx, 1/hz)) accumulates the displacements, in
    the (x, z) bin of the tracer's anchor (``kernels.tracers.anchor_at``: its position
    before the part's spot first moved it). Returns the number of tracer updates."""
    kind, radius, w0, inv_two_sigma2 = influence_params
    tx, ty, tz, anchor = tracers
    x_left, x_right, z_bottom, z_top = box
    bins_x0, bins_z0, inv_hx, inv_hz = bins
    head, nxt, prv, cell_of, hits, hit_w, _, _ = cells
    grid = cell_grid(cells)
    length = grid.length
    ncx, ncy, ncz = grid.ncx, grid.ncy, grid.ncz
    radius2 = radius * radius
    updates = 0
    for p in range(n_parts):
        mx, my, mz = parts[p, 0], parts[p, 1], parts[p, 2]
        dx, dy, dz = parts[p, 3], parts[p, 4], parts[p, 5]
        a = bin_index(mx, grid.x0, grid.inv_hx, ncx)
        b = bin_index(my, 0.0, grid.inv_hy, ncy)
        c = bin_index(mz, grid.z0, grid.inv_hz, ncz)
        # with fewer than 3 cells along y, b − 1 and b + 1 would be one cell, scanned twice
        b_lo, b_hi = (b - 1, b + 1) if ncy >= 3 else (0, ncy - 1)
        found = 0
        for ia in range(max(a - 1, 0), min(a + 1, ncx - 1) + 1):
            for jb in range(b_lo, b_hi + 1):
                ib = jb % ncy
                for ic in range(max(c - 1, 0), min(c + 1, ncz - 1) + 1):
                    i = head[(ia * ncy + ib) * ncz + ic]
                    while i >= 0:
                        rx = tx[i] - mx
                        ry = periodic_offset(ty[i] - my, length)
                        rz = tz[i] - mz
                        r2 = rx * rx + ry * ry + rz * rz
                        if r2 < radius2:
                            hits[found] = i
                            hit_w[found] = influence(kind, r2, radius2, w0, inv_two_sigma2)
                            found += 1
                        i = nxt[i]
        for k in range(found):
            i = hits[k]
            w = hit_w[k]
            cx, cz = anchor_at(i, tx[i], tz[i], part_ids[p, 1], anchor)
            ix = bin_index(cx, bins_x0, inv_hx, tsums.shape[0])
            iz = bin_index(cz, bins_z0, inv_hz, tsums.shape[1])
            tsums[ix, iz, 0] -= w * dx
            tsums[ix, iz, 1] -= w * dy
            tsums[ix, iz, 2] -= w * dz
            x, _ = reflect_into(tx[i] - w * dx, x_left, x_right)
            z, _ = reflect_into(tz[i] - w * dz, z_bottom, z_top)
            y = (ty[i] - w * dy) % length
            tx[i] = x
            ty[i] = y
            tz[i] = z
            cell = cell_of_point(x, y, z, grid)
            if cell != cell_of[i]:
                unlink(i, head, nxt, prv, cell_of)
                link(i, cell, head, nxt, prv, cell_of)
        updates += found
    return updates


@kernel
def record_sample_3d(samples, k, tx, ty, tz):
    """Positions into ``samples[k]``."""
    for i in range(tx.shape[0]):
        samples[k, i, 0] = tx[i]
        samples[k, i, 1] = ty[i]
        samples[k, i, 2] = tz[i]


@kernel
def sample_positions_3d(samples, row, tracers, cells):
    """The tracers' positions into ``samples[row]`` (``record_sample_3d``; the cell list
    keeps them in tracer order): the 3D walk's sample."""
    tx, ty, tz, _ = tracers
    record_sample_3d(samples, row, tx, ty, tz)
