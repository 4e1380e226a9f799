"""Grain tracers: influence normalisation, neighbour search against brute force, boundaries
and discharge, the walk with tracers against its plain-NumPy reference, no tracers by
default."""
import numpy as np
import pytest

from mcspot import config, kernels
from mcspot.geometries import make_geometry
from mcspot.physics.reference import move_tracers as numpy_move_tracers
from mcspot.physics.reference import walk_box_tracers as numpy_walk_box_tracers
from mcspot.physics.tracers import Influence, fresh_bin_anchor, initial_positions, sorted_cells
from helpers import SILO_TRACERS as SILO


def _lattice_state(h, width=40.0, height=40.0, radius=2.5):
    """Tracers on a square lattice of spacing h over [-width/2, width/2] × [0, height],
    in sorted cells; returns the arrays move_tracers takes."""
    xs = np.arange(-width / 2 + h / 2, width / 2, h)
    zs = np.arange(h / 2, height, h)
    tx, tz = (a.ravel().copy() for a in np.meshgrid(xs, zs, indexing="ij"))
    n = len(tx)
    exit_step = np.full(n, -1, dtype=np.int64)
    cells = sorted_cells(tx, tz, exit_step, (-width / 2, width / 2, 0.0, height), radius)
    return tx, tz, exit_step, cells


def _move(state, inf, mx, mz, dx, dz, width=40.0, height=40.0, tsums=None):
    """One step; the tracers' positions are brought up to date in tx, tz."""
    tx, tz, exit_step, cells = state
    if tsums is None:
        tsums = np.zeros((1, 1, 2))
    # a fresh anchor: the tracers' positions before this step (one step of its own spot)
    moved = kernels.move_tracers(np.array([[mx, mz, dx, dz]]), np.array([[1, 0]]), 1,
                                 inf.kernel_args(), (tx, tz, exit_step, fresh_bin_anchor(len(tx))),
                                 cells, (-width / 2, width / 2, 0.0, height, -1.0, 1.0), tsums,
                                 (0.0, 0.0, 1.0, 1.0))
    kernels.sync_positions(tx, tz, exit_step, cells)
    return moved


@pytest.mark.parametrize("kind", ["uniform", "gaussian"])
def test_influence_integrates_to_free_volume_over_packing(kind):
    """φ_p ∫ w dA = V_s: the normalisation, by quadrature on a fine polar grid."""
    inf = Influence(kind, 2.5, 0.15, 0.8)
    r = (np.arange(200_000) + 0.5) * (2.5 / 200_000)
    integral = np.sum(inf(r * r) * 2 * np.pi * r) * (2.5 / 200_000)
    # midpoint rule: error ≤ R³ max|w''| / 24n², far below 1e-9 here
    assert abs(0.8 * integral - 0.15) < 1e-9


@pytest.mark.parametrize("kind", ["uniform", "gaussian"])
def test_step_moves_exactly_the_tracers_within_the_radius(kind):
    """The cell-list kernel moves the tracers within R_s of the credit point by exactly
    −w ΔR, and no others, as the brute-force NumPy reference does, for many steps."""
    inf = Influence(kind, 2.5, 0.15, 0.8)
    state = _lattice_state(0.37)
    tx, tz = state[0], state[1]
    ref_x, ref_z = tx.copy(), tz.copy()
    rng = np.random.default_rng(1)
    for _ in range(300):
        mx, mz = rng.uniform(-12, 12), rng.uniform(8, 32)
        dx, dz = rng.normal(0, 3), rng.normal(3, 3)
        moved = _move(state, inf, mx, mz, dx, dz)
        inside = numpy_move_tracers(ref_x, ref_z, mx, mz, dx, dz, inf, -20.0, 20.0, 40.0)
        assert moved == inside
    # the uniform case is the same arithmetic, to the last bit; the Gaussian's exp differs
    # between numba and NumPy by an ulp or so of w (~1e-2), times |ΔR| (~10), per step
    tol = 0.0 if kind == "uniform" else 300 * 10 * 1e-2 * 4e-16
    assert np.max(np.abs(tx - ref_x)) <= tol and np.max(np.abs(tz - ref_z)) <= tol


def test_tracers_out_of_their_slots_still_move_exactly():
    """Kicks far beyond a tiny skin: tracers leave their slots, the loose list fills and
    everything is sorted again many times, steps away from the loose tracers skip them,
    and tracers are discharged through [−2, 2] at the bottom. At every step the kernel
    moves and discharges exactly the tracers the brute-force reference does, to the same
    positions."""
    inf = Influence("uniform", 2.5, 0.15, 0.8)
    rng = np.random.default_rng(3)
    tx, tz = rng.uniform(-10, 10, 800), rng.uniform(0, 20, 800)
    exit_step = np.full(800, -1, dtype=np.int64)
    cells = sorted_cells(tx, tz, exit_step, (-10.0, 10.0, 0.0, 20.0), 2.5, skin=0.02, loose=40)
    ref_x, ref_z, alive = tx.copy(), tz.copy(), np.ones(800, dtype=bool)
    anchor, tsums = fresh_bin_anchor(800), np.zeros((1, 1, 2))
    sorts = skipped = 0
    for k in range(400):
        # w0 |ΔR| ≈ 0.1 d per kick, twice the skin; every other step pushes the tracers
        # above the orifice down through it
        mx, mz, dx, dz = rng.uniform(-10, 10), rng.uniform(0, 20), *rng.normal(0, 8, 2)
        if k % 2:
            mx, mz, dz = rng.uniform(-3, 3), rng.uniform(0, 3), abs(dz) + 20
        box, start = cells.loose_box.copy(), cells.start.copy()
        skipped += cells.loose[0] > 0 and not (box[0] - 2.5 <= mx <= box[1] + 2.5
                                               and box[2] - 2.5 <= mz <= box[3] + 2.5)
        moved = kernels.move_tracers(np.array([[mx, mz, dx, dz]]), np.array([[k, k]]), 1,
                                     inf.kernel_args(), (tx, tz, exit_step, anchor), cells,
                                     (-10.0, 10.0, 0.0, 20.0, -2.0, 2.0), tsums,
                                     (0.0, 0.0, 1.0, 1.0))
        sorts += not np.array_equal(cells.start, start)
        assert moved == numpy_move_tracers(ref_x, ref_z, mx, mz, dx, dz, inf, -10.0, 10.0,
                                           20.0, 0.0, -2.0, 2.0, alive)
        assert np.array_equal(exit_step < 0, alive)
        kernels.sync_positions(tx, tz, exit_step, cells)
        assert np.array_equal(tx[alive], ref_x[alive]) and np.array_equal(tz[alive], ref_z[alive])
    # the paths this test is for were taken, often
    assert sorts > 20 and skipped > 20 and (~alive).sum() > 20, (sorts, skipped, (~alive).sum())


@pytest.mark.parametrize("kind", ["uniform", "gaussian"])
def test_displaced_area_per_step_is_free_volume_times_step(kind):
    """Σ (φ_p/n) Δp = −V_s ΔR for tracers spread uniformly: averaged over the credit point's
    place in the lattice cell (where the lattice sum is exact in expectation), to the
    standard error of that average."""
    h, vs, phi = 0.5, 0.15, 0.8
    inf = Influence(kind, 2.5, vs, phi)
    state = _lattice_state(h)
    tx0, tz0 = state[0].copy(), state[1].copy()
    rng = np.random.default_rng(2)
    area = phi * h * h          # grain area each tracer stands for: φ_p / n
    ratios = []
    for _ in range(2000):
        state[0][:], state[1][:] = tx0, tz0
        kernels.build_cells(state[0], state[1], state[2], state[3])
        mx, mz = rng.uniform(0, h), 20 + rng.uniform(0, h)
        dx, dz = 0.3, 1.7
        _move(state, inf, mx, mz, dx, dz)
        total = area * np.array([np.sum(state[0] - tx0), np.sum(state[1] - tz0)])
        ratios.append(total / (-vs * np.array([dx, dz])))
    ratios = np.array(ratios)
    mean, sem = ratios.mean(axis=0), ratios.std(axis=0, ddof=1) / np.sqrt(len(ratios))
    assert np.all(np.abs(mean - 1.0) < 4 * sem + 1e-12), (mean, sem)
    # the lattice sum itself is within the circle's boundary layer of the integral:
    # |N h² − π R²| ≤ π((R + h/√2)² − (R − h/√2)²) = 2√2 π R h (uniform; the Gaussian's
    # jump at R_s is e⁻² of its peak, and its smooth part's lattice error ~exp(−2π²σ²/h²))
    assert np.all(np.abs(ratios - 1.0) <= 2 * np.sqrt(2) * h / 2.5 + 1e-12)


@pytest.mark.parametrize("kind", ["uniform", "gaussian"])
def test_silo_walk_with_tracers_matches_numpy_reference(kind):
    """The whole walk with tracers against the plain-NumPy one spot at a time (same draws,
    brute-force neighbours): the same updates, discharges and final positions."""
    cfg = config.load(assignments=SILO + ["tracers.count=1000", "run.spots=300",
                                          f"spot.influence={kind}"])
    g = make_geometry(cfg)
    sums = g.walk(np.random.default_rng(4), 300)
    t = g.tracers
    tx, tz = initial_positions(None, t.count, "lattice", g.x_left, g.x_right, g.height)
    updates, steps, alive = numpy_walk_box_tracers(
        np.random.default_rng(4), 300, g.step, g.x_left, g.x_right, g.height, g.orifice_lo,
        g.orifice_hi, tx, tz, t.influence, g.max_steps)
    assert (updates, steps) == (sums.tracers.updates, sums.steps)
    assert np.array_equal(alive, sums.tracers.exit_step < 0) and (~alive).sum() > 10
    final = sums.tracers.samples[-1]
    assert np.max(np.abs(final[alive] - np.column_stack([tx, tz])[alive])) < 1e-9


def _silo_run(extra, seed=5, realizations=1):
    cfg = config.load(assignments=SILO + [f"run.seed={seed}",
                                          f"run.realizations={max(realizations, 2)}"] + extra)
    geometry = make_geometry(cfg)
    return cfg, geometry, geometry.walk(np.random.default_rng(seed), cfg.run.spots)


@pytest.mark.parametrize("initial", ["lattice", "random"])
def test_tracers_conserved_and_inside_walls(initial):
    """Every tracer is inside or discharged through the orifice (with its exit step);
    none is lost; those inside lie between the walls, above the bottom, below the top."""
    cfg, geometry, sums = _silo_run(["tracers.count=1000", "run.spots=3000",
                                     f"tracers.initial={initial}", "tracers.sample_interval=50"])
    t = sums.tracers
    final = t.samples[-1]
    gone = t.exit_step >= 0
    assert gone.sum() > 100                       # the silo drains
    assert np.all(np.isnan(final[gone])) and np.all(np.isfinite(final[~gone]))
    assert sums.counters()["tracers"] == 1000
    assert sums.counters()["tracers_discharged"] == gone.sum()
    assert np.all((t.exit_step[gone] >= 1) & (t.exit_step[gone] <= sums.steps))
    # a discharged tracer stays discharged: NaN in every sample after it first is
    first_nan = np.argmax(np.isnan(t.samples[:, :, 0]), axis=0)
    for k in np.flatnonzero(gone)[:50]:
        assert np.all(np.isnan(t.samples[first_nan[k]:, k, 0]))
    x, z = final[~gone].T
    assert np.all((x >= geometry.x_left) & (x <= geometry.x_right))
    assert np.all((z >= 0.0) & (z <= geometry.height))
    # discharged tracers left from above the orifice: their last position inside was near it
    last = t.samples[first_nan[gone] - 1, np.flatnonzero(gone)]
    assert np.all(np.abs(last[:, 0]) < 2 + 2.5 + 6) and np.all(last[:, 1] < 10)


def test_no_tracers_by_default_and_same_walk():
    """Without tracers nothing changes: no tracer fields, and the walk is the plain one."""
    cfg = config.load(assignments=SILO + ["run.spots=300"])
    geometry = make_geometry(cfg)
    assert "tracer_velocity_z" not in geometry.FIELDS
    sums = geometry.walk(np.random.default_rng(3), 300)
    plain = np.zeros((*geometry.grid.shape, 3))
    field, fx0, fz0, fhx, fhz = geometry.drift_field()
    g = geometry.grid
    kernels.walk_box_seed_rule(np.random.default_rng(3), 300, geometry.step, geometry.x_left,
                               geometry.x_right, 0.0, geometry.height, geometry.orifice_lo,
                               geometry.orifice_hi, field, fx0, fz0, fhx, fhz, g.x_lo, g.z_lo,
                               g.hx, g.hz, plain, geometry.max_steps)
    assert np.array_equal(sums.flux_z, plain[..., 2]) and sums.tracers is None
