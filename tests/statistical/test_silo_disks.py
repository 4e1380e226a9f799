"""Disks under the spots (geometries/silo_disks.py, docs/physics.md §10.8): with ±20 %
polydispersity the drained packing stays amorphous, while monodisperse disks, from
deposits just as amorphous, crystallise (the power check: the hexatic order tells them
apart). Each arm: 4 silos of 500 disks, a quarter drained, relaxed as Rycroft et al. do
([relaxation] mobile = "all": every grain near the spot, the moved ball too, which anneals
the packing most). Under the default "shell_first" the contrast is smaller: 1 200 spots
drain a quarter there and leave poly 0.52-0.57 against mono 0.58-0.67 over 6 seeds
(deposits 0.47-0.56), apart, but by 0.01 (docs/scripts/silo_disks_hexatic.py,
benchmarks/results/silo_disks_hexatic_*.txt)."""
import numpy as np
import pytest

from mcspot import config
from mcspot.geometries import make_geometry
from mcspot.physics import packing

pytestmark = pytest.mark.slow


def hexatic(diameter_min, diameter_max, seeds=range(4)):
    """(deposit's, drained packing's) hexatic order per seed."""
    cfg = config.load(assignments=[
        "geometry.kind=silo_disks", "geometry.width=16", "geometry.height=40",
        "geometry.orifice_width=4", "grains.count=500", "spot.free_volume=0.1",
        "relaxation.mobile=all",
        f"grains.diameter_min={diameter_min}", f"grains.diameter_max={diameter_max}"])
    g = make_geometry(cfg)
    out = []
    for seed in seeds:
        rng = np.random.default_rng(seed)
        positions, diameters = g.initial_packing(rng)
        box = g.box
        before = packing.hexatic_order(positions, (box[0] + 2, box[1] - 2, 4.0,
                                                   positions[:, 2].max() - 2))
        sums = g.walk_packing(rng, 1500, positions.copy(), diameters)
        assert 0.2 < sums.grains_discharged / 500 < 0.3
        out.append((before, g.realization_scalars(sums)["hexatic_order"]))
    return np.array(out)


def test_polydisperse_disks_stay_amorphous_where_monodisperse_ones_crystallise():
    poly, mono = hexatic(0.8, 1.2), hexatic(1.0, 1.0)
    # both deposits amorphous (measured 0.47-0.56)
    assert poly[:, 0].max() < 0.6 and mono[:, 0].max() < 0.6, (poly, mono)
    # drained: poly 0.58-0.60, mono 0.72-0.83 measured over 6 seeds
    assert poly[:, 1].max() < 0.65 < mono[:, 1].min(), (poly, mono)
