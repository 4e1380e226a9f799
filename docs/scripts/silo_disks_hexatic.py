"""The hexatic order of disks under the spots, polydisperse (±20 %) against monodisperse
(docs/physics.md §10.8; the test is tests/statistical/test_silo_disks.py): 500 disks in a
16 × 40 d silo with a 4 d slot, A_s = 0.1 d², deposited, then drained by ``--spots`` spots,
seeds 0 ... ``--seeds`` − 1; ⟨|ψ₆|⟩ of each deposit and of each drained packing.

    python docs/scripts/silo_disks_hexatic.py --mobile shell_first --spots 1200
"""
import argparse
import sys

import numpy as np

from mcspot import config
from mcspot.geometries import make_geometry
from mcspot.physics import packing


def hexatic(diameter_min, diameter_max, mobile, spots, seeds):
    cfg = config.load(assignments=[
        "geometry.kind=silo_disks", "geometry.width=16", "geometry.height=40",
        "geometry.orifice_width=4", "grains.count=500", "spot.free_volume=0.1",
        f"relaxation.mobile={mobile}", f"grains.diameter_min={diameter_min}",
        f"grains.diameter_max={diameter_max}"])
    g = make_geometry(cfg)
    rows = []
    for seed in range(seeds):
        rng = np.random.default_rng(seed)
        positions, diameters = g.initial_packing(rng)
        box = g.box
        before = packing.hexatic_order(positions, (box[0] + 2, box[1] - 2, 4.0,
                                                   positions[:, 2].max() - 2))
        sums = g.walk_packing(rng, spots, positions.copy(), diameters)
        rows.append((before, g.realization_scalars(sums)["hexatic_order"],
                     sums.grains_discharged / 500))
    return np.array(rows)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--mobile", default="shell_first", choices=("all", "shell", "shell_first"))
    p.add_argument("--spots", type=int, default=1200)
    p.add_argument("--seeds", type=int, default=6)
    args = p.parse_args()
    print(f"# python docs/scripts/silo_disks_hexatic.py {' '.join(sys.argv[1:])}")
    for name, (lo, hi) in (("polydisperse 0.8-1.2 d", (0.8, 1.2)), ("monodisperse", (1.0, 1.0))):
        r = hexatic(lo, hi, args.mobile, args.spots, args.seeds)
        print(f"{name}: deposits {r[:, 0].min():.3f}-{r[:, 0].max():.3f}, drained "
              f"{r[:, 1].min():.3f}-{r[:, 1].max():.3f} (drained fraction "
              f"{r[:, 2].min():.3f}-{r[:, 2].max():.3f})")


if __name__ == "__main__":
    main()
