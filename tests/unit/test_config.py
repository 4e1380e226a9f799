"""Configuration: defaults, run files, --set, and every rejected input."""
import os

import pytest

from mcspot import config


def test_runs_silo_toml_equals_builtin_default(repo):
    assert config.load(os.path.join(repo, "runs", "silo.toml")) == config.load()


def test_layering_run_file_then_set(tmp_path):
    run_file = tmp_path / "r.toml"
    run_file.write_text("[spot]\nstep = 4\n[run]\nrealizations = 5\n")
    cfg = config.load(run_file, ["run.realizations=7", "geometry.kind=silo"])
    assert cfg.spot.step == 4.0 and isinstance(cfg.spot.step, float)
    assert cfg.run.realizations == 7
    assert cfg.geometry.width == config.DEFAULTS["geometry"]["width"]


def test_config_round_trips_through_json():
    import json
    cfg = config.load(assignments=["spot.step=2.5"])
    assert config.from_dict(json.loads(cfg.to_json())) == cfg


@pytest.mark.parametrize("assignment, fragments", [
    ("spot.step=-1", ["[spot] step = -1", "> 0"]),
    ("spot.step=0", ["[spot] step = 0", "> 0"]),
    ("geometry.width=-5", ["[geometry] width = -5", "> 0"]),
    ("geometry.orifice_width=80", ["[geometry] orifice_width = 80", "must not exceed", "width = 60"]),
    ("geometry.orifice_center=28", ["[geometry] orifice_center = 28", "between the walls"]),
    ("run.realizations=0", ["[run] realizations = 0", ">= 2"]),
    ("run.realizations=2.5", ["[run] realizations = 2.5", "integer"]),
    ("run.spots=true", ["[run] spots = true", "integer"]),
    ("spot.step=\"big\"", ["[spot] step = 'big'", "number"]),
    ("spot.stepp=3", ["[spot] stepp", "unknown key", "step"]),
    ("spots.step=3", ["[spots]", "unknown section"]),
    ("geometry.kind=funnel", ["[geometry] kind = 'funnel'", "'silo'"]),
    ("walk.rule=slipline", ["[walk] rule = 'slipline'", "'mcp'"]),
    ("spot.step=40", ["[spot] step = 40", "half"]),
    ("grid.spacing=100", ["[grid] spacing = 100", "must not exceed"]),
    ("compare.significance=1.5", ["[compare] significance = 1.5", "(0, 1)"]),
    ("nodot=3", ["--set 'nodot=3'", "section.key=value"]),
])
def test_bad_values_are_rejected_with_key_value_and_rule(assignment, fragments):
    with pytest.raises(config.ConfigError) as err:
        config.load(assignments=[assignment])
    for fragment in fragments:
        assert fragment in str(err.value)


def test_bad_run_files(tmp_path):
    missing = tmp_path / "missing.toml"
    with pytest.raises(config.ConfigError, match="no such file"):
        config.load(missing)
    broken = tmp_path / "broken.toml"
    broken.write_text("[spot\nstep = 3\n")
    with pytest.raises(config.ConfigError, match="not valid TOML"):
        config.load(broken)
    not_table = tmp_path / "flat.toml"
    not_table.write_text("spot = 3\n")
    with pytest.raises(config.ConfigError, match=r"must be a \[spot\] table"):
        config.load(not_table)
