"""A geometry defined in a file of its own, outside the package, is registered, configured,
run, written, read back, compared, plotted and benched without an edit anywhere else: the
acceptance test of "a new geometry is one file" (docs/adding-a-geometry.md)."""
from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import pytest

from mcspot import config, registry
from mcspot.config import ConfigError

TOY = textwrap.dedent('''
    import json, sys
    import mcspot
    from mcspot import bench, config, registry
    from mcspot.config import ConfigError, Setting
    from mcspot.geometries.silo import Silo

    @registry.register
    class NarrowSilo(Silo):
        """A silo with its own kind, one key of its own and other defaults."""
        kind = "narrow_silo"
        SETTINGS = {**Silo.SETTINGS,
                    "geometry": {**Silo.SETTINGS["geometry"],
                                 "label": Setting("toy", str, "a label")}}
        DEFAULTS = {"geometry": {"width": 16.0, "height": 24.0, "orifice_width": 4.0},
                    "spot": {"step": 2.0}}

        def describe(self):
            return "narrow " + super().describe()

    out = sys.argv[1]
    result = mcspot.run(settings={"geometry.kind": "narrow_silo", "run.realizations": 3,
                                  "run.spots": 400, "run.workers": 1}, output=out)
    again = mcspot.load(out)
    try:
        config.load(assignments=["geometry.kind=narrow_silo", "geometry.colour=red"])
        bad_key = ""
    except ConfigError as exc:
        bad_key = str(exc)
    print(json.dumps({
        "kinds": list(registry.kinds()),
        "label": result.config.geometry.label,
        "width": result.config.geometry.width,
        "stored_kind": json.loads(again.attrs["config_json"])["geometry"]["kind"],
        "fields": sorted(again.fields.data_vars)[:3],
        "compared": [f.name for f in again.compare().fields],
        "figures": again.plot(),
        "bench": [kind for kind, _ in bench.bench_walks()],
        "bad_key": bad_key,
    }))
''')


def test_a_geometry_in_its_own_file_runs_end_to_end(tmp_path):
    script = tmp_path / "narrow_silo.py"
    script.write_text(TOY)
    out = tmp_path / "narrow.h5"
    p = subprocess.run([sys.executable, str(script), str(out)], capture_output=True,
                       text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    r = json.loads(p.stdout.strip().splitlines()[-1])
    assert "narrow_silo" in r["kinds"]
    assert r["label"] == "toy" and r["width"] == 16.0
    assert r["stored_kind"] == "narrow_silo"
    assert r["compared"] == ["spot_density", "velocity_x", "velocity_z"]
    assert r["figures"] == [str(out.with_suffix(".png"))] and out.with_suffix(".png").exists()
    assert "narrow_silo" in r["bench"]
    assert "[geometry] colour: unknown key for geometry kind 'narrow_silo'" in r["bad_key"]
    assert "label" in r["bad_key"]          # the allowed keys include the new one


def test_every_registered_kind_has_what_config_needs():
    for kind in registry.kinds():
        cls = registry.geometry_class(kind)
        assert cls.kind == kind
        cfg = config.load(assignments=[f"geometry.kind={kind}"])
        assert cfg.kind == kind and cfg.to_dict()["geometry"]["kind"] == kind


def test_the_default_run_is_the_default_kinds_defaults():
    assert config.load().to_dict() == config.defaults()
    assert config.load().kind == registry.default_kind()


def test_an_unknown_kind_names_the_registered_ones():
    with pytest.raises(ConfigError) as info:
        config.load(assignments=["geometry.kind=funnel"])
    for kind in registry.kinds():
        assert repr(kind) in str(info.value)


def test_a_kind_registered_twice_is_refused():
    cls = registry.geometry_class(registry.default_kind())
    imposter = type("Imposter", (), {"kind": cls.kind})
    with pytest.raises(ValueError, match="registered twice"):
        registry.register(imposter)
    assert registry.geometry_class(cls.kind) is cls


def test_old_module_names_still_import_with_a_warning():
    import importlib
    import sys

    from mcspot.physics import torque_minimization
    sys.modules.pop("mcspot.torque_minimization", None)
    with pytest.warns(DeprecationWarning, match="mcspot.physics.torque_minimization"):
        old = importlib.import_module("mcspot.torque_minimization")
    assert old.band_center is torque_minimization.band_center
    with pytest.raises(ModuleNotFoundError):
        importlib.import_module("mcspot.no_such_module")


def test_the_built_in_smoke_settings_are_the_silo_run_files():
    import os
    runs = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(
        os.path.abspath(__file__)))), "runs")
    assert config.load(quick=True) == config.load(os.path.join(runs, "silo.toml"), quick=True)
    assert config.load(quick=True) != config.load()
