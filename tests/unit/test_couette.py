"""The annular Couette cell: Monte Carlo against the continuum limit, the midpoint rule,
start-up independence, decay lengths and bad input."""
import dataclasses
import math

import numpy as np
import pytest

from mcspot import config
from mcspot.analysis.compare import compare
from mcspot.geometries.couette import Couette
from mcspot.io.results import read_result
from helpers import pooled_run
from mcspot.physics.stats import RunningStats

BASE = ["geometry.kind=couette", "geometry.inner_radius=30", "geometry.outer_radius=45",
        "grid.spacing=0.5", "walk.substeps=16", "couette.steps=100", "couette.burn_in=10",
        "run.spots=1000", "run.realizations=8", "run.workers=1"]


def ensemble(geometry, seeds, n_spots):
    stats = {name: RunningStats.empty(geometry.grid.shape) for name in geometry.FIELDS}
    for seed in seeds:
        fields = geometry.fields(geometry.walk(np.random.default_rng(seed), n_spots))
        for name in stats:
            stats[name].add(fields[name])
    return stats


@pytest.fixture(scope="module")
def seed_rule_result(tmp_path_factory):
    cfg = config.load(assignments=BASE)
    path = tmp_path_factory.mktemp("couette") / "couette.h5"
    pooled_run(cfg, path)
    return read_result(path)


def test_seed_rule_agrees_with_continuum(seed_rule_result):
    c = compare(seed_rule_result)
    for f in c.fields:
        assert f.dof >= 10, f
    assert c.agree, c


def test_comparison_detects_a_wrong_friction_angle(seed_rule_result):
    wrong_cfg = seed_rule_result.config.replace(material={"friction_angle": 25.0})
    wrong = Couette.from_config(wrong_cfg)
    fields, _ = wrong.continuum()
    tampered = dataclasses.replace(seed_rule_result, continuum=fields,
                                   nuisance_response=wrong.nuisance_response())
    assert not compare(tampered).agree


def test_decay_length_matches_continuum(seed_rule_result):
    a = compare(seed_rule_result).analysis
    assert a["decay_length_range"] == [33.0, 39.0]
    assert abs(a["decay_length"] - a["continuum_decay_length"]) < 4 * a["decay_length_sem"]
    assert 0.3 < a["decay_length"] / 3.0 < 0.7          # about L/2 (seed Fig. 2)


def test_radial_grain_velocity_vanishes_with_the_midpoint_rule():
    """In the closed cell u_r = 0 in every bin at least 3 sub-step lengths (3 L/√n) from the
    walls; crediting the start of each step instead leaves an inward grain drift there."""
    cfg = config.load(assignments=BASE)
    geometry = Couette.from_config(cfg)
    r = geometry.grid.x
    margin = 3 * geometry.step / math.sqrt(geometry.substeps)
    rows = (r >= geometry.inner_radius + margin) & (r <= geometry.outer_radius - margin)
    stats = ensemble(geometry, range(8), 1000)["velocity_r"]
    used = rows & (stats.sem[:, 0] > 0)
    z = stats.mean[used, 0] / stats.sem[used, 0]
    assert used.sum() > 10
    # Bonferroni over the bins at a family-wise 1e-3, with t(7) tails
    from scipy import stats as sps
    assert np.all(2 * sps.t.sf(np.abs(z), df=7) * used.sum() > 1e-3), z
    start = dataclasses.replace(geometry, credit_fraction=0.0)
    wrong = ensemble(start, range(8), 1000)["velocity_r"]
    z_wrong = wrong.mean[used, 0] / wrong.sem[used, 0]
    assert np.max(np.abs(z_wrong)) > 20


def test_result_does_not_depend_on_the_start():
    """Stationary start with a short burn-in and uniform start with a long one: same fields."""
    cfg = config.load(assignments=BASE)
    stationary = Couette.from_config(cfg)
    uniform = Couette.from_config(cfg.replace(couette={"start": "uniform", "burn_in": 60}))
    a = ensemble(stationary, range(8), 800)
    b = ensemble(uniform, range(100, 108), 800)
    from scipy import stats as sps
    for name in ("spot_density", "velocity_theta"):
        se = np.hypot(a[name].sem, b[name].sem)[:, 0]
        ok = se > 0
        z = (a[name].mean - b[name].mean)[ok, 0] / se[ok]
        assert np.all(2 * sps.t.sf(np.abs(z), df=14) * ok.sum() > 1e-3), (name, np.abs(z).max())


def test_continuum_zero_radial_flux_reproduces_eq1_solution():
    """Seed rule, D = L²/2 I: ρ = ρ_w exp((2/L) ∫ d_r dr) and u_θ = −L d_θ ρ (physics §4)."""
    cfg = config.load(assignments=BASE)
    g = Couette.from_config(cfg)
    sol = g._radial[0]
    d = g.drift_direction(sol.r)
    expected = np.exp(np.concatenate([[0.0], np.cumsum(0.5 * (d[1:, 0] + d[:-1, 0])
                                                       * np.diff(sol.r))]) * 2 / g.step)
    expected *= sol.density[0] / expected[0]
    assert np.allclose(sol.density, expected, rtol=1e-9)
    assert np.allclose(sol.flux_theta, g.step * d[:, 1] * sol.density, rtol=1e-9)


def test_velocity_is_normalised_to_the_wall_speed():
    g = Couette.from_config(config.load(assignments=BASE))
    fields, _ = g.continuum()
    # the first bin averages the profile over half a grain: just below the wall value 1
    assert 0.7 < fields["velocity_theta"][0, 0] < 1.0
    assert np.all(np.diff(fields["velocity_theta"][:, 0]) < 0)


def test_sense_of_rotation_flips_the_flow():
    a = Couette.from_config(config.load(assignments=BASE))
    b = Couette.from_config(config.load(assignments=BASE + ["geometry.rotation=-1"]))
    da, db = a.drift_direction(np.array([31.0])), b.drift_direction(np.array([31.0]))
    assert da[0, 0] == pytest.approx(db[0, 0]) and da[0, 1] == pytest.approx(-db[0, 1])


@pytest.mark.parametrize("assignment, fragments", [
    ("material.friction_angle=0", ["[material] friction_angle = 0", "(0, 90)"]),
    ("material.friction_angle=95", ["[material] friction_angle = 95", "(0, 90)"]),
    ("geometry.outer_radius=20", ["[geometry] outer_radius = 20", "must exceed", "inner_radius = 30"]),
    ("spot.step=20", ["[spot] step = 20", "smaller than the gap"]),
    ("geometry.rotation=2", ["[geometry] rotation = 2", "+1"]),
    ("couette.start=random", ["[couette] start = 'random'", "'stationary'"]),
    ("geometry.width=3", ["[geometry] width", "unknown key for geometry kind 'couette'"]),
    ("flow.discharge=1", ["[flow]", "belongs to geometry kind 'silo'"]),
    ("walk.backward_fraction=0.1", ["[walk] backward_fraction = 0.1", "slip-line rule only"]),
    ("walk.backward_fraction=0.5", ["[walk] backward_fraction = 0.5", "[0, 0.5)"]),
])
def test_bad_couette_input(assignment, fragments):
    with pytest.raises(config.ConfigError) as err:
        config.load(assignments=BASE + [assignment])
    for fragment in fragments:
        assert fragment in str(err.value)


def test_cli_bad_couette_input_exits_2(run_cli, tmp_path):
    proc = run_cli("run", "--set", "geometry.kind=couette", "--set", "material.friction_angle=90",
                   cwd=tmp_path)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "friction_angle" in proc.stderr


def test_run_files_load(repo):
    import os
    for name in ("couette.toml", "couette_slipline.toml"):
        cfg = config.load(os.path.join(repo, "runs", name))
        assert cfg.geometry.kind == "couette"
    assert config.load(os.path.join(repo, "runs", "couette_slipline.toml")).walk.rule == "slipline"


def test_slipline_rule_agrees_with_its_continuum(tmp_path):
    """The slip-line walk in 256 parts per step against the continuum with the same step
    moments (docs/physics.md §5: fixed-length parts converge like 1/n)."""
    cfg = config.load(assignments=BASE + ["walk.rule=slipline", "walk.substeps=256",
                                          "run.spots=300", "couette.steps=60",
                                          "compare.min_visits=200"])
    path = tmp_path / "slipline.h5"
    pooled_run(cfg, path)
    c = compare(read_result(path))
    assert all(f.dof >= 5 for f in c.fields), c
    assert c.agree, c
    a = c.analysis
    assert abs(a["decay_length"] - a["continuum_decay_length"]) < 4 * a["decay_length_sem"]


@pytest.mark.parametrize("rule", ["seed", "slipline"])
def test_numpy_reference_agrees_with_annulus_kernel(rule):
    """Independent NumPy implementation, different random streams: every bin agrees
    (Bonferroni over bins at a family-wise 1e-3)."""
    from scipy import stats as sps

    from mcspot.geometries.base import ClosedCellSums
    from mcspot.physics.reference import walk_annulus as numpy_walk
    g = Couette.from_config(config.load(assignments=BASE + [f"walk.rule={rule}",
                                                            "couette.steps=40"]))
    table, r0, dr = g.step_table
    a = ensemble(g, range(8), 300)
    b = {name: RunningStats.empty(g.grid.shape) for name in g.FIELDS}
    for k in range(8):
        rng = np.random.default_rng([9, k])
        x, y = g.initial_positions(rng, 300)
        sums, steps = numpy_walk(rng, rule, x, y, g.burn_in, g.steps, g.substeps, g.step,
                                 g.backward, g.inner_radius, g.outer_radius, table, r0, dr,
                                 g.grid)
        fields = g.fields(ClosedCellSums.from_kernel(sums, 300, steps, g.substeps))
        for name in b:
            b[name].add(fields[name])
    for name in g.FIELDS:
        se = np.hypot(a[name].sem, b[name].sem)[:, 0]
        ok = se > 0
        z = (a[name].mean - b[name].mean)[ok, 0] / se[ok]
        assert np.all(2 * sps.t.sf(np.abs(z), df=14) * ok.sum() > 1e-3), (name, np.abs(z).max())
