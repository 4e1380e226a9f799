"""Couette (annulus) walk throughput on one core, both rules, with the stress-field lookup:
numba kernel, plain-NumPy reference, RNG bound; all in this one process, interleaved.

    python benchmarks/bench_couette.py [--spots N] [--repeats K] [--json]

Rates are walk parts (sub-steps) per second, on runs/couette.toml (16 sub-steps).
"""
import argparse
import json
import os
import time

import numpy as np

from mcspot import config
from mcspot.couette import Couette
from mcspot.kernels.bench import draw_like_annulus_walk
from mcspot.reference import walk_annulus as numpy_walk

RUN_FILE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "runs", "couette.toml")


def measure(spots: int, repeats: int) -> dict:
    out = {}
    for rule in ("seed", "slipline"):
        g = Couette.from_config(config.load(RUN_FILE, [f"walk.rule={rule}", "couette.burn_in=0",
                                                       "couette.steps=50"]))
        g.walk(np.random.default_rng(0), 2)
        draw_like_annulus_walk(np.random.default_rng(0), 10, True)
        table, r0, dr = g.step_table
        parts = spots * g.steps * g.substeps
        best = {"numba": np.inf, "numpy": np.inf, "rng_bound": np.inf}
        for k in range(repeats):
            t = time.perf_counter()
            g.walk(np.random.default_rng(k), spots)
            best["numba"] = min(best["numba"], time.perf_counter() - t)
            x, y = g.initial_positions(np.random.default_rng(k), spots)
            t = time.perf_counter()
            numpy_walk(np.random.default_rng(k), rule, x, y, 0, g.steps, g.substeps, g.step,
                       g.backward, g.inner_radius, g.outer_radius, table, r0, dr, g.grid)
            best["numpy"] = min(best["numpy"], time.perf_counter() - t)
            t = time.perf_counter()
            draw_like_annulus_walk(np.random.default_rng(k), parts, rule == "seed")
            best["rng_bound"] = min(best["rng_bound"], time.perf_counter() - t)
        rates = {name: parts / seconds for name, seconds in best.items()}
        out[rule] = {"parts_per_second": rates,
                     "numba_over_numpy": rates["numba"] / rates["numpy"],
                     "rng_bound_over_numba": rates["rng_bound"] / rates["numba"]}
    out["slipline_over_seed"] = (out["slipline"]["parts_per_second"]["numba"]
                                 / out["seed"]["parts_per_second"]["numba"])
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--spots", type=int, default=2000)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--json", action="store_true")
    args = p.parse_args()
    r = measure(args.spots, args.repeats)
    if args.json:
        print(json.dumps(r, indent=2))
        return
    print(f"Couette walk, one core, {args.spots} spots x 50 steps x 16 parts, best of {args.repeats}")
    for rule in ("seed", "slipline"):
        rates = r[rule]["parts_per_second"]
        print(f"  {rule:<9} numba {rates['numba'] / 1e6:7.2f}  NumPy {rates['numpy'] / 1e6:6.2f}  "
              f"RNG bound {rates['rng_bound'] / 1e6:7.2f}  M parts/s;  numba / NumPy "
              f"{r[rule]['numba_over_numpy']:.1f}x, RNG bound / numba "
              f"{r[rule]['rng_bound_over_numba']:.2f}x")
    print(f"  slip-line / seed rule (numba): {r['slipline_over_seed']:.2f}")


if __name__ == "__main__":
    main()
