"""Grain tracers in the closed Couette cell: exact displacement bookkeeping of the annulus
kernel against brute force, tracer starts filling the annulus, no tracers by default."""
import numpy as np

from mcspot import kernels
from mcspot.geometries import make_geometry
from mcspot.physics.reference import move_tracers_annulus as numpy_move_tracers_annulus
from mcspot.physics.tracers import Influence, fresh_anchor, initial_positions_annulus, sorted_cells
from helpers import couette_tracer_cfg as _cfg


def test_annulus_step_moves_exactly_the_tracers_within_the_radius():
    """One step of the cell-list kernel against brute force: exactly the tracers within R_s
    of the credit point move, by −w ΔR, folded back radially (r → 2R − r) where that
    crosses a wall; the bin sums hold the (r̂, θ̂) components of −w ΔR at the old position."""
    inf = Influence("uniform", 2.5, 0.15, 0.8)
    r_in, r_out = 30.0, 60.0
    tx, ty = initial_positions_annulus(np.random.default_rng(0), 6000, "random", r_in, r_out)
    exit_step = np.full(len(tx), -1, dtype=np.int64)
    cells = sorted_cells(tx, ty, exit_step, (-r_out, r_out, -r_out, r_out), inf.radius)
    kind, radius, w0, inv = inf.kernel_args()
    rng = np.random.default_rng(1)
    for _ in range(200):
        r, a = rng.uniform(r_in, r_in + 4.0), rng.uniform(0, 2 * np.pi)
        mx, my = r * np.cos(a), r * np.sin(a)
        dx, dy = rng.normal(0, 40, 2)          # large steps, so that some cross the wall
        before_x, before_y = tx.copy(), ty.copy()
        tsums = np.zeros((30, 1, 2))
        moved = kernels.move_tracers_annulus(np.array([[mx, my, dx, dy]]), np.array([[0, 0]]), 1,
                                             inf.kernel_args(),
                                             (tx, ty, exit_step, fresh_anchor(tx, ty)), cells,
                                             (r_in, r_out), tsums, (r_in, 1.0, 2 * np.pi))
        kernels.sync_positions(tx, ty, exit_step, cells)
        hit = (before_x - mx) ** 2 + (before_y - my) ** 2 < radius ** 2
        assert moved == hit.sum()
        assert np.array_equal(tx[~hit], before_x[~hit]) and np.array_equal(ty[~hit], before_y[~hit])
        ex, ey = before_x[hit] - w0 * dx, before_y[hit] - w0 * dy
        e = np.hypot(ex, ey)
        folded = np.where(e > r_out, 2 * r_out - e, np.where(e < r_in, 2 * r_in - e, e))
        assert np.allclose(tx[hit], ex * folded / e, rtol=0, atol=1e-12)
        assert np.allclose(ty[hit], ey * folded / e, rtol=0, atol=1e-12)
        rb = np.hypot(before_x[hit], before_y[hit])
        ux, uy = before_x[hit] / rb, before_y[hit] / rb
        ir = np.minimum((rb - r_in).astype(int), 29)
        radial = np.bincount(ir, -w0 * (dx * ux + dy * uy), 30)
        azimuthal = np.bincount(ir, -w0 * (dy * ux - dx * uy), 30)
        assert np.allclose(tsums[:, 0, 0], radial, rtol=0, atol=1e-12)
        assert np.allclose(tsums[:, 0, 1], azimuthal, rtol=0, atol=1e-12)
        rr = np.hypot(tx, ty)
        assert np.all((rr >= r_in) & (rr <= r_out))


def test_buffered_steps_of_several_spots_against_brute_force():
    """Buffers of 40 steps from several spots each, as the walk passes them, with a tiny
    skin and a 3-place loose list (tracers leave their slots and are sorted again often):
    after every call the same updates, the same positions to the bit, the same anchors,
    and the same (r̂, θ̂) bin sums as the brute-force NumPy update step by step."""
    inf = Influence("uniform", 2.5, 0.15, 0.8)
    r_in, r_out = 30.0, 60.0
    rng = np.random.default_rng(5)
    tx, ty = initial_positions_annulus(rng, 3000, "random", r_in, r_out)
    exit_step = np.full(len(tx), -1, dtype=np.int64)
    cells = sorted_cells(tx, ty, exit_step, (-r_out, r_out, -r_out, r_out), inf.radius,
                         skin=0.02, loose=3)
    ref_x, ref_y = tx.copy(), ty.copy()
    anchor, ref_anchor = fresh_anchor(tx, ty), fresh_anchor(tx, ty)
    bins = (r_in, 10 / (r_out - r_in), 2 * np.pi / 8)
    tsums, ref_tsums = np.zeros((10, 8, 2)), np.zeros((10, 8, 2))
    spot = sorts = spots_per_call = 0
    for call in range(40):
        radius = rng.uniform(r_in, r_in + 8.0, 40)
        angle = rng.uniform(0, 2 * np.pi, 40)
        credits = np.column_stack([radius * np.cos(angle), radius * np.sin(angle),
                                   rng.normal(0, 20, (40, 2))])
        spots = spot + np.cumsum(rng.random(40) < 0.2)
        spot = spots[-1]
        spots_per_call += len(np.unique(spots)) > 1
        start = cells.start.copy()
        moved = kernels.move_tracers_annulus(credits, np.column_stack([np.zeros(40, int), spots]),
                                             40, inf.kernel_args(),
                                             (tx, ty, exit_step, anchor), cells, (r_in, r_out),
                                             tsums, bins)
        sorts += not np.array_equal(cells.start, start)
        assert moved == sum(numpy_move_tracers_annulus(ref_x, ref_y, *c, inf, r_in, r_out,
                                                       ref_anchor, s, ref_tsums, bins)
                            for c, s in zip(credits, spots))
        kernels.sync_positions(tx, ty, exit_step, cells)
        assert np.array_equal(tx, ref_x) and np.array_equal(ty, ref_y)
        assert all(np.array_equal(a, b) for a, b in zip(anchor, ref_anchor))
        # the same kicks, summed in another order
        assert np.allclose(tsums, ref_tsums, rtol=0, atol=1e-12)
    assert sorts > 10 and spots_per_call > 30, (sorts, spots_per_call)


def test_lattice_and_random_starts_fill_the_annulus():
    for start in ("lattice", "random"):
        x, y = initial_positions_annulus(np.random.default_rng(3), 4000, start, 30.0, 60.0)
        r = np.hypot(x, y)
        assert len(x) == 4000 and np.all((r > 30) & (r < 60))
        # uniform in area: the fraction inside r < 45 is (45² − 30²)/(60² − 30²) = 0.4167,
        # to 4 binomial standard errors (the lattice is much closer than that)
        frac = np.mean(r < 45)
        assert abs(frac - 0.4167) < 4 * np.sqrt(0.4167 * 0.5833 / 4000)


def test_no_couette_tracers_by_default_and_same_walk():
    plain = make_geometry(_cfg("run.spots=30"))
    assert "tracer_velocity_r" not in plain.FIELDS
    with_tracers = make_geometry(_cfg("run.spots=30", "tracers.count=100"))
    assert {"tracer_velocity_r", "tracer_velocity_theta"} <= set(with_tracers.FIELDS)
    a = plain.walk(np.random.default_rng(2), 30)
    b = with_tracers.walk(np.random.default_rng(2), 30)
    assert a.tracers is None and "tracers" not in a.counters()
    assert b.tracers.updates > 0 and len(b.tracers.exit_step) == 100
