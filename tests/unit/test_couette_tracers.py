"""Grain tracers in the closed Couette cell: no radial drift away from the walls (with a
power check), the azimuthal tracer velocity against the smoothed bare u_θ, tracers kept
inside, exact displacement bookkeeping, determinism and the H5MD layout."""
import h5py
import numpy as np
import pytest

from mcspot import config, kernels
from mcspot.analysis.compare import compare
from mcspot.engine.realization import realization_seed, run_realization
from mcspot.geometries import make_geometry
from mcspot.io.results import read_result
from helpers import pooled_run
from mcspot.physics.reference import move_tracers_annulus as numpy_move_tracers_annulus
from mcspot.physics.tracers import Influence, fresh_anchor, initial_positions_annulus, sorted_cells

COUETTE = ["geometry.kind=couette", "grid.spacing=1", "couette.burn_in=10", "couette.steps=100",
           "walk.substeps=4", "tracers.initial=random", "run.workers=1", "run.seed=11",
           "compare.min_visits=200", "compare.exclude_walls=1.5"]   # 3 sub-step lengths


def _cfg(*extra):
    return config.load(assignments=COUETTE + list(extra))


def _displacements(samples, edges):
    """One realization's mean radial and azimuthal (r Δθ) displacement between successive
    trajectory samples, of the tracers starting each sample interval in each radial bin
    of ``edges``: (radial, azimuthal), one value per bin."""
    x, y = samples[..., 0], samples[..., 1]
    r, theta = np.hypot(x, y), np.arctan2(y, x)
    dr = (r[1:] - r[:-1]).ravel()
    dt = (np.angle(np.exp(1j * (theta[1:] - theta[:-1]))) * r[:-1]).ravel()
    idx = np.digitize(r[:-1].ravel(), edges) - 1
    ok = (idx >= 0) & (idx < len(edges) - 1)
    n = np.bincount(idx[ok], minlength=len(edges) - 1)
    return np.bincount(idx[ok], dr[ok], len(n)) / n, np.bincount(idx[ok], dt[ok], len(n)) / n


def test_tracers_do_not_drift_radially_away_from_walls_and_the_test_has_power():
    """In the closed cell no grain crosses a circle on average. From the trajectories of
    each realization: the mean radial displacement per sample interval of the tracers that
    start it at least R_s beyond the wall layer (3 sub-step lengths) of the inner wall,
    averaged over six 1 d bins there; over 20
    realizations its mean is zero to its standard error (|z| < 4). Power: a radial drift of
    3 % of the azimuthal displacement on the same bins would stand at more than 4 standard
    errors, and the same statistic over the first R_s next to the inner wall sees the
    inward push there (|z| > 6: ŵ reaches the wall layer, where the credited u_r is
    inward)."""
    cfg = _cfg("tracers.count=3000", "run.spots=600", "tracers.sample_interval=20")
    g = make_geometry(cfg)
    margin = 3 * g.step / np.sqrt(g.substeps) + g.tracers.influence.radius
    away = np.arange(g.inner_radius + margin, g.inner_radius + margin + 6.01, 1.0)
    wall = np.array([g.inner_radius, g.inner_radius + g.tracers.influence.radius])
    stats = {"r": [], "theta": [], "wall": []}
    for k in range(20):
        t = g.walk(np.random.default_rng(realization_seed(cfg.run.seed, k)), 600).tracers
        radial, azimuthal = _displacements(t.samples, away)
        stats["r"].append(radial.mean())
        stats["theta"].append(azimuthal.mean())
        stats["wall"].append(_displacements(t.samples, wall)[0][0])
    mean = {k: np.mean(v) for k, v in stats.items()}
    sem = {k: np.std(v, ddof=1) / np.sqrt(len(v)) for k, v in stats.items()}
    assert abs(mean["r"] / sem["r"]) < 4, (mean, sem)
    assert mean["theta"] / sem["theta"] > 20
    assert 0.03 * mean["theta"] > 4 * sem["r"], (mean, sem)
    assert abs(mean["wall"] / sem["wall"]) > 6, (mean, sem)


def _aggregate(fields, name, rows):
    """One realization's field averaged over the bins ``rows`` (all θ)."""
    return float(fields[name][rows].mean())


def test_tracer_velocity_fields_away_from_walls():
    """The per-kick tracer velocity field, per realization averaged over θ and the bins at
    least R_s beyond both wall layers (``comparison_mask``): its azimuthal part agrees with the smoothed continuum u_θ
    (scaled by the bare Monte Carlo's amplitude, which the continuum leaves open,
    docs/physics.md §5) to 4 standard errors; and over the bins next to the inner wall,
    where ŵ reaches the wall layer of the credited u_r, the radial part is clearly nonzero.
    Away from the walls the radial part is zero to 4 standard errors, where 5 % of the
    azimuthal part would stand out (kicks credited at the tracers' anchors, docs/physics.md
    §7; credited just before each kick it showed an inward offset of about 1 %)."""
    cfg = _cfg("tracers.count=3000", "run.spots=300")
    g = make_geometry(cfg)
    n = 14
    reals = [run_realization(cfg, k) for k in range(n)]
    visits = sum(r.visits for r in reals)
    away = g.comparison_mask(cfg.compare, "tracer_velocity_r") & (visits >= 200)
    r = g.grid.x
    wall = np.broadcast_to(((r < g.inner_radius + g.tracers.influence.radius))[:, None],
                           g.grid.shape)
    assert away.sum() >= 5
    values = {key: np.array([_aggregate(x.fields, name, rows) for x in reals])
              for key, name, rows in (("theta", "tracer_velocity_theta", away),
                                      ("r", "tracer_velocity_r", away),
                                      ("bare", "velocity_theta", away),
                                      ("wall_r", "tracer_velocity_r", wall))}
    mean = {k: v.mean() for k, v in values.items()}
    sem = {k: v.std(ddof=1) / np.sqrt(n) for k, v in values.items()}
    continuum, _ = g.continuum()
    amplitude = mean["bare"] / continuum["velocity_theta"][away].mean()
    expected = amplitude * continuum["tracer_velocity_theta"][away].mean()
    tolerance = 4 * np.hypot(sem["theta"], expected * sem["bare"] / mean["bare"])
    assert mean["theta"] / sem["theta"] > 20
    assert abs(mean["theta"] - expected) < tolerance, (mean["theta"], expected, tolerance)
    assert abs(mean["wall_r"] / sem["wall_r"]) > 6, (mean["wall_r"], sem["wall_r"])
    assert abs(mean["r"]) < 4 * sem["r"], (mean["r"], sem["r"])
    assert 0.05 * mean["theta"] > 4 * sem["r"], (mean, sem)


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


def test_couette_tracers_same_for_one_and_two_workers(tmp_path, same_ensemble):
    cfg = _cfg("tracers.count=500", "run.spots=20", "run.realizations=4",
               "tracers.sample_interval=5", "tracers.initial=lattice")
    pooled_run(cfg, tmp_path / "one.h5", workers=1)
    pooled_run(cfg, tmp_path / "two.h5", workers=2)
    a, b = read_result(tmp_path / "one.h5"), read_result(tmp_path / "two.h5")
    same_ensemble(a, b)
    assert np.array_equal(a.tracers["samples"], b.tracers["samples"], equal_nan=True)
    with h5py.File(tmp_path / "one.h5") as f:
        pos = f["particles/tracers/position"]
        assert pos["value"].shape == (20 // 5 + 1, 500, 2)
        assert list(pos["step"][:3]) == [0, 5, 10]
        assert list(f["particles/tracers/box/edges"]) == [120.0, 120.0]
        assert "observables/tracer_dispersion" not in f
        for name in ("tracer_velocity_r", "tracer_velocity_theta"):
            assert set(f[f"fields/{name}"]) >= {"mean", "sem", "count"}
    assert {"tracer_velocity_r", "tracer_velocity_theta"} <= {c.name for c in compare(a).fields}


def test_no_couette_tracers_by_default_and_same_walk():
    plain = make_geometry(_cfg("run.spots=30"))
    assert "tracer_velocity_r" not in plain.FIELDS
    with_tracers = make_geometry(_cfg("run.spots=30", "tracers.count=100"))
    assert {"tracer_velocity_r", "tracer_velocity_theta"} <= set(with_tracers.FIELDS)
    a = plain.walk(np.random.default_rng(2), 30)
    b = with_tracers.walk(np.random.default_rng(2), 30)
    assert a.tracers is None and "tracers" not in a.counters()
    assert b.tracers.updates > 0 and len(b.tracers.exit_step) == 100


@pytest.mark.parametrize("setting, words", [
    ("tracers.count=100000", "[tracers] count = 100000: 100000 tracer grains do not fit; at "
     "most 8640 fit in the annulus 30 < r < 60 d"),
    ("spot.radius=16", "[spot] radius = 16.0: must be below half the gap"),
])
def test_bad_couette_tracer_settings_exit_2(run_cli, tmp_path, setting, words):
    proc = run_cli("run", "--set", "geometry.kind=couette", "--set", setting,
                   "-o", str(tmp_path / "x.h5"))
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], proc.stderr
