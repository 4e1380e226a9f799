"""Grain tracers: influence normalisation, neighbour search, boundaries, the tracer velocity
field against the smoothed bare field, determinism, output layout and bad input."""
import json

import h5py
import numpy as np
import pytest

from mcspot import config, kernels
from mcspot.analysis.compare import compare, compare_field
from mcspot.geometries import make_geometry
from mcspot.io.results import read_result
from mcspot.engine.merge import merge_files
from mcspot.physics.reference import move_tracers as numpy_move_tracers
from mcspot.physics.reference import walk_box_tracers as numpy_walk_box_tracers
from helpers import pooled_run
from mcspot.physics.tracers import Influence, fresh_bin_anchor, initial_positions, sorted_cells

SILO = ["geometry.width=30", "geometry.height=36", "geometry.orifice_width=4", "spot.step=2",
        "grid.spacing=2", "run.workers=1", "run.seed=5"]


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


@pytest.mark.parametrize("kind", ["uniform", "gaussian"])
def test_tracer_velocity_agrees_with_smoothed_bare_field(tmp_path, kind):
    """The tracer velocity field is the bare (midpoint) velocity field convolved with the
    normalised influence function, computed on the continuum side with scipy. Random
    starts make every bin's tracers a uniform sample of it."""
    cfg = config.load(assignments=SILO + ["tracers.count=1100", "tracers.initial=random",
                                          "spot.free_volume=0.002",
                                          "run.spots=4000", "run.realizations=24",
                                          f"spot.influence={kind}", "compare.min_visits=500"])
    pooled_run(cfg, tmp_path / "t.h5", workers=2)
    result = read_result(tmp_path / "t.h5")
    c = {f.name: f for f in compare(result).fields}
    for name in ("tracer_velocity_x", "tracer_velocity_z"):
        assert c[name].dof > 100, name
        assert c[name].agree, (name, c[name])
    # and the test can tell: the same tracer field against the unsmoothed continuum fails
    mask = make_geometry(cfg).comparison_mask(cfg.compare) & (result.visits >= 500)
    f = result.fields["tracer_velocity_z"]
    bare = compare_field("unsmoothed", f.mean, f.sem, 24, result.continuum["velocity_z"],
                         mask, 1e-4, result.nuisance_response["velocity_z"])
    assert not bare.agree and bare.chi2 > 2 * bare.dof


def test_same_trajectories_for_one_and_two_workers(tmp_path, same_ensemble):
    cfg = config.load(assignments=SILO + ["tracers.count=500", "run.spots=1000",
                                          "run.realizations=4", "tracers.sample_interval=20"])
    pooled_run(cfg, tmp_path / "one.h5", workers=1)
    pooled_run(cfg, tmp_path / "two.h5", workers=2)
    a, b = read_result(tmp_path / "one.h5"), read_result(tmp_path / "two.h5")
    same_ensemble(a, b)
    assert np.array_equal(a.tracers["samples"], b.tracers["samples"], equal_nan=True)
    assert np.array_equal(a.tracers["exit_step"], b.tracers["exit_step"])


def test_h5md_layout_and_resume(tmp_path, same_ensemble):
    cfg = config.load(assignments=SILO + ["tracers.count=500", "run.spots=1000",
                                          "run.realizations=4", "tracers.sample_interval=20"])
    pooled_run(cfg, tmp_path / "full.h5")
    with h5py.File(tmp_path / "full.h5") as f:
        assert list(f["h5md"].attrs["version"]) == [1, 1]
        assert f["h5md/creator"].attrs["name"] == "mcspot"
        pos = f["particles/tracers/position"]
        assert pos["value"].shape == (1000 // 20 + 1, 500, 2)
        assert list(pos["step"][:3]) == [0, 20, 40]
        assert pos["time"].shape == pos["step"].shape
        assert list(f["particles/tracers/id"][:3]) == [0, 1, 2]
        assert "b_p" in f["observables/tracer_dispersion"].attrs
        for name in ("tracer_velocity_x", "tracer_velocity_z"):
            assert set(f[f"fields/{name}"]) >= {"mean", "sem", "count"}
    half = cfg.replace(run={"realizations": 2})
    pooled_run(half, tmp_path / "part.h5")
    pooled_run(cfg, tmp_path / "part.h5", resume=True)
    a, b = read_result(tmp_path / "full.h5"), read_result(tmp_path / "part.h5")
    same_ensemble(a, b)
    assert np.array_equal(a.tracers["samples"], b.tracers["samples"], equal_nan=True)
    assert len(a.run["b_p_by_realization"]) == 4
    assert np.array_equal(a.run["b_p_by_realization"], b.run["b_p_by_realization"])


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


@pytest.mark.parametrize("setting, words", [
    ("spot.radius=0.3", "[spot] radius = 0.3: must be a spot radius R_s >= 0.5"),
    ("spot.free_volume=1.0", "[spot] free_volume = 1.0: must be a free area V_s in (0, 0.7854]"),
    ("tracers.count=100000", "[tracers] count = 100000: 100000 tracer grains do not fit"),
    ("tracers.packing_fraction=0.95", "[tracers] packing_fraction = 0.95:"),
    ("spot.influence=cone", "[spot] influence = 'cone': must be one of 'uniform', 'gaussian'"),
    ("tracers.initial=hex", "[tracers] initial = 'hex': must be one of 'lattice', 'random'"),
    ("tracers.count=5000 tracers.sample_interval=1", "[tracers] sample_interval = 1: 1000002 "
     "samples of 5000 tracers take 74.5 GiB, more than 2 GiB; sample less often"),
    ("tracers.count=5 tracers.packing_fraction=0.5", "give one of them, the other 0"),
])
def test_bad_tracer_settings_exit_2(run_cli, tmp_path, setting, words):
    sets = [a for s in setting.split() for a in ("--set", s)]
    proc = run_cli("run", *sets, "-o", str(tmp_path / "x.h5"))
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr


def test_cli_run_with_tracers_prints_diffusion_and_draws(run_cli, tmp_path):
    proc = run_cli("run", *[a for s in SILO for a in ("--set", s)], "--set", "run.spots=1500",
                   "--set", "tracers.packing_fraction=0.7", "--set", "tracers.sample_interval=30",
                   "--realizations", "2", "-q", "-o", "t.h5", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    line = next(s for s in proc.stdout.splitlines() if s.startswith("tracers, all realizations"))
    b_p = float(line.split("b_p = ")[1].split()[0])
    assert 0 < b_p < 1 and "Peclet number d/b_p" in line
    for name in ("t.png", "t-layers.png", "t-trajectories.png"):
        assert (tmp_path / name).stat().st_size > 10_000
    info = run_cli("info", "t.h5", cwd=tmp_path)
    assert info.returncode == 0 and "Peclet number" in info.stdout
    info = json.loads(run_cli("info", "t.h5", "--json", cwd=tmp_path).stdout)["tracers"]
    assert info["b_p"] == b_p or abs(info["b_p"] / b_p - 1) < 1e-3
    assert info["tracers"] == round(0.7 * 30 * 36 / (np.pi / 4)) and info["samples"] == 51
    # b_p and its error come from the spread of the realizations' own fits
    assert "mean and s.e. over 2 realizations" in line and info["b_p_realizations"] == 2
    each = read_result(tmp_path / "t.h5").run["b_p_by_realization"]
    assert len(each) == 2 and np.isclose(info["b_p"], each.mean(), rtol=1e-12)
    assert np.isclose(info["b_p_sem"], each.std(ddof=1) / np.sqrt(2), rtol=1e-12)
    assert np.isclose(info["peclet_number_sem"], info["b_p_sem"] / info["b_p"] ** 2)


def test_random_starts_say_b_p_is_not_measured(run_cli, tmp_path):
    proc = run_cli("run", *[a for s in SILO for a in ("--set", s)], "--set", "run.spots=300",
                   "--set", "tracers.count=400", "--set", "tracers.initial=random",
                   "--realizations", "2", "-q", "--no-figure", "-o", "t.h5", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "b_p not measured (it needs lattice starts" in proc.stdout


def test_merge_keeps_the_first_files_trajectories(tmp_path):
    cfg = config.load(assignments=SILO + ["tracers.count=300", "run.spots=600",
                                          "run.realizations=2", "tracers.sample_interval=60"])
    pooled_run(cfg, tmp_path / "a.h5")
    pooled_run(cfg.replace(run={"seed": 6}), tmp_path / "b.h5")
    merge_files([tmp_path / "a.h5", tmp_path / "b.h5"], tmp_path / "ab.h5")
    a, ab = read_result(tmp_path / "a.h5"), read_result(tmp_path / "ab.h5")
    assert int(ab.attrs["realizations"]) == 4 and ab.run["tracers"] == 4 * 300
    assert len(ab.run["b_p_by_realization"]) == 4
    assert np.array_equal(a.tracers["samples"], ab.tracers["samples"], equal_nan=True)


def test_diffusion_length_near_the_one_hit_estimate():
    """b_p against its estimate: a tracer hit by a step moves by −w ΔR, so per hit
    Var δx = w² L² and the mean fall is w L, and b_p = Var / (2 fall) = w L / 2 (uniform w).
    Walls (which bound δx) and the converging flow are left out of the estimate, so the
    band is a modelling one, 25 %; b_p is the mean over 8 realizations of the first
    sixth of the drainage, measured (32 realizations) 6 % above the estimate, and its
    standard error from their spread is small enough for the band to mean something."""
    cfg = config.load(assignments=["tracers.packing_fraction=0.8", "run.spots=3000",
                                   "tracers.sample_interval=30"])
    g = make_geometry(cfg)
    each = [g.realization_scalars(g.walk(np.random.default_rng(k), 3000))["b_p"]
            for k in range(8)]
    mean, sem = np.mean(each), np.std(each, ddof=1) / np.sqrt(len(each))
    estimate = g.tracers.influence.peak * g.step / 2
    assert sem < 0.05 * mean
    assert abs(mean / estimate - 1) < 0.25, (mean, sem, estimate)
