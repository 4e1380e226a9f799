"""Adaptive stopping (--target-sem) and parameter sweeps (--sweep, lists in run files)."""
import json

import numpy as np
import pytest

from mcspot.engine.adaptive import MIN_REALIZATIONS, Target
from mcspot.engine.ensemble import run_ensemble
from mcspot.geometries import make_geometry
from mcspot.io.results import read_result
from helpers import pooled_ensemble, pooled_run


def test_adaptive_run_stops_at_the_first_realization_below_target(small_cfg, tmp_path,
                                                                  same_ensemble):
    cfg = small_cfg.replace(run={"realizations": 60, "target_field": "velocity_z",
                                 "target_rel_sem": 0.02})
    pooled_run(cfg, tmp_path / "adaptive.h5")
    saved = read_result(tmp_path / "adaptive.h5")
    n = int(saved.attrs["realizations"])
    assert MIN_REALIZATIONS <= n < 60 and saved.run["target_reached"]
    target = Target(cfg, make_geometry(cfg))
    fixed = small_cfg.replace(run={"realizations": n})
    assert target(pooled_ensemble(fixed, workers=1))
    before = pooled_ensemble(small_cfg.replace(run={"realizations": n - 1}), workers=1)
    assert n == MIN_REALIZATIONS or not target(before)
    pooled_run(fixed, tmp_path / "fixed.h5")
    same_ensemble(saved, read_result(tmp_path / "fixed.h5"))
    precision = float(saved.run["median_relative_sem"])
    assert precision < 0.02
    assert np.isclose(float(saved.run["figure_of_merit"]),
                      1 / (precision ** 2 * float(saved.run["wall_seconds"])), rtol=1e-12)


@pytest.mark.slow
def test_target_on_the_command_line(run_cli, small_args, tmp_path):
    base = [*small_args, "-q", "--workers", "2", "--realizations", "12"]
    proc = run_cli("run", *base, "--target-sem", "velocity_z=0.001", "-o", "cap.h5",
                   cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "NOT reached: the cap of 12 realizations came first" in proc.stdout
    assert "figure of merit 1/(rel_err^2 t) =" in proc.stdout
    assert read_result(tmp_path / "cap.h5").attrs["realizations"] == 12
    for bad, message in (("speed=0.1", "[run] target_field = 'speed': must be a field of the "
                                       "silo geometry: spot_density, velocity_x, velocity_z"),
                         ("velocity_z", "must look like FIELD=REL"),
                         ("velocity_z=2", "[run] target_rel_sem = 2.0: must be a relative")):
        proc = run_cli("run", *base, "--target-sem", bad, "-o", "bad.h5", cwd=tmp_path)
        assert proc.returncode == 2 and message in proc.stderr, proc.stderr
        assert "Traceback" not in proc.stderr and not (tmp_path / "bad.h5").exists()


@pytest.mark.slow
def test_sweep_writes_one_file_per_point_with_an_index(run_cli, small_args, tmp_path,
                                                       same_ensemble):
    sweep = tmp_path / "steps.toml"
    sweep.write_text("[geometry]\norifice_center = [0.0, 3.0]\n")
    proc = run_cli("run", str(sweep), *small_args, "-q", "--workers", "2", "--realizations",
                   "3", "--sweep", "flow.discharge=1,2", "-o", "out", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "sweep of 4 points over geometry.orifice_center, flow.discharge into out" in proc.stdout
    index = json.loads((tmp_path / "out" / "index.json").read_text())
    assert [p["values"] for p in index["points"]] == [
        {"geometry.orifice_center": c, "flow.discharge": q} for c in (0.0, 3.0) for q in (1, 2)]
    assert {p["status"] for p in index["points"]} == {"complete"}
    for point in index["points"]:
        saved = read_result(tmp_path / "out" / point["file"])
        assert saved.config.geometry.orifice_center == point["values"]["geometry.orifice_center"]
        assert saved.config.flow.discharge == point["values"]["flow.discharge"]
    # a point is the run of its configuration alone
    alone = run_cli("run", *small_args, "-q", "--workers", "1", "--realizations", "3", "--set",
                    "geometry.orifice_center=3", "--set", "flow.discharge=2", "-o", "alone.h5", cwd=tmp_path)
    assert alone.returncode == 0
    same_ensemble(read_result(tmp_path / "out" / "point-003.h5"),
                  read_result(tmp_path / "alone.h5"))
    again = run_cli("run", str(sweep), *small_args, "-q", "--realizations", "3", "-o", "out",
                    cwd=tmp_path)
    assert again.returncode == 2 and "holds a sweep already" in again.stderr
    more = run_cli("run", "--resume", "out", "--realizations", "5", "-q", "--no-figure",
                   cwd=tmp_path)
    assert more.returncode == 0, more.stderr
    index = json.loads((tmp_path / "out" / "index.json").read_text())
    assert [p["realizations"] for p in index["points"]] == [5] * 4
    assert read_result(tmp_path / "out" / "point-000.h5").run["spawn_keys"][:, 0].tolist() \
        == list(range(5))
    bad = run_cli("run", *small_args, "-q", "--sweep", "spot.step=2,-1", "-o", "neg",
                  cwd=tmp_path)
    assert bad.returncode == 2 and "sweep point spot.step=-1: [spot] step = -1: must be" in bad.stderr
