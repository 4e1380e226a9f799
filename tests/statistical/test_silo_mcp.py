"""The silo with the Mohr-Coulomb drift ([flow] drift = 'mcp', docs/physics.md §9.7):
Monte Carlo against its continuum at the smoke size, the power check (the same fields
against the vertical-drift continuum are rejected), the disagreement that more spots
resolve (§9.7: the fitted source offset grows to 0.08 steps, outside its bound), and its
disappearance when the steps are walked in 16 parts."""
import dataclasses

import pytest

from mcspot import config
from mcspot.analysis.compare import compare
from mcspot.geometries.silo import Silo
from mcspot.io.results import read_result
from helpers import pooled_run

pytestmark = pytest.mark.slow


def mcp_run(tmp_path_factory, *assignments):
    cfg = config.load(assignments=["flow.drift=mcp", "run.workers=1", *assignments])
    path = tmp_path_factory.mktemp("silo_mcp") / "silo_mcp.h5"
    pooled_run(cfg, path)
    return read_result(path)


@pytest.fixture(scope="module")
def mcp_smoke(tmp_path_factory):
    """The smoke run's size and seed (mcspot run --quick --set flow.drift=mcp)."""
    return mcp_run(tmp_path_factory, "run.realizations=6", "run.spots=10000")


def test_mcp_silo_agrees_with_its_continuum_at_the_smoke_size(mcp_smoke):
    c = compare(mcp_smoke)
    for f in c.fields:
        assert f.dof > 300, f
        assert f.p_value >= c.per_test_threshold, f
        assert f.max_abs_z_p_value >= c.per_test_threshold, f
    assert c.agree


def test_vertical_drift_continuum_is_rejected(mcp_smoke):
    vertical = Silo.from_config(mcp_smoke.config.replace(flow={"drift": "vertical"}))
    continuum, refine = vertical.continuum()
    tampered = dataclasses.replace(mcp_smoke, continuum=continuum,
                                   nuisance_response=vertical.nuisance_response(refine))
    assert not compare(tampered).agree


def test_more_spots_resolve_the_finite_step_error_and_parts_remove_it(tmp_path_factory):
    """At 4.8·10⁵ spots the whole-step walk disagrees (at 6.4·10⁵: χ² 1654 on 817 for
    spot_density, the source offset 0.082 ± 0.004 steps, outside its bound: docs/physics.md
    §9.7); the same walk in 16 parts of a step (the same moments per step) agrees: the
    difference is the finite step's error in the converging drift."""
    more = ["run.realizations=16", "run.spots=30000", "run.seed=15", "run.workers=2"]
    assert not compare(mcp_run(tmp_path_factory, *more)).agree
    parts = compare(mcp_run(tmp_path_factory, *more, "walk.substeps=16"))
    assert parts.agree and abs(parts.nuisance) < 0.02, parts
