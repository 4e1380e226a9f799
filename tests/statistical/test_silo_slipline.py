"""The stochastic flow rule in the silo: the slip-line rule along the slip lines of the
silo's Mohr-Coulomb field ([walk] rule = 'slipline', [flow] drift = 'mcp', docs/physics.md
§9.9). The Monte Carlo agrees with its continuum, whose solver carries the rule's cross
diffusion D_xz; the power checks: the same continuum without D_xz, and the seed rule's
continuum in the same field, are rejected."""
import dataclasses

import numpy as np
import pytest

from mcspot import config
from mcspot.analysis.compare import compare
from mcspot.config import ConfigError
from mcspot.geometries.silo import Silo
from mcspot.io.results import read_result
from helpers import pooled_run

pytestmark = pytest.mark.slow

SFR = ["flow.drift=mcp", "walk.rule=slipline", "walk.substeps=16"]


@pytest.fixture(scope="module")
def sfr_smoke(tmp_path_factory):
    """The smoke run's size and seed (mcspot run --quick --set ...)."""
    cfg = config.load(assignments=[*SFR, "run.workers=1", "run.realizations=6",
                                   "run.spots=10000"])
    path = tmp_path_factory.mktemp("silo_sfr") / "silo_sfr.h5"
    pooled_run(cfg, path)
    return read_result(path)


def test_sfr_silo_agrees_with_its_continuum(sfr_smoke):
    c = compare(sfr_smoke)
    for f in c.fields:
        assert f.dof > 300, f
        assert f.p_value >= c.per_test_threshold, f
    assert c.agree
    assert sfr_smoke.run["walk_parts"] > 16 * 0.9 * sfr_smoke.run["spot_steps"]


def tampered(result, geometry):
    continuum, refine = geometry.continuum()
    return dataclasses.replace(result, continuum=continuum,
                               nuisance_response=geometry.nuisance_response(refine))


def test_the_cross_diffusion_matters_and_the_seed_rule_is_another_model(sfr_smoke,
                                                                       monkeypatch):
    silo = Silo.from_config(sfr_smoke.config)
    from mcspot.kernels import walk_box_rule
    original = walk_box_rule.table_moment_field

    def without_cross(*args):
        m = original(*args)
        m[:, 3] = 0.0
        return m
    monkeypatch.setattr(walk_box_rule, "table_moment_field", without_cross)
    assert not compare(tampered(sfr_smoke, silo)).agree
    monkeypatch.undo()
    seed = Silo.from_config(sfr_smoke.config.replace(walk={"rule": "seed", "substeps": 1}))
    assert not compare(tampered(sfr_smoke, seed)).agree


@pytest.mark.parametrize("assignments, words", [
    (["walk.rule=slipline"], "set [flow] drift = 'mcp'"),
    (["walk.rule=slipline", "flow.drift=mcp"], "at least 4 parts per step"),
    ([*SFR, "tracers.count=100"], "no tracers and no face tally yet"),
    (["flow.drift=mcp", "walk.substeps=16", "flow.face_tally=true"],
     "no tracers and no face tally yet"),
    (["walk.substeps=4"], "with [flow] drift = 'vertical' takes whole steps"),
])
def test_slipline_settings_the_silo_cannot_run_are_refused(assignments, words):
    with pytest.raises(ConfigError) as info:
        config.load(assignments=assignments)
    assert words in str(info.value) and "\n" not in str(info.value)
