"""Plain-NumPy references: the seed-rule box walk (all live spots advance together), the
box walk from a table of either rule's step parameters, the annulus walk, and the tracer
update.

Same physics and estimators as ``kernels.walk_box_seed_rule`` (midpoint crediting, folded
reflections, absorbing top) but written with whole-array NumPy operations. It serves as the
benchmark baseline and as an independent implementation for cross-checks; its random
stream differs from the kernel's, so agreement is statistical, not bitwise.
"""
from __future__ import annotations

import numpy as np


def reflect_into(y, lo, hi):
    width = hi - lo
    t = np.mod(y - lo, 2.0 * width)
    inside = t <= width
    return np.where(inside, lo + t, lo + 2.0 * width - t), np.where(inside, 1.0, -1.0)


def _box_credit_and_advance(x, z, sx, sz, weight, sums, box, grid):
    """Credit the steps (sx, sz) at their folded midpoints (``weight`` of occupancy each)
    to ``sums`` = (occupancy, flux_x, flux_z), flat over ``grid``, and fold the ends into
    the box (x_left, x_right, z_bottom, z_top): (x, z, still inside)."""
    x_left, x_right, z_bottom, z_top = box
    occupancy, flux_x, flux_z = sums
    nx, nz = grid.shape
    mx, px = reflect_into(x + 0.5 * sx, x_left, x_right)
    mz = z + 0.5 * sz
    pz = np.where(mz < z_bottom, -1.0, 1.0)
    mz = np.where(mz < z_bottom, 2.0 * z_bottom - mz, mz)
    credited = mz < z_top
    ix = np.clip(np.floor((mx - grid.x_lo) / grid.hx).astype(np.int64), 0, nx - 1)
    iz = np.clip(np.floor((mz - grid.z_lo) / grid.hz).astype(np.int64), 0, nz - 1)
    flat = (ix * nz + iz)[credited]
    occupancy += np.bincount(flat, weights=np.broadcast_to(weight, x.shape)[credited],
                             minlength=nx * nz)
    flux_x += np.bincount(flat, weights=(px * sx)[credited], minlength=nx * nz)
    flux_z += np.bincount(flat, weights=(pz * sz)[credited], minlength=nx * nz)
    x, _ = reflect_into(x + sx, x_left, x_right)
    z = z + sz
    z = np.where(z < z_bottom, 2.0 * z_bottom - z, z)
    return x, z, z < z_top


def walk_box_seed_rule(rng, n_spots, step, drift, x_left, x_right, z_bottom, z_top,
                       inject_lo, inject_hi, grid, max_steps, drift_field=None):
    """Constant drift direction ``drift`` = (d_x, d_z), or, with ``drift_field`` = (field,
    x0, z0, hx, hz), the drift looked up as ``kernels.steps.drift_direction`` does
    (bilinear, normalised). Returns (occupancy, flux_x, flux_z, exited, stuck, steps) on
    ``grid`` (an ``mcspot.grid.Grid``)."""
    nx, nz = grid.shape
    occupancy, flux_x, flux_z = (np.zeros(nx * nz) for _ in range(3))
    x = inject_lo + (inject_hi - inject_lo) * rng.random(n_spots)
    z = np.full(n_spots, float(z_bottom))
    exited = steps = 0
    for _ in range(max_steps):
        if x.size == 0:
            break
        xi = rng.standard_normal((2, x.size))
        if drift_field is not None:
            field, fx0, fz0, fhx, fhz = drift_field
            d = bilinear_rows(field, fx0, fz0, fhx, fhz, x, z)
            d = d / np.linalg.norm(d, axis=1)[:, None]
            drift = (d[:, 0], d[:, 1])
        sx = step * (drift[0] + xi[0])
        sz = step * (drift[1] + xi[1])
        steps += x.size
        x, z, alive = _box_credit_and_advance(x, z, sx, sz, 1.0, (occupancy, flux_x, flux_z),
                                              (x_left, x_right, z_bottom, z_top), grid)
        exited += int(np.count_nonzero(~alive))
        x, z = x[alive], z[alive]
    shape = grid.shape
    return (occupancy.reshape(shape), flux_x.reshape(shape), flux_z.reshape(shape),
            exited, int(x.size), steps)


def bilinear_rows(values, x0, z0, hx, hz, x, z):
    """``kernels.walk_box_rule.table_row_at`` for arrays of points: rows (len(x), k) of a
    node table values[i, j, :k]."""
    fx = np.clip((x - x0) / hx, 0.0, values.shape[0] - 1.0)
    fz = np.clip((z - z0) / hz, 0.0, values.shape[1] - 1.0)
    i = np.minimum(fx.astype(np.int64), values.shape[0] - 2)
    j = np.minimum(fz.astype(np.int64), values.shape[1] - 2)
    tx, tz = (fx - i)[:, None], (fz - j)[:, None]
    return ((1 - tx) * (1 - tz) * values[i, j] + tx * (1 - tz) * values[i + 1, j]
            + (1 - tx) * tz * values[i, j + 1] + tx * tz * values[i + 1, j + 1])


def table_parts(rng, row, seed_rule: bool, substeps: int, part: float, back: float):
    """One part of a step for every spot from its table row (``kernels.steps.rule_part``
    with whole arrays): the seed rule's L (d/n + ξ/√n) (``part`` = L/√n), or the slip-line
    rule's line and sense (``part`` the part's length, ``back`` its backward fraction)."""
    if seed_rule:
        xi = rng.standard_normal((2, len(row)))
        root = np.sqrt(substeps)
        return part * (row[:, 0] / root + xi[0]), part * (row[:, 1] / root + xi[1])
    line, sense = rng.random((2, len(row)))
    sign = np.where(sense < back, -part, part)
    alpha = line < row[:, 4]
    return (sign * np.where(alpha, row[:, 0], row[:, 2]),
            sign * np.where(alpha, row[:, 1], row[:, 3]))


def walk_box_table(rng, n_spots, step, backward, substeps, seed_rule, box, table, grid,
                   max_steps):
    """``kernels.walk_box_rule.walk_box_table`` with whole-array operations (the seed rule
    when ``seed_rule``, else the slip-line rule): the same parts, first fraction, folds and
    credits. ``box`` = (x_left, x_right, z_bottom, z_top, inject_lo, inject_hi), ``table``
    = (values, x0, z0, hx, hz). Returns (occupancy, flux_x, flux_z, exited, stuck, parts)."""
    x_left, x_right, z_bottom, z_top, inject_lo, inject_hi = box
    values, x0, z0, hx, hz = table
    root = np.sqrt(substeps)
    part = step / root
    back = 0.5 * (1.0 - (1.0 - 2.0 * backward) / root)
    nx, nz = grid.shape
    occupancy, flux_x, flux_z = (np.zeros(nx * nz) for _ in range(3))
    x = inject_lo + (inject_hi - inject_lo) * rng.random(n_spots)
    z = np.full(n_spots, float(z_bottom))
    scale = rng.random(n_spots)             # the first part's fraction
    exited = parts = 0
    for _ in range(max_steps * substeps):
        if x.size == 0:
            break
        row = bilinear_rows(values, x0, z0, hx, hz, x, z)
        sx, sz = table_parts(rng, row, seed_rule, substeps, part, back)
        weight = scale / substeps
        sx, sz = sx * scale, sz * scale
        scale = np.ones_like(scale)
        parts += x.size
        x, z, alive = _box_credit_and_advance(x, z, sx, sz, weight, (occupancy, flux_x, flux_z),
                                              (x_left, x_right, z_bottom, z_top), grid)
        exited += int(np.count_nonzero(~alive))
        x, z, scale = x[alive], z[alive], scale[alive]
    shape = grid.shape
    return (occupancy.reshape(shape), flux_x.reshape(shape), flux_z.reshape(shape),
            exited, int(x.size), parts)


def walk_annulus(rng, rule, x, y, burn_in, steps, substeps, step, backward, r_in, r_out,
                 table, table_r0, table_dr, grid, faces=None):
    """Plain-NumPy reference of ``kernels.walk_annulus`` (midpoint crediting, all spots
    advanced together), reading the same step table. ``rule`` is "seed" or "slipline".
    Returns (sums, recorded steps). ``faces``, for one angular bin only: a dict that gets
    the recorded parts' net outward crossings of each radial face ("r", nr + 1 faces:
    the count of the spots outside the face at the end minus at the start, summed over
    the parts), the signed crossings of the ray θ = 0 per radial bin of the crossing point
    ("theta") and each bin's change of content ("content")."""
    nr, nt = grid.shape
    sums = np.zeros((3, nr * nt))
    x, y = np.array(x, dtype=float), np.array(y, dtype=float)
    if faces is not None:
        assert nt == 1, "the reference tallies faces for one angular bin only"

        def radial_bin(r):
            return np.clip(((r - grid.x_lo) / grid.hx).astype(np.int64), 0, nr - 1)
        cross_r, cross_t = np.zeros(nr + 1), np.zeros(nr)
        content = -np.bincount(radial_bin(np.hypot(x, y)), minlength=nr).astype(float) \
            if burn_in == 0 else None
    root = np.sqrt(substeps)
    length, back = step / root, 0.5 * (1 - (1 - 2 * backward) / root)
    for t in range((burn_in + steps) * substeps):
        r = np.hypot(x, y)
        erx, ery = x / r, y / r
        row = table[np.clip(((r - table_r0) / table_dr + 0.5).astype(np.int64), 0,
                            len(table) - 1)]
        if rule == "seed":
            xi = rng.standard_normal((2, x.size))
            s_r = step * (row[:, 0] / substeps + xi[0] / root)
            s_t = step * (row[:, 1] / substeps + xi[1] / root)
        else:
            u = rng.random((2, x.size))
            sense = np.where(u[1] < back, -length, length)
            alpha = u[0] < row[:, 4]
            s_r = sense * np.where(alpha, row[:, 0], row[:, 2])
            s_t = sense * np.where(alpha, row[:, 1], row[:, 3])
        dx = s_r * erx - s_t * ery
        dy = s_r * ery + s_t * erx
        if t >= burn_in * substeps:
            cx, cy = x + 0.5 * dx, y + 0.5 * dy
            rc = np.hypot(cx, cy)
            folded = np.where(rc > r_out, 2 * r_out - rc, np.where(rc < r_in, 2 * r_in - rc, rc))
            parity = np.where(folded != rc, -1.0, 1.0)
            ux, uy = cx / rc, cy / rc
            ir = np.clip(((folded - grid.x_lo) / grid.hx).astype(np.int64), 0, nr - 1)
            theta = np.mod(np.arctan2(cy, cx), 2 * np.pi)
            it = np.clip((theta / grid.hz).astype(np.int64), 0, nt - 1) if nt > 1 else 0
            flat = ir * nt + it
            sums[0] += np.bincount(flat, minlength=nr * nt) / substeps
            sums[1] += np.bincount(flat, weights=parity * (dx * ux + dy * uy), minlength=nr * nt)
            sums[2] += np.bincount(flat, weights=dy * ux - dx * uy, minlength=nr * nt)
        x0, y0 = x, y
        x, y = x + dx, y + dy
        re = np.hypot(x, y)
        folded = np.where(re > r_out, 2 * r_out - re, np.where(re < r_in, 2 * r_in - re, re))
        x, y = x * folded / re, y * folded / re
        if faces is not None and t >= burn_in * substeps:
            # the folded radius is continuous along a part: each face's net crossings are
            # whether the part ends outside it minus whether it started outside it
            before = radial_bin(np.hypot(x0, y0))[:, None] >= np.arange(1, nr)[None, :]
            after = radial_bin(np.hypot(x, y))[:, None] >= np.arange(1, nr)[None, :]
            cross_r[1:nr] += after.sum(axis=0) - before.sum(axis=0)
            # the ray θ = 0: y changes sign where the straight segment has x > 0
            sides = (y0 < 0) != (y < 0)
            tc = -y0[sides] / dy[sides]
            xc, yc = x0[sides] + tc * dx[sides], y0[sides] + tc * dy[sides]
            hit = xc > 0
            rc = np.hypot(xc, yc)[hit]
            rc = np.where(rc > r_out, 2 * r_out - rc, np.where(rc < r_in, 2 * r_in - rc, rc))
            np.add.at(cross_t, radial_bin(rc), np.where(y0[sides][hit] < 0, 1.0, -1.0))
        if faces is not None and burn_in > 0 and t == burn_in * substeps - 1:
            content = -np.bincount(radial_bin(np.hypot(x, y)), minlength=nr).astype(float)
    if faces is not None:
        faces["r"] = cross_r[:, None]
        faces["theta"] = cross_t[:, None]
        faces["content"] = (content + np.bincount(radial_bin(np.hypot(x, y)),
                                                  minlength=nr))[:, None]
    return np.moveaxis(sums.reshape(3, nr, nt), 0, -1), x.size * steps


def walk_closed_box(rng, x, z, burn_in, steps, substeps, step, x_left, x_right, z_bottom,
                    z_top, drift_table, table_x0, table_dx, grid):
    """Plain-NumPy reference of ``kernels.walk_closed_box`` (all spots advanced together).
    Returns (sums of shape grid.shape + (4,), recorded steps)."""
    nx, nz = grid.shape
    sums = np.zeros((4, nx * nz))
    x, z = np.array(x, dtype=float), np.array(z, dtype=float)
    root = np.sqrt(substeps)
    for t in range((burn_in + steps) * substeps):
        d = drift_table[np.clip(((x - table_x0) / table_dx + 0.5).astype(np.int64), 0,
                                len(drift_table) - 1)]
        xi = rng.standard_normal((3, x.size))
        s = step * (d.T / substeps + xi / root)
        if t >= burn_in * substeps:
            mx, px = reflect_into(x + 0.5 * s[0], x_left, x_right)
            mz, pz = reflect_into(z + 0.5 * s[2], z_bottom, z_top)
            ix = np.clip(((mx - grid.x_lo) / grid.hx).astype(np.int64), 0, nx - 1)
            iz = np.clip(((mz - grid.z_lo) / grid.hz).astype(np.int64), 0, nz - 1)
            flat = ix * nz + iz
            sums[0] += np.bincount(flat, minlength=nx * nz) / substeps
            for c, weight in ((1, px * s[0]), (2, s[1]), (3, pz * s[2])):
                sums[c] += np.bincount(flat, weights=weight, minlength=nx * nz)
        x, _ = reflect_into(x + s[0], x_left, x_right)
        z, _ = reflect_into(z + s[2], z_bottom, z_top)
    return np.moveaxis(sums.reshape(4, nx, nz), 0, -1), x.size * steps


def move_tracers(tx, tz, mx, mz, dx, dz, influence, x_left, x_right, z_top, z_bottom=0.0,
                 exit_lo=-np.inf, exit_hi=-np.inf, alive=None):
    """Brute-force ``kernels.move_tracers``: every tracer's distance to the credit point,
    in place. ``influence``: a ``mcspot.tracers.Influence``; ``alive`` (bool, updated):
    tracers not yet discharged through [exit_lo, exit_hi] at the bottom. Returns the
    number moved."""
    near = (tx - mx) ** 2 + (tz - mz) ** 2 < influence.radius ** 2
    if alive is not None:
        near &= alive
    i = np.flatnonzero(near)
    w = influence((tx[i] - mx) ** 2 + (tz[i] - mz) ** 2)
    x, z = tx[i] - w * dx, tz[i] - w * dz
    outside = (x < x_left) | (x > x_right)
    x = np.where(outside, reflect_into(x, x_left, x_right)[0], x)
    gone = (z < z_bottom) & (x >= exit_lo) & (x <= exit_hi)
    z = np.where((z < z_bottom) & ~gone, 2.0 * z_bottom - z, np.where(z > z_top, 2.0 * z_top - z, z))
    if alive is not None:
        alive[i[gone]] = False
    tx[i], tz[i] = x, z
    return len(i)


def move_tracers_annulus(tx, ty, mx, my, dx, dy, influence, r_in, r_out, anchor, spot, tsums,
                         bins):
    """Brute-force ``kernels.move_tracers_annulus`` for one step ΔR = (dx, dy) of spot
    ``spot`` credited at (mx, my), in place: every tracer's distance to the credit point;
    ``anchor`` = (ax, ay, last) as ``kernels.tracers.anchor_at``; ``tsums`` gets the
    (r̂, θ̂) components of −w ΔR in the bin and frame of each tracer's anchor, ``bins`` =
    (r0, 1/hr, hθ). Returns the number moved."""
    ax, ay, last = anchor
    r0, inv_hr, htheta = bins
    nr, nt = tsums.shape[0], tsums.shape[1]
    i = np.flatnonzero((tx - mx) ** 2 + (ty - my) ** 2 < influence.radius ** 2)
    fresh = i[last[i] != spot]
    last[fresh], ax[fresh], ay[fresh] = spot, tx[fresh], ty[fresh]
    w = influence((tx[i] - mx) ** 2 + (ty[i] - my) ** 2)
    r = np.sqrt(ax[i] ** 2 + ay[i] ** 2)
    ux, uy = ax[i] / r, ay[i] / r
    ir = np.clip(((r - r0) * inv_hr).astype(np.int64), 0, nr - 1)
    theta = np.mod(np.arctan2(ay[i], ax[i]), 2 * np.pi)
    it = np.minimum((theta / htheta).astype(np.int64), nt - 1) if nt > 1 else np.zeros_like(ir)
    px, py = -w * dx, -w * dy
    np.add.at(tsums[..., 0], (ir, it), px * ux + py * uy)
    np.add.at(tsums[..., 1], (ir, it), py * ux - px * uy)
    x, y = tx[i] + px, ty[i] + py
    e = np.sqrt(x * x + y * y)
    wall = np.where(e > r_out, r_out, np.where(e < r_in, r_in, np.nan))
    f = ~np.isnan(wall)
    # in the kernel's order of operations, for the same bits
    x[f], y[f] = (x[f] * (2.0 * wall[f] - e[f]) / e[f], y[f] * (2.0 * wall[f] - e[f]) / e[f])
    tx[i], ty[i] = x, y
    return len(i)


def walk_box_tracers(rng, n_spots, step, x_left, x_right, z_top, inject_lo, inject_hi,
                     tx, tz, influence, max_steps):
    """The seed-rule box walk (d̂ = ẑ) one spot at a time, moving the tracers ``tx``, ``tz``
    (in place) at every credited step with ``move_tracers``; tracers below the bottom
    within [inject_lo, inject_hi] are discharged. Returns (tracer updates, spot steps,
    alive mask)."""
    alive = np.ones(len(tx), dtype=bool)
    updates = steps = 0
    for _ in range(n_spots):
        x = inject_lo + (inject_hi - inject_lo) * rng.random()
        z = 0.0
        for _ in range(max_steps):
            sx, sz = step * rng.standard_normal(), step * (1.0 + rng.standard_normal())
            steps += 1
            mx, mz, px, pz = x + 0.5 * sx, z + 0.5 * sz, 1.0, 1.0
            x, z = x + sx, z + sz
            if not x_left <= x <= x_right:
                mx, px = (float(v) for v in reflect_into(mx, x_left, x_right))
                x = float(reflect_into(x, x_left, x_right)[0])
            if z < 0.0:
                z = -z
                if mz < 0.0:
                    mz, pz = -mz, -1.0
            if mz < z_top:
                updates += move_tracers(tx, tz, mx, mz, px * sx, pz * sz, influence, x_left,
                                        x_right, z_top, 0.0, inject_lo, inject_hi, alive)
            if z >= z_top:
                break
    return updates, steps, alive


def walk_split_bottom(rng, r_start, substeps, step, vertical_drift, r_in, r_out, height,
                      ring_table, ring_du, boundary, boundary_dz, grid, max_steps):
    """Plain-NumPy reference of ``kernels.walk_split_bottom``, seed rule (all spots inside advanced
    together, part by part). Returns (sums of shape grid.shape + (4,), exited, steps)."""
    nr, nz = grid.shape
    sums = np.zeros((4, nr * nz))
    r = np.array(r_start, dtype=float)
    z = np.zeros_like(r)
    n_steps = np.zeros(r.size, dtype=np.int64)
    alive = np.arange(r.size)
    root = np.sqrt(substeps)
    last = len(ring_table) - 1
    part = 0
    while alive.size:
        if part % substeps == 0:
            keep = n_steps[alive] < max_steps
            alive = alive[keep]
            n_steps[alive] += 1
            if not alive.size:
                break
        ra, za = r[alive], z[alive]
        rb = boundary[np.clip((za / boundary_dz + 0.5).astype(np.int64), 0, len(boundary) - 1)]
        u = ra / rb - 1.0
        row = np.minimum((np.abs(u) / ring_du + 0.5).astype(np.int64), last)
        sign = np.where(u >= 0.0, 1.0, -1.0)
        d_r, d_t = sign * ring_table[row, 0], sign * ring_table[row, 1]
        xi = rng.standard_normal((3, alive.size))
        s_r = step * (d_r / substeps + xi[0] / root)
        s_t = step * (d_t / substeps + xi[1] / root)
        s_z = step * (vertical_drift / substeps + xi[2] / root)
        a, b = ra + 0.5 * s_r, 0.5 * s_t
        rm, zm = np.hypot(a, b), za + 0.5 * s_z
        credit = zm < height
        folded = np.where(rm > r_out, 2 * r_out - rm, np.where(rm < r_in, 2 * r_in - rm, rm))
        parity = np.where(folded != rm, -1.0, 1.0)
        pz = np.where(zm < 0.0, -1.0, 1.0)
        ir = np.clip(((folded - grid.x_lo) / grid.hx).astype(np.int64), 0, nr - 1)
        iz = np.clip((np.abs(zm) / grid.hz).astype(np.int64), 0, nz - 1)
        flat = (ir * nz + iz)[credit]
        for c, weight in ((0, np.full(rm.size, 1.0 / substeps)),
                          (1, parity * (a * s_r + b * s_t) / rm), (2, (a * s_t - b * s_r) / rm),
                          (3, pz * s_z)):
            sums[c] += np.bincount(flat, weights=weight[credit], minlength=nr * nz)
        re = np.hypot(ra + s_r, s_t)
        r[alive] = np.where(re > r_out, 2 * r_out - re, np.where(re < r_in, 2 * r_in - re, re))
        z[alive] = np.abs(za + s_z)
        alive = alive[z[alive] < height]
        part += 1
    exited = int(np.sum(z >= height))
    return np.moveaxis(sums.reshape(4, nr, nz), 0, -1), exited, int(n_steps.sum())


def walk_fluidity(rng, rates, start, bins, cell, burn_in, steps):
    """The birth-death walk of ``kernels.walk_fluidity`` in plain NumPy, vectorised over the
    spots of each step (its own draws, so equal to the kernel in distribution only):
    ``rates`` a ``physics.birth_death.BirthDeathRates`` on uniform rate cells, ``start`` =
    (r, z), ``bins`` the uniform (r, z) grid of densities and tallies, ``cell`` =
    (r_in, r_out, height). Returns (occupancy, spot moves)."""
    r, z = (np.array(a, dtype=float) for a in start)
    r_in, r_out, height = cell
    nr, nz = bins.shape
    qr, qz = rates.branch.shape
    hq = (rates.r_faces[-1] - rates.r_faces[0]) / qr
    hw = (rates.z_faces[-1] - rates.z_faces[0]) / qz
    volume = np.outer(np.pi * np.diff(bins.x_edges ** 2), np.diff(bins.z_edges))
    occupancy = np.zeros(bins.shape)
    source = rates.source.ravel()
    total_source = float(source.sum()) if source.size else 0.0
    moves = 0

    def bin_of(r, z):
        return (np.clip(((r - bins.x_lo) / bins.hx).astype(np.int64), 0, nr - 1),
                np.clip(((z - bins.z_lo) / bins.hz).astype(np.int64), 0, nz - 1))

    for step in range(burn_in + steps):
        moves += r.size
        x = r + rates.sigma * rng.standard_normal(r.size)
        y = rates.sigma * rng.standard_normal(r.size)
        r = reflect_into(np.hypot(x, y), r_in, r_out)[0]
        z = reflect_into(z + rates.sigma * rng.standard_normal(r.size), 0.0, height)[0]
        ib, jb = bin_of(r, z)
        if step >= burn_in:
            np.add.at(occupancy, (ib, jb), 0.5)
        count = np.zeros(bins.shape)
        np.add.at(count, (ib, jb), 1.0)
        iq = np.clip(((r - rates.r_faces[0]) / hq).astype(np.int64), 0, qr - 1)
        jq = np.clip(((z - rates.z_faces[0]) / hw).astype(np.int64), 0, qz - 1)
        p_branch = rates.branch[iq, jq]
        exponent = p_branch - rates.death[iq, jq] - rates.crowding[iq, jq] * count[ib, jb] \
            / volume[ib, jb]
        growth = np.exp(exponent)
        p_death = p_branch + 1.0 - growth
        negative = p_death < 0
        p_branch = np.where(negative, growth - 1.0, p_branch)
        p_death = np.where(negative, 0.0, p_death)
        u = rng.random(r.size)
        born = u < p_branch
        survive = born | (u >= p_branch + p_death)
        r = np.concatenate([r[survive], r[born]])
        z = np.concatenate([z[survive], z[born]])
        if total_source > 0:
            k = np.searchsorted(np.cumsum(source), rng.random(rng.poisson(total_source))
                                * total_source, side="right").clip(0, source.size - 1)
            ir, iz = k // qz, k % qz
            lo = rates.r_faces[0] + ir * hq
            r = np.concatenate([r, np.sqrt(lo ** 2 + rng.random(k.size) * ((lo + hq) ** 2
                                                                              - lo ** 2))])
            z = np.concatenate([z, rates.z_faces[0] + (iz + rng.random(k.size)) * hw])
        if step >= burn_in:
            ib, jb = bin_of(r, z)
            np.add.at(occupancy, (ib, jb), 0.5)
    return occupancy, moves
