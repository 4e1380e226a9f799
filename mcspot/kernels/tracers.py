"""Grain tracers moved by spot steps: influence functions and sorted cells.

A spot step ΔR credited at point m (the folded midpoint, see ``walk2d.box_step``) moves each
tracer p with |p − m| < R by Δp = −w(|p − m|) ΔR, all tracers from their positions before
the step. The walks buffer their credited steps (``buffer_credit``) and move the tracers
for a buffer of them in one call (``move_tracers``, ``move_tracers_annulus``): the tracers
do not act back on the spots, and a call per step measured 1.7x slower, 1.5x inlined at
numba's IR level (numba counts references to the array arguments at each call).

Neighbour search: the tracers still inside are sorted by cell (a counting sort), with their
positions copied in that order, so that the tracers of a column of cells lie in one
contiguous run of slots. A tracer keeps its slot when it moves. While every tracer lies
within the skin s of where it was sorted, every tracer within R of m was within R + s of m
at the sort, so a step first gathers, branch-free, the slots within R of m among the cells
of the rectangle around the disk of radius R + s (``gather_slots``), then moves them; a
slot is gathered once, so each tracer moves once, from its position before the step. A
tracer that moves further than s leaves its slot for a short "loose" list, scanned in full
at the steps that come within R, along both axes, of the box bounding it; when that list
is full, everything is sorted again, from the slots (``rebuild_cells``). (Sorting again at
once measured slower: the tracers above the orifice are moved by nearly every spot.)

Tracer state, as arrays: positions ``tx``, ``tz`` (in tracer order; up to date for loose
and discharged tracers, and for the others after ``sync_positions``), ``exit_step`` (−1
while inside, else the global spot step at which the tracer left through the orifice), and
the sorted cells, a ``SortedCells``: slot j holds tracer order[j] at (sx[j], sz[j]), sorted
there from (bx[j], bz[j]) (a slot left by its tracer holds +inf); ncx × ncz cells of
hx × hz from (x0, z0), cell (a, b) = a·ncz + b, so a column a is one run of slots; the
slots of cell c are start[c] .. start[c+1] − 1 (start[ncx·ncz]: how many there are);
reach = R + s; loose[0] is the number of loose tracers, loose[1 ..] their indices, and
loose_box (x_lo, x_hi, z_lo, z_hi) bounds the positions they have had since the last sort;
hits (one place per tracer) is the gathered slots' scratch.
"""
from collections import namedtuple

import numpy as np

from .jit import inline_kernel, kernel
from .fold import bin_index, reflect_into

UNIFORM = 0
GAUSSIAN = 1
CREDIT_BUFFER = 1024       # credited steps a walk keeps before moving the tracers for them

SortedCells = namedtuple("SortedCells", ["order", "sx", "sz", "bx", "bz", "start", "x0", "z0",
                                         "hx", "hz", "ncx", "ncz", "reach", "loose",
                                         "loose_box", "hits"])

# the arguments of the tracer kernels, by name (plain tuples in the same order work too: the
# kernels unpack them by position)
SiloBox = namedtuple("SiloBox", ["x_left", "x_right", "z_bottom", "z_top", "exit_lo",
                                 "exit_hi"])
BoxBins = namedtuple("BoxBins", ["x0", "z0", "inv_hx", "inv_hz"])
AnnulusWalls = namedtuple("AnnulusWalls", ["r_in", "r_out"])
PolarBins = namedtuple("PolarBins", ["r0", "inv_hr", "htheta"])
# what a walk with tracers carries for them: the credit buffer (``credit_buffer``), the
# arguments of its ``move`` kernel (``bounds``, ``bins``: e.g. a SiloBox and BoxBins) and
# the samples (``flush_tracers``)
TracerWalk = namedtuple("TracerWalk", ["credits", "credit_ids", "influence", "tracers",
                                       "cells", "bounds", "tsums", "bins", "samples"])


@inline_kernel
def influence(kind, r2, radius2, w0, inv_two_sigma2):
    """w at squared distance ``r2``: ``w0`` inside the radius (uniform), or
    ``w0 exp(−r2 / 2σ²)`` (Gaussian truncated at the radius); 0 outside."""
    if r2 >= radius2:
        return 0.0
    if kind == UNIFORM:
        return w0
    return w0 * np.exp(-r2 * inv_two_sigma2)


@inline_kernel
def influence_inside(kind, r2, w0, inv_two_sigma2):
    """``influence`` at a squared distance ``r2`` known to be inside the radius."""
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


@inline_kernel
def cell_key(x, z, cells):
    """The cell holding (x, z)."""
    return (bin_index(x, cells.x0, 1.0 / cells.hx, cells.ncx) * cells.ncz
            + bin_index(z, cells.z0, 1.0 / cells.hz, cells.ncz))


@inline_kernel
def forget_loose(cells):
    """Empty the loose list and its box."""
    cells.loose[0] = 0
    box = cells.loose_box
    box[0] = box[2] = np.inf
    box[1] = box[3] = -np.inf


@inline_kernel
def grow_loose_box(x, z, cells):
    box = cells.loose_box
    box[0] = min(box[0], x)
    box[1] = max(box[1], x)
    box[2] = min(box[2], z)
    box[3] = max(box[3], z)


@inline_kernel
def near_loose(mx, mz, radius, cells):
    """Whether a loose tracer may lie within ``radius`` of (mx, mz)."""
    box = cells.loose_box
    return (box[0] - radius <= mx <= box[1] + radius
            and box[2] - radius <= mz <= box[3] + radius)


@kernel
def build_cells(tx, tz, exit_step, cells):
    """Sort the tracers still inside by cell (counting sort), from ``tx``, ``tz``; the
    loose list is emptied."""
    order, sx, sz, bx, bz, start = cells.order, cells.sx, cells.sz, cells.bx, cells.bz, cells.start
    start[:] = 0
    key = np.empty(tx.shape[0], dtype=np.int64)
    for i in range(tx.shape[0]):
        if exit_step[i] < 0:
            key[i] = cell_key(tx[i], tz[i], cells)
            start[key[i] + 1] += 1
    for c in range(start.shape[0] - 1):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    for i in range(tx.shape[0]):
        if exit_step[i] < 0:
            j = fill[key[i]]
            fill[key[i]] += 1
            order[j] = i
            sx[j] = bx[j] = tx[i]
            sz[j] = bz[j] = tz[i]
    forget_loose(cells)


@kernel
def sync_positions(tx, tz, exit_step, cells):
    """Positions of the tracers still in their slots into ``tx``, ``tz``."""
    order, sx, sz = cells.order, cells.sx, cells.sz
    for j in range(cells.start[-1]):
        if sx[j] < np.inf:
            tx[order[j]] = sx[j]
            tz[order[j]] = sz[j]


@kernel
def rebuild_cells(tx, tz, exit_step, cells):
    """``sync_positions`` then ``build_cells``, up to the order within a cell: the tracers
    still inside, in slots and loose, sorted again by the cell of their current position,
    read from the slots in their order; the loose list is emptied."""
    order, sx, sz, bx, bz, start, loose = (cells.order, cells.sx, cells.sz, cells.bx, cells.bz,
                                           cells.start, cells.loose)
    slots = start[-1]
    n_loose = loose[0]
    key = np.full(slots + n_loose, -1, dtype=np.int64)
    fill = np.zeros(start.shape[0], dtype=np.int64)
    for j in range(slots + n_loose):
        if j < slots:
            if sx[j] < np.inf:
                key[j] = cell_key(sx[j], sz[j], cells)
        else:
            i = loose[j - slots + 1]
            if exit_step[i] < 0:
                key[j] = cell_key(tx[i], tz[i], cells)
        if key[j] >= 0:
            fill[key[j] + 1] += 1
    for c in range(start.shape[0] - 1):
        fill[c + 1] += fill[c]
    start[:] = fill
    total = fill[-1]
    new_order = np.empty(total, dtype=np.int64)
    new_x = np.empty(total)
    new_z = np.empty(total)
    for j in range(slots + n_loose):
        c = key[j]
        if c >= 0:
            k = fill[c]
            fill[c] = k + 1
            if j < slots:
                new_order[k], new_x[k], new_z[k] = order[j], sx[j], sz[j]
            else:
                i = loose[j - slots + 1]
                new_order[k], new_x[k], new_z[k] = i, tx[i], tz[i]
    order[:total] = new_order
    sx[:total] = bx[:total] = new_x
    sz[:total] = bz[:total] = new_z
    forget_loose(cells)


@inline_kernel
def gather_slots(mx, mz, radius2, cells):
    """The slots whose positions lie within √radius2 of (mx, mz), into ``hits``; returns how
    many. Scans the cells of the rectangle around the reach disk, the same rows in every
    column (trimming each column to the disk measured slower), and compacts branch-free:
    the distance test is unpredictable."""
    sx, sz, start, ncz, reach, hits = (cells.sx, cells.sz, cells.start, cells.ncz, cells.reach,
                                       cells.hits)
    b0 = bin_index(mz - reach, cells.z0, 1.0 / cells.hz, ncz)
    b1 = bin_index(mz + reach, cells.z0, 1.0 / cells.hz, ncz) + 1
    found = 0
    for a in range(bin_index(mx - reach, cells.x0, 1.0 / cells.hx, cells.ncx),
                   bin_index(mx + reach, cells.x0, 1.0 / cells.hx, cells.ncx) + 1):
        for j in range(start[a * ncz + b0], start[a * ncz + b1]):
            rx = sx[j] - mx
            rz = sz[j] - mz
            # hits[found] exists: found ≤ the slots scanned so far < the number of tracers
            hits[found] = j
            found += rx * rx + rz * rz < radius2
    return found


@inline_kernel
def leave_slot(j, x, z, tx, tz, cells):
    """Slot j's tracer, now at (x, z), further than the skin from where it was sorted:
    joins the loose list. Returns whether all must be sorted again (the list was full)."""
    sx, sz, loose = cells.sx, cells.sz, cells.loose
    if loose[0] == loose.shape[0] - 1:
        # full: it stays (this step has tested the slot already) until all are sorted
        # again at the end of the step
        sx[j] = x
        sz[j] = z
        return True
    i = cells.order[j]
    tx[i] = x
    tz[i] = z
    sx[j] = np.inf
    sz[j] = np.inf
    loose[0] += 1
    loose[loose[0]] = i
    grow_loose_box(x, z, cells)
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
def credit_buffer(has_tracers, width):
    """A walk's empty buffer of credited steps: (credits, CREDIT_BUFFER × ``width``; their
    ids, CREDIT_BUFFER × 2), of no rows without tracers."""
    rows = CREDIT_BUFFER if has_tracers else 0
    return np.empty((rows, width)), np.empty((rows, 2), dtype=np.int64)


@inline_kernel
def buffer_credit(credits, credit_ids, n, values, step_index, spot):
    """Credit n of a walk's buffer: ``values`` (the credit point, then ΔR) into credits[n],
    (the walk's global step ``step_index``, spot ``spot``) into credit_ids[n]. Returns
    n + 1."""
    for c in range(len(values)):
        credits[n, c] = values[c]
    credit_ids[n, 0] = step_index
    credit_ids[n, 1] = spot
    return n + 1


@inline_kernel
def move_for_credits(tracer_step, credits, credit_ids, n_credits, influence_params, tracers,
                     cells, bounds, tsums, bins):
    """The loop of ``move_tracers`` and ``move_tracers_annulus``: for each buffered credit in
    order, the loose tracers within R, then the gathered slots, each moved by
    ``tracer_step(i, x, z, w, dx, dz, spot, anchor, bounds, tsums, bins)`` -> (x, z,
    discharged) (``silo_tracer_step``, ``annulus_tracer_step``; inlined). A discharged
    tracer gets the credit's step index as its ``exit_step`` and leaves its slot; one moved
    further than the skin from where it was sorted goes loose (``leave_slot``). Returns the
    number of tracer updates."""
    kind, radius, w0, inv_two_sigma2 = influence_params
    tx, tz, exit_step, anchor = tracers
    order, sx, sz, bx, bz, loose, hits = (cells.order, cells.sx, cells.sz, cells.bx, cells.bz,
                                          cells.loose, cells.hits)
    skin2 = (cells.reach - radius) ** 2
    radius2 = radius * radius
    updates = 0
    for k in range(n_credits):
        mx, mz, dx, dz = credits[k, 0], credits[k, 1], credits[k, 2], credits[k, 3]
        spot = credit_ids[k, 1]
        full = False
        # the loose tracers first: those that join the list during this step have moved
        for q in range(1, loose[0] + 1 if near_loose(mx, mz, radius, cells) else 1):
            i = loose[q]
            rx = tx[i] - mx
            rz = tz[i] - mz
            r2 = rx * rx + rz * rz
            if r2 >= radius2 or exit_step[i] >= 0:
                continue
            updates += 1
            w = influence(kind, r2, radius2, w0, inv_two_sigma2)
            tx[i], tz[i], gone = tracer_step(i, tx[i], tz[i], w, dx, dz, spot, anchor, bounds,
                                             tsums, bins)
            if gone:
                exit_step[i] = credit_ids[k, 0]
            grow_loose_box(tx[i], tz[i], cells)
        gathered = gather_slots(mx, mz, radius2, cells)
        updates += gathered
        for h in range(gathered):
            j = hits[h]
            x = sx[j]
            z = sz[j]
            rx = x - mx
            rz = z - mz
            w = influence_inside(kind, rx * rx + rz * rz, w0, inv_two_sigma2)
            i = order[j]
            x, z, gone = tracer_step(i, x, z, w, dx, dz, spot, anchor, bounds, tsums, bins)
            if gone:
                tx[i] = x
                tz[i] = z
                exit_step[i] = credit_ids[k, 0]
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
            rebuild_cells(tx, tz, exit_step, cells)
    return updates


@inline_kernel
def silo_tracer_step(i, x, z, w, dx, dz, spot, anchor, box, tsums, bins):
    """Tracer i at (x, z) moved by −w ΔR in the silo (``box_tracer_move``), its
    displacement into the bin of its anchor: ``anchor[i]`` = (the spot that set it, ix,
    iz), set now from (x, z) if spot ``spot`` first moves it. Returns (x, z, discharged)."""
    x_left, x_right, z_bottom, z_top, exit_lo, exit_hi = box
    bins_x0, bins_z0, inv_hx, inv_hz = bins
    if anchor[i, 0] != spot:
        anchor[i, 0] = spot
        anchor[i, 1] = bin_index(x, bins_x0, inv_hx, tsums.shape[0])
        anchor[i, 2] = bin_index(z, bins_z0, inv_hz, tsums.shape[1])
    return box_tracer_move(x, z, anchor[i, 1], anchor[i, 2], w, dx, dz, x_left, x_right,
                           z_bottom, z_top, exit_lo, exit_hi, tsums)


@kernel
def move_tracers(credits, credit_ids, n_credits, influence_params, tracers, cells, box, tsums,
                 bins):
    """Move the tracers by −w ΔR for each of the buffered steps credits[:n_credits], in
    order: step k is ΔR = (credits[k, 2], credits[k, 3]) credited at (credits[k, 0],
    credits[k, 1]), the walk's global step credit_ids[k, 0], of spot credit_ids[k, 1].
    ``influence_params`` = (kind, R, w0, 1/2σ²), ``tracers`` = (tx, tz, exit_step,
    anchor), ``box`` = (x_left, x_right, z_bottom, z_top, exit_lo, exit_hi) (a ``SiloBox``
    or a plain tuple), ``bins`` = (x0, z0, 1/hx, 1/hz) of ``tsums`` (a ``BoxBins`` or a
    plain tuple).

    Tracers stay between the walls and above the bottom (mirror reflection); one that
    crosses the bottom within [exit_lo, exit_hi] is discharged: its ``exit_step`` becomes
    the step's index, its exit position goes to ``tx``, ``tz``, and it leaves its slot.
    One pushed above ``z_top`` is reflected back. ``tsums[ix, iz]`` accumulates the
    displacements, in the bin of the tracer's anchor: its position before the step's spot
    first moved it (docs/physics.md §7). The anchor only picks that bin, so ``anchor[i]``
    keeps (the spot that set it, ix, iz). Returns the number of tracer updates.
    """
    return move_for_credits(silo_tracer_step, credits, credit_ids, n_credits,
                            influence_params, tracers, cells, box, tsums, bins)


@inline_kernel
def polar_bin(x, y, r, bins_r0, inv_hr, nr, htheta, nt):
    """(radial, azimuthal) bin of the point (x, y) at radius r: radial bins from
    ``bins_r0`` of width 1/inv_hr, ``nt`` azimuthal bins of ``htheta`` from θ = 0."""
    ir = bin_index(r, bins_r0, inv_hr, nr)
    it = 0
    if nt > 1:
        theta = np.arctan2(y, x)
        if theta < 0.0:
            theta += 2.0 * np.pi
        # θ / hθ, not θ · (1/hθ) as ``bin_index`` would: the results are pinned bit for bit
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
def annulus_tracer_step(i, x, y, w, dx, dy, spot, anchor, walls, tsums, bins):
    """Tracer i at (x, y) moved by −w ΔR in the annulus (``annulus_tracer_move``), its
    displacement in the bin and frame of its anchor (``anchor_at``). Returns (x, y, False):
    no tracer leaves the annulus."""
    r_in, r_out = walls
    bins_r0, inv_hr, htheta = bins
    cx, cy = anchor_at(i, x, y, spot, anchor)
    x, y = annulus_tracer_move(x, y, cx, cy, w, dx, dy, r_in, r_out, tsums, bins_r0, inv_hr,
                               htheta)
    return x, y, False


@kernel
def move_tracers_annulus(credits, credit_ids, n_credits, influence_params, tracers, cells,
                         walls, tsums, bins):
    """Move the tracers by −w ΔR for each of the buffered steps credits[:n_credits], in order
    (as ``move_tracers``; ΔR and the credit point Cartesian, credit_ids[k, 1] the spot,
    credit_ids[k, 0] unused: no tracer leaves the annulus),
    inside the annulus ``walls`` = (r_in, r_out) (radial reflection, r → 2R − r; an
    ``AnnulusWalls`` or a plain tuple). ``tsums[ir, itheta]`` accumulates the displacements'
    (r̂, θ̂) components, in the bin and frame of the tracer's anchor (``anchor_at``);
    ``bins`` = (r0, 1/hr, hθ) (a ``PolarBins`` or a plain tuple). Returns the number of
    tracer updates."""
    return move_for_credits(annulus_tracer_step, credits, credit_ids, n_credits,
                            influence_params, tracers, cells, walls, tsums, bins)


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


@kernel
def sample_positions(samples, row, tracers, cells):
    """The tracers' positions into ``samples[row]`` (``sync_positions``, then
    ``record_sample``): the 2D walks' sample."""
    tx, tz, exit_step, _ = tracers
    sync_positions(tx, tz, exit_step, cells)
    record_sample(samples, row, tx, tz, exit_step)


@inline_kernel
def tracer_walk(has_tracers, width, influence_params, tracers, cells, bounds, tsums, bins,
                samples):
    """A walk's ``TracerWalk``, with an empty credit buffer of ``width`` columns
    (``credit_buffer``)."""
    credits, credit_ids = credit_buffer(has_tracers, width)
    return TracerWalk(credits, credit_ids, influence_params, tracers, cells, bounds, tsums,
                      bins, samples)


@inline_kernel
def flush_tracers(move, walk, n_credits):
    """Move the tracers for the walk's ``n_credits`` buffered credits (``buffer_credit`` into
    ``walk.credits``, ``walk.credit_ids``) with ``move`` (``move_tracers``,
    ``move_tracers_annulus``, ``move_tracers_box3d``); the walks call it when the buffer is
    full. Returns the tracer updates; the buffer is empty after it. (The walks buffer with
    ``buffer_credit`` themselves: passing the ``TracerWalk`` to an inlined helper at every
    credit measured the tracer walk a third slower; here, on the rare full buffer, it costs
    nothing.)"""
    return move(walk.credits, walk.credit_ids, n_credits, walk.influence, walk.tracers,
                walk.cells, walk.bounds, walk.tsums, walk.bins)


@inline_kernel
def sample_tracers(move, sample, walk, n_credits, row):
    """``flush_tracers``, then ``sample(samples, row, tracers, cells)``
    (``sample_positions``, ``tracers3d.sample_positions_3d``) the tracers' positions into
    ``samples[row]``: the walks do it before every ``sample_interval``-th spot and after the
    last. Returns the tracer updates."""
    updates = flush_tracers(move, walk, n_credits)
    sample(walk.samples, row, walk.tracers, walk.cells)
    return updates
