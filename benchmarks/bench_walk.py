"""Seed-rule walk throughput on one core: numba kernel, plain-NumPy reference, RNG bound.

    python benchmarks/bench_walk.py [--spots N] [--repeats K] [--json]

All three run in this one process, interleaved, on the default silo geometry; each figure
is the best of K repeats. Claims are the ratios, measured side by side:
kernel / NumPy (target >= 3) and RNG-only / kernel (target <= 2).
"""
import argparse
import json
import os
import platform
import time

import numpy as np

from mcspot import config
from mcspot.kernels.bench import draw_like_box_walk
from mcspot.reference import walk_box_seed_rule as numpy_walk
from mcspot.silo import Silo


def measure(spots: int, repeats: int) -> dict:
    silo = Silo.from_config(config.load())
    silo.walk(np.random.default_rng(0), 10)                    # compile
    draw_like_box_walk(np.random.default_rng(0), 10, 10)
    best = {"numba": np.inf, "numpy": np.inf, "rng_bound": np.inf}
    steps = {}
    for k in range(repeats):
        t = time.perf_counter()
        sums = silo.walk(np.random.default_rng(k), spots)
        best["numba"] = min(best["numba"], time.perf_counter() - t)
        steps["numba"] = sums.steps
        t = time.perf_counter()
        out = numpy_walk(np.random.default_rng(k), spots, silo.step, (0.0, 1.0), silo.x_left,
                         silo.x_right, 0.0, silo.height, silo.orifice_lo, silo.orifice_hi,
                         silo.grid, silo.max_steps)
        best["numpy"] = min(best["numpy"], time.perf_counter() - t)
        steps["numpy"] = out[5]
        t = time.perf_counter()
        draw_like_box_walk(np.random.default_rng(k), spots, sums.steps)
        best["rng_bound"] = min(best["rng_bound"], time.perf_counter() - t)
        steps["rng_bound"] = sums.steps
    rates = {name: steps[name] / best[name] for name in best}
    return {
        "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
        "cores": os.cpu_count(), "spots": spots, "repeats": repeats,
        "spot_steps_per_second": rates,
        "numba_over_numpy": rates["numba"] / rates["numpy"],
        "rng_bound_over_numba": rates["rng_bound"] / rates["numba"],
    }


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--spots", type=int, default=100_000)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--json", action="store_true")
    args = p.parse_args()
    r = measure(args.spots, args.repeats)
    if args.json:
        print(json.dumps(r, indent=2))
        return
    print(f"seed-rule silo walk, one core, {args.spots} spots, best of {args.repeats}")
    for name, rate in r["spot_steps_per_second"].items():
        print(f"  {name:<10} {rate / 1e6:8.2f} M spot-steps/s")
    print(f"  numba / NumPy reference : {r['numba_over_numpy']:.1f}x  (target >= 3)")
    print(f"  RNG bound / numba       : {r['rng_bound_over_numba']:.2f}x (target <= 2)")


if __name__ == "__main__":
    main()
