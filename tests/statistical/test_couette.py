"""The annular Couette cell: Monte Carlo against the continuum limit (seed and slip-line
rules) with a power check, decay lengths, the midpoint rule and start-up independence."""
import dataclasses
import math

import numpy as np
import pytest

from mcspot import config
from mcspot.analysis.compare import compare
from mcspot.geometries.couette import Couette
from mcspot.io.results import read_result
from helpers import COUETTE_BASE as BASE
from helpers import couette_ensemble as ensemble
from helpers import pooled_run

pytestmark = pytest.mark.slow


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
