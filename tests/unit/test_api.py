"""The scripting API (mcspot.run, mcspot.load, mcspot.open_sweep, Result) and the README's
scripting example, at settings of a second or so per run."""
from __future__ import annotations

import os
import re
import subprocess
import sys

import numpy as np
import pytest

import mcspot
from mcspot.config import ConfigError
from mcspot.io.results import ResultFileError, read_result

TINY = {"run.realizations": 2, "run.spots": 50, "couette.steps": 20, "couette.burn_in": 0,
        "walk.substeps": 4, "grid.spacing": 1.0, "run.workers": 1}
TINY_ARGS = [arg for key, value in TINY.items() for arg in ("--set", f"{key}={value}")]
SCRIPT = os.path.join("docs", "scripts", "sweep_decay_length.py")


@pytest.fixture(scope="module")
def couette(repo, tmp_path_factory):
    """Two tiny Couette runs with different seeds."""
    folder = tmp_path_factory.mktemp("api")
    run_file = os.path.join(repo, "runs", "couette.toml")
    a = mcspot.run(run_file, settings=TINY, output=folder / "a.h5")
    b = mcspot.run(run_file, settings={**TINY, "run.seed": 7}, output=folder / "b.h5")
    return a, b


def test_run_then_load_gives_the_file_bit_for_bit(couette):
    ran, _ = couette
    assert isinstance(ran, mcspot.Result)
    result = mcspot.load(ran.path)
    stored = read_result(ran.path)
    assert result.kind == "couette" and result.realizations == 2
    assert result.config == stored.config and result.config.run.spots == 50
    assert result.attrs["complete"]
    ds = result.fields
    axes = ("r", "theta")
    assert tuple(result.grid.axes) == axes and tuple(ds.sizes) == axes
    assert ds.sizes["r"] == 30                         # 30 d wide annulus, spacing 1
    assert ds["r"].attrs["units"] == "d" and ds["theta"].attrs["units"] == "rad"
    assert np.array_equal(ds["r"].values, result.grid.x)
    assert set(stored.fields) == {"spot_density", "velocity_r", "velocity_theta"}
    for name, f in stored.fields.items():
        for variable, data in ((name, f.mean), (f"{name}_sem", f.sem),
                               (f"{name}_count", f.count),
                               (f"continuum_{name}", stored.continuum[name])):
            assert ds[variable].dims == axes, variable
            assert ds[variable].dtype == data.dtype, variable
            assert np.array_equal(ds[variable].values, data), variable
        assert ds[name].attrs["units"] == f.units and ds[name].attrs["description"]
        assert ds[f"continuum_{name}"].attrs["units"] == f.units
    assert np.array_equal(ds["visits"].values, stored.visits)
    assert ds.attrs["kind"] == "couette" and ds.attrs["realizations"] == 2
    assert ds.attrs["seed"] == 2026 and ds.attrs["path"] == ran.path
    assert ds.attrs["mcspot_version"] == mcspot.__version__
    assert result.fields is ds                         # built once
    assert result.tracers is None
    assert repr(result).startswith("<mcspot.Result ") and "\n" not in repr(result)
    # the analysis is the stored one (the run wrote the geometry's analysis to /analysis)
    assert result.analysis["decay_length"] == stored.analysis["decay_length"]
    assert np.isfinite(result.analysis["decay_length"])


def test_selection_and_concat(couette):
    a, b = couette
    ds = a.fields
    r = ds["r"].values
    k = 5
    picked = ds.velocity_theta.sel(r=r[k] + 0.2, method="nearest")
    assert float(picked["r"]) == r[k]
    assert np.array_equal(picked.values, a.file.fields["velocity_theta"].mean[k])
    both = __import__("xarray").concat([a.fields, b.fields], dim="run")
    assert both.sizes["run"] == 2 and both.velocity_theta.dims[0] == "run"
    assert np.array_equal(both.velocity_theta.isel(run=1).values,
                          b.file.fields["velocity_theta"].mean)
    assert not np.array_equal(both.velocity_theta.isel(run=0).values,
                              both.velocity_theta.isel(run=1).values)   # different seeds


def test_settings_take_python_values_and_reject_bad_keys(repo, tmp_path):
    run_file = os.path.join(repo, "runs", "couette.toml")
    result = mcspot.run(run_file, {**TINY, "output.figure": False, "couette.start": "uniform",
                                   "spot.step": np.float64(2.5)},
                        output=tmp_path / "s.h5", couette__steps=10)
    assert result.config.output.figure is False
    assert result.config.couette.start == "uniform"
    assert result.config.spot.step == 2.5 and result.config.couette.steps == 10
    assert not (tmp_path / "s.png").exists()           # run draws no figure
    with pytest.raises(ConfigError, match="nosuch"):
        mcspot.run(run_file, {**TINY, "couette.nosuch": 1}, output=tmp_path / "t.h5")
    with pytest.raises(ConfigError, match="steps"):
        mcspot.run(run_file, {**TINY, "couette.steps": "many"}, output=tmp_path / "t.h5")
    with pytest.raises(ConfigError, match="'steps'"):
        mcspot.run(run_file, {"steps": 3}, output=tmp_path / "t.h5")
    assert not (tmp_path / "t.h5").exists()
    with pytest.raises(ResultFileError, match="exists"):
        mcspot.run(run_file, TINY, output=tmp_path / "s.h5")


def test_load_of_a_bad_file_is_a_result_file_error(tmp_path):
    bad = tmp_path / "bad.h5"
    bad.write_bytes(b"not hdf5")
    with pytest.raises(ResultFileError, match="not an HDF5 file"):
        mcspot.load(bad)
    with pytest.raises(ResultFileError, match="no such file"):
        mcspot.load(tmp_path / "missing.h5")


def test_compare_and_plot(couette, tmp_path):
    result, _ = couette
    comparison = result.compare()
    assert [f.name for f in comparison.fields] == list(result.file.fields)
    assert comparison.significance == result.config.compare.significance
    assert result.compare(significance=0.5).significance == 0.5
    assert comparison.analysis["decay_length"] == result.analysis["decay_length"]
    written = result.plot(tmp_path / "x.png")
    assert written and all(os.path.isfile(p) for p in written)
    assert os.fspath(tmp_path / "x.png") in map(os.fspath, written)
    with open(written[0], "rb") as fh:
        assert fh.read(8) == b"\x89PNG\r\n\x1a\n"


def test_the_readme_shows_the_script_verbatim(repo):
    with open(os.path.join(repo, SCRIPT)) as fh:
        script = fh.read()
    with open(os.path.join(repo, "README.md")) as fh:
        readme = fh.read()
    section = readme.split("## Scripting\n", 1)[1].split("\n## ", 1)[0]
    # the code blocks of the section: runs of lines indented by four spaces
    blocks = re.findall(r"(?:^(?:    .*)?\n)+", section, flags=re.M)
    shown = [b for b in blocks if "open_sweep(folder)" in b]
    assert len(shown) == 1
    shown = "".join(line[4:] if line.strip() else line for line in shown[0].splitlines(True))
    assert shown.strip() == script.strip()
    assert len(script.strip().splitlines()) <= 20


@pytest.mark.slow
def test_the_scripting_example_over_a_sweep_folder(run_cli, repo, tmp_path):
    folder, png = tmp_path / "couette-L", tmp_path / "decay.png"
    made = run_cli("run", os.path.join(repo, "runs", "couette.toml"), "-o", str(folder),
                   "--sweep", "spot.step=2.5,3", *TINY_ARGS, "--no-figure", "-q", cwd=tmp_path)
    assert made.returncode == 0, made.stderr
    points = mcspot.open_sweep(folder)
    assert [values for values, _ in points] == [{"spot.step": 2.5}, {"spot.step": 3.0}]
    assert [p.config.spot.step for _, p in points] == [2.5, 3.0]

    out = subprocess.run([sys.executable, os.path.join(repo, SCRIPT), str(folder), str(png)],
                         capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert png.is_file() and png.read_bytes()[:4] == b"\x89PNG"
    lines = out.stdout.strip().splitlines()
    assert lines[0].split() == ["step", "decay_length", "sem", "continuum"]
    rows = [line.split() for line in lines[1:]]
    assert len(rows) == 2
    for (step, length, sem, continuum), name in zip(rows, ("point-000.h5", "point-001.h5")):
        a = mcspot.load(folder / name).analysis
        assert float(step) == a["step"]
        assert np.isfinite(a["decay_length"])
        assert length == f"{a['decay_length']:.4f}"
        assert sem == f"{a['decay_length_sem']:.4f}"
        assert continuum == f"{a['continuum_decay_length']:.4f}"
    assert rows[0][1] != rows[1][1]


@pytest.mark.slow
def test_open_sweep_leaves_out_points_not_complete(run_cli, repo, tmp_path):
    import json
    folder = tmp_path / "sweep"
    made = run_cli("run", os.path.join(repo, "runs", "couette.toml"), "-o", str(folder),
                   "--sweep", "spot.step=2.5,3", *TINY_ARGS, "--no-figure", "-q", cwd=tmp_path)
    assert made.returncode == 0, made.stderr
    index_path = folder / "index.json"
    index = json.loads(index_path.read_text())
    index["points"][0]["status"] = "incomplete"
    index_path.write_text(json.dumps(index))
    os.remove(folder / "point-001.h5")
    assert mcspot.open_sweep(folder) == []
    kept = mcspot.open_sweep(folder, include_incomplete=True)
    assert [values for values, _ in kept] == [{"spot.step": 2.5}]
    with pytest.raises(ResultFileError, match="index.json"):
        mcspot.open_sweep(tmp_path)


@pytest.mark.slow
def test_import_mcspot_does_not_import_xarray(repo):
    code = "import sys, mcspot; print('xarray' in sys.modules, callable(mcspot.run))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=repo, timeout=120)
    assert out.stdout.split() == ["False", "True"], out.stderr
