"""Grain tracers moved by spot steps: influence functions and sorted cells.

A spot step ΔR credited at point m (the folded midpoint, see ``walk2d.box_step``) moves each
tracer p with |p − m| < R by Δp = −w(|p − m|) ΔR, all tracers from their positions before
the step.

Neighbour search: the tracers still inside are sorted by cell (a counting sort), with their
positions copied in that order, so that the tracers of a column of cells lie in one
contiguous run of slots. A tracer keeps its slot when it moves, so one pass over the slots
tests every tracer once, at its position before the step. While every tracer lies within
the skin s of where it was sorted, every tracer within R of m was within R + s of m at the
sort, so the search scans the cells that meet the disk of radius R + s around m. A tracer
that moves further than s leaves its slot for a short "loose" list, scanned in full at every
step; when that list is full, everything is sorted again. (Re-sorting at once measured
slower: the tracers above the orifice are moved by nearly every spot.)

Tracer state, as arrays: positions ``tx``, ``tz`` (in tracer order; up to date for loose
and discharged tracers, and for the others after ``sync_positions``), ``exit_step`` (−1
while inside, else the global spot step at which the tracer left through the orifice). The
sorted cells, ``cells`` = (order, sx, sz, bx, bz, start, x0, z0, hx, ncx, ncz, reach, loose,
hz): slot j holds tracer order[j] at (sx[j], sz[j]), sorted there from (bx[j], bz[j]) (a
slot left by its tracer holds +inf); cells of hx × hz from (x0, z0), cell (a, b) = a·ncz + b,
so a column a is one run of slots; the slots of cell c are start[c] .. start[c+1] − 1
(start[ncx·ncz]: how many there are); reach = R + s; loose[0] is the number of loose
tracers, loose[1 ..] their indices.
"""
import numpy as np

from .jit import inline_kernel, kernel
from .fold import bin_index, reflect_into

UNIFORM = 0
GAUSSIAN = 1


@inline_kernel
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
def build_cells(tx, tz, exit_step, cells):
    """Sort the tracers still inside by cell (counting sort), from ``tx``, ``tz``; the
    loose list is emptied."""
    order, sx, sz, bx, bz, start, x0, z0, hx, ncx, ncz, reach, loose, hz = cells
    inv_hx = 1.0 / hx
    inv_hz = 1.0 / hz
    start[:] = 0
    loose[0] = 0
    n = tx.shape[0]
    key = np.empty(n, dtype=np.int64)
    for i in range(n):
        if exit_step[i] < 0:
            key[i] = (bin_index(tx[i], x0, inv_hx, ncx) * ncz
                      + bin_index(tz[i], z0, inv_hz, ncz))
            start[key[i] + 1] += 1
    for c in range(ncx * ncz):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    for i in range(n):
        if exit_step[i] < 0:
            j = fill[key[i]]
            fill[key[i]] += 1
            order[j] = i
            sx[j] = tx[i]
            sz[j] = tz[i]
            bx[j] = tx[i]
            bz[j] = tz[i]


@kernel
def sync_positions(tx, tz, exit_step, cells):
    """Positions of the tracers still in their slots into ``tx``, ``tz``."""
    order, sx, sz = cells[0], cells[1], cells[2]
    for j in range(cells[5][-1]):
        if sx[j] < np.inf:
            tx[order[j]] = sx[j]
            tz[order[j]] = sz[j]


@inline_kernel
def column_range(mx, cells):
    """The columns (x cells) that meet the reach disk around x = mx: (first, last)."""
    inv_h = 1.0 / cells[8]
    return (bin_index(mx - cells[11], cells[6], inv_h, cells[9]),
            bin_index(mx + cells[11], cells[6], inv_h, cells[9]))


@inline_kernel
def column_slots(a, mx, mz, cells):
    """The slots of column a in the cells that meet the reach disk around (mx, mz):
    (first, end), empty if none."""
    start, x0, z0, h, ncz, reach = cells[5], cells[6], cells[7], cells[8], cells[10], cells[11]
    inv_hz = 1.0 / cells[13]
    gap = max(0.0, max(x0 + a * h - mx, mx - (x0 + (a + 1) * h)))
    if gap > reach:
        return 0, 0
    half = np.sqrt(reach * reach - gap * gap)
    return (start[a * ncz + bin_index(mz - half, z0, inv_hz, ncz)],
            start[a * ncz + bin_index(mz + half, z0, inv_hz, ncz) + 1])


@inline_kernel
def leave_slot(j, x, z, tx, tz, cells):
    """Slot j's tracer, now at (x, z), further than the skin from where it was sorted:
    joins the loose list. Returns whether all must be sorted again (the list was full)."""
    order, sx, sz, loose = cells[0], cells[1], cells[2], cells[12]
    if loose[0] == loose.shape[0] - 1:
        # full: it stays (this step has tested the slot already) until all are sorted
        # again at the end of the step
        sx[j] = x
        sz[j] = z
        return True
    i = order[j]
    tx[i] = x
    tz[i] = z
    sx[j] = np.inf
    sz[j] = np.inf
    loose[0] += 1
    loose[loose[0]] = i
    return False


@inline_kernel
def box_tracer_move(x, z, ix, iz, w, dx, dz, x_left, x_right, z_bottom, z_top, exit_lo,
                    exit_hi, tsums):
    """One tracer at (x, z) moved by −w ΔR in the silo: its displacement into
    ``tsums[ix, iz]`` (its anchor's bin; a flat view of tsums made per step, indexed by one
    flat bin, measured 15 % slower); mirrored in the walls, the bottom and the free surface,
    unless it crosses the bottom within [exit_lo, exit_hi]. Returns (x, z, discharged)."""
    tsums[ix, iz, 0] -= w * dx
    tsums[ix, iz, 1] -= w * dz
    x -= w * dx
    z -= w * dz
    if not x_left <= x <= x_right:
        x, _ = reflect_into(x, x_left, x_right)
    if z < z_bottom:
        if exit_lo <= x <= exit_hi:
            return x, z, True
        z = 2.0 * z_bottom - z
    elif z > z_top:
        z = 2.0 * z_top - z
    return x, z, False


@inline_kernel
def anchor_at(i, x, z, spot, anchor):
    """Tracer i's anchor: where it was when spot number ``spot`` first moved it (set now,
    at (x, z), if this is that first move)."""
    ax, az, last = anchor
    if last[i] != spot:
        last[i] = spot
        ax[i] = x
        az[i] = z
        return x, z
    return ax[i], az[i]


@inline_kernel
def move_tracers(mx, mz, dx, dz, kind, radius, w0, inv_two_sigma2, tx, tz, exit_step,
                 anchor, spot, cells, x_left, x_right, z_bottom, z_top, exit_lo, exit_hi,
                 step_index, tsums, bins_x0, bins_z0, inv_hx, inv_hz):
    """Move the tracers near credit point (mx, mz) by −w ΔR for the step ΔR = (dx, dz).

    Tracers stay between the walls and above the bottom (mirror reflection); one that
    crosses the bottom within [exit_lo, exit_hi] is discharged: its ``exit_step`` becomes
    ``step_index``, its exit position goes to ``tx``, ``tz``, and it leaves its slot.
    One pushed above ``z_top`` is reflected back. ``tsums[ix, iz]`` accumulates the
    displacements, in the bin of the tracer's anchor: its position before the current spot
    ``spot`` first moved it (docs/physics.md §7). The anchor only picks that bin, so
    ``anchor[i]`` keeps (the spot that set it, ix, iz). Returns the number of tracers
    moved.
    """
    order, sx, sz, bx, bz, loose = cells[0], cells[1], cells[2], cells[3], cells[4], cells[12]
    nbx, nbz = tsums.shape[0], tsums.shape[1]
    skin2 = (cells[11] - radius) ** 2
    radius2 = radius * radius
    found = 0
    full = False
    # the loose tracers first: those that join the list during this step have moved
    for k in range(1, loose[0] + 1):
        i = loose[k]
        rx = tx[i] - mx
        rz = tz[i] - mz
        r2 = rx * rx + rz * rz
        if r2 >= radius2 or exit_step[i] >= 0:
            continue
        found += 1
        w = influence(kind, r2, radius2, w0, inv_two_sigma2)
        if anchor[i, 0] != spot:
            anchor[i, 0] = spot
            anchor[i, 1] = bin_index(tx[i], bins_x0, inv_hx, nbx)
            anchor[i, 2] = bin_index(tz[i], bins_z0, inv_hz, nbz)
        tx[i], tz[i], gone = box_tracer_move(tx[i], tz[i], anchor[i, 1], anchor[i, 2], w, dx,
                                             dz, x_left, x_right, z_bottom, z_top, exit_lo,
                                             exit_hi, tsums)
        if gone:
            exit_step[i] = step_index
    a0, a1 = column_range(mx, cells)
    for a in range(a0, a1 + 1):
        first, end = column_slots(a, mx, mz, cells)
        for j in range(first, end):
            rx = sx[j] - mx
            rz = sz[j] - mz
            r2 = rx * rx + rz * rz
            if r2 >= radius2:
                continue
            found += 1
            w = influence(kind, r2, radius2, w0, inv_two_sigma2)
            i = order[j]
            x = sx[j]
            z = sz[j]
            if anchor[i, 0] != spot:
                anchor[i, 0] = spot
                anchor[i, 1] = bin_index(x, bins_x0, inv_hx, nbx)
                anchor[i, 2] = bin_index(z, bins_z0, inv_hz, nbz)
            x, z, gone = box_tracer_move(x, z, anchor[i, 1], anchor[i, 2], w, dx, dz, x_left,
                                         x_right, z_bottom, z_top, exit_lo, exit_hi, tsums)
            if gone:
                tx[i] = x
                tz[i] = z
                exit_step[i] = step_index
                sx[j] = np.inf
                sz[j] = np.inf
                continue
            ex = x - bx[j]
            ez = z - bz[j]
            if ex * ex + ez * ez <= skin2:
                sx[j] = x
                sz[j] = z
            elif leave_slot(j, x, z, tx, tz, cells):
                full = True
    if full:
        sync_positions(tx, tz, exit_step, cells)
        build_cells(tx, tz, exit_step, cells)
    return found


@inline_kernel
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


@inline_kernel
def annulus_tracer_move(x, y, cx, cy, w, dx, dy, r_in, r_out, tsums, bins_r0, inv_hr,
                        htheta):
    """One tracer at (x, y) moved by −w ΔR in the annulus: the (r̂, θ̂) components of its
    displacement at its anchor (cx, cy) into ``tsums`` (in the bin of the anchor); folded
    back radially (r → 2R − r) across a wall. Returns (x, y)."""
    r = np.sqrt(cx * cx + cy * cy)
    ux = cx / r
    uy = cy / r
    ir, it = polar_bin(cx, cy, r, bins_r0, inv_hr, tsums.shape[0], htheta, tsums.shape[1])
    px = -w * dx
    py = -w * dy
    tsums[ir, it, 0] += px * ux + py * uy
    tsums[ir, it, 1] += py * ux - px * uy
    x += px
    y += py
    e = np.sqrt(x * x + y * y)
    if e > r_out:
        return x * (2.0 * r_out - e) / e, y * (2.0 * r_out - e) / e
    if e < r_in:
        return x * (2.0 * r_in - e) / e, y * (2.0 * r_in - e) / e
    return x, y


@inline_kernel
def move_tracers_annulus(mx, my, dx, dy, kind, radius, w0, inv_two_sigma2, tx, ty, exit_step,
                         anchor, spot, cells, r_in, r_out, tsums, bins_r0, inv_hr, htheta):
    """Move the tracers near credit point (mx, my) by −w ΔR for the step ΔR = (dx, dy)
    (Cartesian), inside the annulus r_in < r < r_out (radial reflection, r → 2R − r).
    ``tsums[ir, itheta]`` accumulates the displacements' (r̂, θ̂) components, in the bin and
    frame of the tracer's anchor (``anchor_at``). Returns the number of tracers moved."""
    order, sx, sy, bx, by, loose = (cells[0], cells[1], cells[2], cells[3], cells[4],
                                    cells[12])
    skin2 = (cells[11] - radius) ** 2
    radius2 = radius * radius
    found = 0
    full = False
    for k in range(1, loose[0] + 1):
        i = loose[k]
        rx = tx[i] - mx
        ry = ty[i] - my
        r2 = rx * rx + ry * ry
        if r2 >= radius2:
            continue
        found += 1
        w = influence(kind, r2, radius2, w0, inv_two_sigma2)
        cx, cy = anchor_at(i, tx[i], ty[i], spot, anchor)
        tx[i], ty[i] = annulus_tracer_move(tx[i], ty[i], cx, cy, w, dx, dy, r_in, r_out, tsums,
                                           bins_r0, inv_hr, htheta)
    a0, a1 = column_range(mx, cells)
    for a in range(a0, a1 + 1):
        first, end = column_slots(a, mx, my, cells)
        for j in range(first, end):
            rx = sx[j] - mx
            ry = sy[j] - my
            r2 = rx * rx + ry * ry
            if r2 >= radius2:
                continue
            found += 1
            w = influence(kind, r2, radius2, w0, inv_two_sigma2)
            cx, cy = anchor_at(order[j], sx[j], sy[j], spot, anchor)
            x, y = annulus_tracer_move(sx[j], sy[j], cx, cy, w, dx, dy, r_in, r_out, tsums,
                                       bins_r0, inv_hr, htheta)
            ex = x - bx[j]
            ey = y - by[j]
            if ex * ex + ey * ey <= skin2:
                sx[j] = x
                sy[j] = y
            elif leave_slot(j, x, y, tx, ty, cells):
                full = True
    if full:
        sync_positions(tx, ty, exit_step, cells)
        build_cells(tx, ty, exit_step, cells)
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
