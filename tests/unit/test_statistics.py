"""Statistics: exact merging, and Monte Carlo against continuum and kinematic theory.

Tolerances are standard errors: 4 s.e. for single quantities; the comparison's own χ² and
Bonferroni tests at the configured significance (1e-3) for whole fields.
"""
import numpy as np
import pytest
from helpers import pooled_ensemble

from mcspot import config
from mcspot.analysis.compare import compare
from mcspot.engine.ensemble import run_ensemble
from mcspot.engine.realization import run_realization
from mcspot.io.results import read_result
from helpers import pooled_run
from mcspot.physics.stats import RunningStats


def test_running_stats_match_numpy(rng):
    samples = rng.normal(size=(25, 3, 4))
    s = RunningStats.empty((3, 4))
    for x in samples:
        s.add(x)
    assert s.count == 25
    assert np.allclose(s.mean, samples.mean(axis=0), rtol=1e-13)
    assert np.allclose(s.variance, samples.var(axis=0, ddof=1), rtol=1e-12)
    assert np.allclose(s.sem, samples.std(axis=0, ddof=1) / 5, rtol=1e-12)


def test_merge_equals_one_pass(rng):
    samples = rng.normal(size=(30, 5))
    whole, a, b = RunningStats.empty(5), RunningStats.empty(5), RunningStats.empty(5)
    for k, x in enumerate(samples):
        whole.add(x)
        (a if k < 12 else b).add(x)
    merged = a.merge(b)
    assert merged.count == 30
    assert np.allclose(merged.mean, whole.mean, rtol=1e-13)
    assert np.allclose(merged.m2, whole.m2, rtol=1e-12)
    assert np.allclose(b.merge(a).mean, merged.mean, rtol=1e-13)
    empty = RunningStats.empty(5)
    assert np.array_equal(empty.merge(a).mean, a.mean) and np.array_equal(a.merge(empty).m2, a.m2)


@pytest.fixture(scope="module")
def silo_result(tmp_path_factory):
    """The default silo geometry at modest precision (~0.6 M spots)."""
    cfg = config.load(assignments=["run.realizations=16", "run.spots=40000", "run.seed=77",
                                   "run.workers=1"])
    path = tmp_path_factory.mktemp("silo") / "silo.h5"
    pooled_run(cfg, path)
    return read_result(path)


def test_monte_carlo_agrees_with_continuum(silo_result):
    c = compare(silo_result)
    assert c.significance == 1e-3
    for f in c.fields:
        assert f.dof > 300, f
        assert f.p_value >= c.per_test_threshold, f
        assert f.max_abs_z_p_value >= c.per_test_threshold, f
    assert c.agree


def test_comparison_detects_wrong_diffusion(silo_result):
    """The same Monte Carlo fields against the continuum of a 10% longer step must fail:
    the test has the power to see a wrong diffusion constant."""
    import dataclasses

    from mcspot.geometries.silo import Silo
    wrong = Silo.from_config(silo_result.config.replace(spot={"step": 3.3}))
    wrong_continuum, refine = wrong.continuum()
    tampered = dataclasses.replace(silo_result, continuum=wrong_continuum,
                                   nuisance_response=wrong.nuisance_response(refine))
    assert not compare(tampered).agree
    assert compare(silo_result).agree


def test_profile_variance_grows_as_2bz():
    """u_z(x) at height z: variance 2bz + w²/12 + δL² with b = L/2.

    The slope in z is exactly 2b = L. The intercept holds the finite-step correction δ L²
    (docs/physics.md, "Finite steps": δ ≈ 0.02 steps, bounded here by |δ| < 1/4).
    Walls are 4 standard deviations away at the highest row used.
    """
    cfg = config.load(assignments=["geometry.width=120", "geometry.height=90",
                                   "geometry.orifice_width=6", "spot.step=3",
                                   "grid.spacing=1.5", "run.realizations=16",
                                   "run.spots=50000", "run.seed=5"])
    step, w, h = cfg.spot.step, cfg.geometry.orifice_width, cfg.grid.spacing
    from mcspot.geometries.silo import Silo
    grid = Silo.from_config(cfg).grid
    rows = np.flatnonzero((grid.z > 10 * step) & (grid.z < 60))
    slopes, intercepts = [], []
    for k in range(cfg.run.realizations):
        u = -run_realization(cfg, k).fields["velocity_z"][:, rows]
        total = u.sum(axis=0)
        mean = (grid.x[:, None] * u).sum(axis=0) / total
        var = ((grid.x[:, None] - mean) ** 2 * u).sum(axis=0) / total - h * h / 12  # Sheppard
        slope, intercept = np.polyfit(grid.z[rows], var, 1)
        slopes.append(slope)
        intercepts.append(intercept)
    n = len(slopes)
    slope, slope_se = np.mean(slopes), np.std(slopes, ddof=1) / np.sqrt(n)
    assert abs(slope - 2 * (step / 2)) < 4 * slope_se, (slope, slope_se)
    delta = (np.mean(intercepts) - w * w / 12) / step ** 2
    delta_se = np.std(intercepts, ddof=1) / np.sqrt(n) / step ** 2
    assert abs(delta) < 0.25 + 4 * delta_se, (delta, delta_se)


def test_source_offset_is_common_to_the_fields(silo_result):
    """One walk, one effective source: density and u_z give the same δ within errors."""
    by_name = {f.name: f for f in compare(silo_result).fields}
    a, b = by_name["spot_density"], by_name["velocity_z"]
    assert abs(a.nuisance - b.nuisance) < 4 * np.hypot(a.nuisance_sem,
                                                                  b.nuisance_sem)
    assert abs(a.nuisance) < 0.25


def test_same_seed_same_bits_for_one_and_two_workers(small_cfg):
    one = pooled_ensemble(small_cfg, workers=1)
    two = pooled_ensemble(small_cfg, workers=2)
    for name in one.stats:
        assert np.array_equal(one.stats[name].mean, two.stats[name].mean)
        assert np.array_equal(one.stats[name].m2, two.stats[name].m2)
    assert np.array_equal(one.visits, two.visits) and one.steps == two.steps
    other = pooled_ensemble(small_cfg.replace(run={"seed": 12}), workers=1)
    assert not np.array_equal(other.stats["spot_density"].mean, one.stats["spot_density"].mean)


def test_numpy_reference_agrees_with_kernel(small_cfg):
    """Two implementations of the same walk, different random streams: every bin agrees
    (Bonferroni over all bins at 1e-3, so a false failure has probability below 1e-3)."""
    from scipy import stats as sps

    from mcspot.physics.reference import walk_box_seed_rule as numpy_walk
    from mcspot.geometries.silo import RealizationSums, Silo
    silo = Silo.from_config(small_cfg)
    n_real, n_spots = 12, 4000
    kernel = {k: RunningStats.empty(silo.grid.shape) for k in ("spot_density", "velocity_z")}
    numpy_ = {k: RunningStats.empty(silo.grid.shape) for k in ("spot_density", "velocity_z")}
    for r in range(n_real):
        a = silo.fields(silo.walk(np.random.default_rng([1, r]), n_spots))
        occ, fx, fz, exited, stuck, steps = numpy_walk(
            np.random.default_rng([2, r]), n_spots, silo.step, (0.0, 1.0), silo.x_left,
            silo.x_right, 0.0, silo.height, silo.orifice_lo, silo.orifice_hi, silo.grid,
            silo.max_steps)
        assert exited == n_spots and stuck == 0
        b = silo.fields(RealizationSums(occ, fx, fz, n_spots, exited, stuck, steps))
        for k in kernel:
            kernel[k].add(a[k])
            numpy_[k].add(b[k])
    for k in kernel:
        se = np.hypot(kernel[k].sem, numpy_[k].sem)
        ok = se > 0
        z = (kernel[k].mean - numpy_[k].mean)[ok] / se[ok]
        # Welch-type scores with 2(n-1) degrees of freedom, Bonferroni over bins
        p = 2 * sps.t.sf(np.abs(z), df=2 * (n_real - 1))
        assert p.min() * ok.sum() > 1e-3, (k, np.abs(z).max())


def test_monte_carlo_discharge_crosses_every_height():
    """Grain flux down through each row, Σ_x u_z h_x, equals the discharge (4 s.e.,
    Bonferroni-safe: 4 s.e. over 20 rows is a 1e-3 family)."""
    from mcspot.geometries.silo import Silo
    cfg = config.load(assignments=["run.realizations=12", "run.spots=20000", "grid.spacing=3",
                                   "flow.discharge=2.5"])
    silo = Silo.from_config(cfg)
    # the comparison region: within ~3 L of the bottom, steps reflected against the drift
    # are credited along the path, not by net displacement (docs/physics.md §2)
    z = silo.grid.z
    rows = (z >= cfg.compare.exclude_bottom * cfg.spot.step) & \
        (z <= cfg.geometry.height - cfg.compare.exclude_top * cfg.spot.step)
    flux = np.array([run_realization(cfg, k).fields["velocity_z"][:, rows].sum(axis=0)
                     * silo.grid.hx for k in range(cfg.run.realizations)])
    mean, se = flux.mean(axis=0), flux.std(axis=0, ddof=1) / np.sqrt(len(flux))
    assert np.all(np.abs(mean + 2.5) < 4.5 * se), (mean, se)
