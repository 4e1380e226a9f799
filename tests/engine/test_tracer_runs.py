"""Tracer trajectories through the engine: the H5MD layout and a resumed run to the same
bits, and merge keeps the first file's trajectories."""
import h5py
import numpy as np

from mcspot import config
from mcspot.engine.merge import merge_files
from mcspot.io.results import read_result
from helpers import SILO_TRACERS as SILO
from helpers import pooled_run


def test_h5md_layout_and_resume(tmp_path, same_ensemble):
    cfg = config.load(assignments=SILO + ["tracers.count=500", "run.spots=1000",
                                          "run.realizations=4", "tracers.sample_interval=20"])
    pooled_run(cfg, tmp_path / "full.h5")
    with h5py.File(tmp_path / "full.h5") as f:
        assert list(f["h5md"].attrs["version"]) == [1, 1]
        assert f["h5md/creator"].attrs["name"] == "mcspot"
        pos = f["particles/tracers/position"]
        assert pos["value"].shape == (1000 // 20 + 1, 500, 2)
        assert list(pos["step"][:3]) == [0, 20, 40]
        assert pos["time"].shape == pos["step"].shape
        assert list(f["particles/tracers/id"][:3]) == [0, 1, 2]
        assert "b_p" in f["observables/tracer_dispersion"].attrs
        for name in ("tracer_velocity_x", "tracer_velocity_z"):
            assert set(f[f"fields/{name}"]) >= {"mean", "sem", "count"}
    half = cfg.replace(run={"realizations": 2})
    pooled_run(half, tmp_path / "part.h5")
    pooled_run(cfg, tmp_path / "part.h5", resume=True)
    a, b = read_result(tmp_path / "full.h5"), read_result(tmp_path / "part.h5")
    same_ensemble(a, b)
    assert np.array_equal(a.tracers["samples"], b.tracers["samples"], equal_nan=True)
    assert len(a.run["b_p_by_realization"]) == 4
    assert np.array_equal(a.run["b_p_by_realization"], b.run["b_p_by_realization"])


def test_merge_keeps_the_first_files_trajectories(tmp_path):
    cfg = config.load(assignments=SILO + ["tracers.count=300", "run.spots=600",
                                          "run.realizations=2", "tracers.sample_interval=60"])
    pooled_run(cfg, tmp_path / "a.h5")
    pooled_run(cfg.replace(run={"seed": 6}), tmp_path / "b.h5")
    merge_files([tmp_path / "a.h5", tmp_path / "b.h5"], tmp_path / "ab.h5")
    a, ab = read_result(tmp_path / "a.h5"), read_result(tmp_path / "ab.h5")
    assert int(ab.attrs["realizations"]) == 4 and ab.run["tracers"] == 4 * 300
    assert len(ab.run["b_p_by_realization"]) == 4
    assert np.array_equal(a.tracers["samples"], ab.tracers["samples"], equal_nan=True)
