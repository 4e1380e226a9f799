"""``mcspot bench``: throughput measured side by side in one process.

- Spot-steps per second of each walk kernel, beside the plain-NumPy reference
  (``mcspot.reference``) and a loop that only draws the same random numbers
  (``mcspot.kernels.bench``), as ratios. This version has one walk rule (seed) in one
  geometry (silo), and no tracer kernel, so tracer updates are reported as not measured.
- Realizations per second with 1 and 2 workers of the process pool (and of dask with
  ``dask=True``), interleaved, and the speed-up.

Each figure is the best of ``repeats``; the ratios are what to quote, with the load average,
since the machines are shared.
"""
from __future__ import annotations

import os
import platform
import time

import numpy as np

from . import config
from .ensemble import run_ensemble, warm_up
from .executors import make_executor
from .kernels.bench import draw_like_box_walk
from .reference import walk_box_seed_rule as numpy_walk
from .silo import Silo


def _load() -> float:
    return os.getloadavg()[0]


def measure_walk(spots: int, repeats: int) -> dict:
    """The seed-rule silo walk: numba kernel, NumPy reference, RNG-only bound."""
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
    return {"geometry": "silo", "rule": "seed", "spots": spots,
            "spot_steps_per_second": rates,
            "numba_over_numpy": rates["numba"] / rates["numpy"],
            "rng_bound_over_numba": rates["rng_bound"] / rates["numba"]}


def measure_scaling(spots: int, realizations: int, repeats: int, kinds=("processes",)) -> dict:
    """Realizations per second of the default silo with 1 and 2 workers of each executor
    kind, measured alternately; executors are started (and warmed) before timing."""
    cfg = config.load(assignments=[f"run.spots={spots}", f"run.realizations={realizations}"])
    warm_up(cfg)
    executors = {(kind, n): make_executor(kind, n) for kind in kinds for n in (1, 2)}
    best = dict.fromkeys(executors, np.inf)
    try:
        for executor in executors.values():
            run_ensemble(cfg.replace(run={"realizations": 2}), executor=executor)
        for _ in range(repeats):
            for key, executor in executors.items():
                t = time.perf_counter()
                run_ensemble(cfg, executor=executor)
                best[key] = min(best[key], time.perf_counter() - t)
    finally:
        for executor in executors.values():
            executor.close()
    out = {"spots": spots, "realizations": realizations}
    for kind in kinds:
        one, two = realizations / best[(kind, 1)], realizations / best[(kind, 2)]
        out[kind] = {"realizations_per_second": {"1": one, "2": two}, "speedup": two / one}
    return out


def measure(spots: int = 100_000, repeats: int = 3, realizations: int = 8,
            dask: bool = False) -> dict:
    load_before = _load()
    walk = measure_walk(spots, repeats)
    scaling = measure_scaling(spots, realizations, repeats,
                              ("processes", "dask") if dask else ("processes",))
    return {"machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
            "cores": os.cpu_count(), "load_average_1min": [load_before, _load()],
            "repeats": repeats, "walks": [walk],
            "tracers": {"updates_per_second": None,
                        "note": "not measured: there is no tracer kernel in this version"},
            "scaling": scaling}


def format_bench(r: dict) -> str:
    lines = [f"mcspot bench on {r['machine']}, {r['cores']} cores; load average (1 min) "
             f"{r['load_average_1min'][0]:.2f} before, {r['load_average_1min'][1]:.2f} after; "
             f"best of {r['repeats']}"]
    for w in r["walks"]:
        rates = w["spot_steps_per_second"]
        lines += [f"walk: {w['geometry']}, {w['rule']} rule, one core, {w['spots']} spots",
                  f"  {'implementation':<34}{'M spot-steps/s':>15}  ratio",
                  f"  {'numba kernel':<34}{rates['numba'] / 1e6:>15.1f}  1",
                  f"  {'plain-NumPy reference':<34}{rates['numpy'] / 1e6:>15.1f}  "
                  f"kernel is {w['numba_over_numpy']:.1f}x faster",
                  f"  {'RNG-only loop (same draws)':<34}{rates['rng_bound'] / 1e6:>15.1f}  "
                  f"kernel takes {w['rng_bound_over_numba']:.2f}x its time"]
    lines.append(f"tracer updates/s: {r['tracers']['note']}")
    s = r["scaling"]
    lines.append(f"scaling: default silo, {s['realizations']} realizations x {s['spots']} spots")
    for kind in ("processes", "dask"):
        if kind in s:
            rate = s[kind]["realizations_per_second"]
            lines.append(f"  {kind:<10} 1 worker {rate['1']:7.2f} realizations/s, 2 workers "
                         f"{rate['2']:7.2f} realizations/s: speed-up {s[kind]['speedup']:.2f}x "
                         f"(target >= 1.8)")
    return "\n".join(lines)
