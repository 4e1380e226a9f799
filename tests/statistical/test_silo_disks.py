"""Disks under the spots (geometries/silo_disks.py, docs/physics.md §10.8): with ±20 %
polydispersity the drained packing stays amorphous, while monodisperse disks, from
deposits just as amorphous, crystallise (the power check: the hexatic order tells them
apart). Each arm: 4 silos of 500 disks, a quarter drained, relaxed as Rycroft et al. do
([relaxation] mobile = "all": every grain near the spot, the moved ball too, which anneals
the packing most). Under the default "shell_first" the contrast is smaller: 1 200 spots
drain a quarter there and leave poly 0.52-0.57 against mono 0.58-0.67 over 6 seeds
(deposits 0.47-0.56), apart, but by 0.01 (docs/scripts/silo_disks_hexatic.py,
benchmarks/results/silo_disks_hexatic_*.txt)."""
import importlib.util
import os

import numpy as np
import pytest

pytestmark = pytest.mark.slow

# the measurement of docs/physics.md §10.8, one function for the script and this test
_SCRIPT = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(
    __file__)))), "docs", "scripts", "silo_disks_hexatic.py")
_spec = importlib.util.spec_from_file_location("silo_disks_hexatic", _SCRIPT)
silo_disks_hexatic = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(silo_disks_hexatic)


def hexatic(diameter_min, diameter_max, seeds=4):
    """(deposit's, drained packing's) hexatic order per seed, each seed a quarter drained."""
    rows = silo_disks_hexatic.hexatic(diameter_min, diameter_max, "all", 1500, seeds)
    assert np.all((0.2 < rows[:, 2]) & (rows[:, 2] < 0.3)), rows
    return rows[:, :2]


def test_polydisperse_disks_stay_amorphous_where_monodisperse_ones_crystallise():
    poly, mono = hexatic(0.8, 1.2), hexatic(1.0, 1.0)
    # both deposits amorphous (measured 0.47-0.56)
    assert poly[:, 0].max() < 0.6 and mono[:, 0].max() < 0.6, (poly, mono)
    # drained: poly 0.58-0.60, mono 0.72-0.83 measured over 6 seeds
    assert poly[:, 1].max() < 0.65 < mono[:, 1].min(), (poly, mono)
