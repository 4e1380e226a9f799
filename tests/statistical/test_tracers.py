"""Grain tracers in the silo: the tracer velocity field against the smoothed bare field (with
a power check), and the diffusion length b_p against its one-hit estimate."""
import numpy as np
import pytest

from mcspot import config
from mcspot.analysis.compare import compare, compare_field
from mcspot.geometries import make_geometry
from mcspot.io.results import read_result
from helpers import SILO_TRACERS as SILO
from helpers import pooled_run

pytestmark = pytest.mark.slow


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
