"""Determinism: the same seed gives the same bits for one and two workers (silo fields, and
the tracer trajectories and H5MD layout of the silo, Couette and linear cells)."""
import h5py
import numpy as np

from mcspot import config
from mcspot.analysis.compare import compare
from mcspot.engine.realization import realization_seed
from mcspot.geometries import make_geometry
from mcspot.io.results import read_result
from helpers import SILO_TRACERS as SILO
from helpers import couette_tracer_cfg, linear_tracer_cfg, pooled_ensemble, pooled_run


def test_same_seed_same_bits_for_one_and_two_workers(small_cfg):
    one = pooled_ensemble(small_cfg, workers=1)
    two = pooled_ensemble(small_cfg, workers=2)
    for name in one.stats:
        assert np.array_equal(one.stats[name].mean, two.stats[name].mean)
        assert np.array_equal(one.stats[name].m2, two.stats[name].m2)
    assert np.array_equal(one.visits, two.visits) and one.steps == two.steps
    other = pooled_ensemble(small_cfg.replace(run={"seed": 12}), workers=1)
    assert not np.array_equal(other.stats["spot_density"].mean, one.stats["spot_density"].mean)


def test_same_trajectories_for_one_and_two_workers(tmp_path, same_ensemble):
    cfg = config.load(assignments=SILO + ["tracers.count=500", "run.spots=1000",
                                          "run.realizations=4", "tracers.sample_interval=20"])
    pooled_run(cfg, tmp_path / "one.h5", workers=1)
    pooled_run(cfg, tmp_path / "two.h5", workers=2)
    a, b = read_result(tmp_path / "one.h5"), read_result(tmp_path / "two.h5")
    same_ensemble(a, b)
    assert np.array_equal(a.tracers["samples"], b.tracers["samples"], equal_nan=True)
    assert np.array_equal(a.tracers["exit_step"], b.tracers["exit_step"])


def test_couette_tracers_same_for_one_and_two_workers(tmp_path, same_ensemble):
    cfg = couette_tracer_cfg("tracers.count=500", "run.spots=20", "run.realizations=4",
               "tracers.sample_interval=5", "tracers.initial=lattice")
    pooled_run(cfg, tmp_path / "one.h5", workers=1)
    pooled_run(cfg, tmp_path / "two.h5", workers=2)
    a, b = read_result(tmp_path / "one.h5"), read_result(tmp_path / "two.h5")
    same_ensemble(a, b)
    assert np.array_equal(a.tracers["samples"], b.tracers["samples"], equal_nan=True)
    with h5py.File(tmp_path / "one.h5") as f:
        pos = f["particles/tracers/position"]
        assert pos["value"].shape == (20 // 5 + 1, 500, 2)
        assert list(pos["step"][:3]) == [0, 5, 10]
        assert list(f["particles/tracers/box/edges"]) == [120.0, 120.0]
        assert "observables/tracer_dispersion" not in f
        for name in ("tracer_velocity_r", "tracer_velocity_theta"):
            assert set(f[f"fields/{name}"]) >= {"mean", "sem", "count"}
    assert {"tracer_velocity_r", "tracer_velocity_theta"} <= {c.name for c in compare(a).fields}


def test_linear_tracers_same_for_one_and_two_workers(tmp_path, same_ensemble):
    """Same seed, same trajectories and fields, bitwise, for 1 and 2 workers; the H5MD
    layout has three components and a periodic y."""
    cfg = linear_tracer_cfg("tracers.count=400", "run.spots=20", "run.realizations=4", "linear.steps=20",
               "tracers.sample_interval=5", "tracers.initial=lattice")
    pooled_run(cfg, tmp_path / "one.h5", workers=1)
    pooled_run(cfg, tmp_path / "two.h5", workers=2)
    a, b = read_result(tmp_path / "one.h5"), read_result(tmp_path / "two.h5")
    same_ensemble(a, b)
    assert np.array_equal(a.tracers["samples"], b.tracers["samples"])
    again = make_geometry(cfg).walk(np.random.default_rng(realization_seed(5, 0)), 20)
    assert np.array_equal(again.tracers.samples, a.tracers["samples"])
    with h5py.File(tmp_path / "one.h5") as f:
        pos = f["particles/tracers/position"]
        assert pos["value"].shape == (20 // 5 + 1, 400, 3)
        box = f["particles/tracers/box"]
        assert list(box["edges"]) == [30.0, 10.0, 24.0] and box.attrs["dimension"] == 3
        assert [v.decode() for v in box.attrs["boundary"]] == ["none", "periodic", "none"]
        for c in "xyz":
            assert set(f[f"fields/tracer_velocity_{c}"]) >= {"mean", "sem", "count"}
