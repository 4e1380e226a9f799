"""``mcspot bench``: throughput measured side by side in one process.

- Spot-steps (walk parts, where a step is taken in parts) per second of each walk that the
  registered geometries list (``bench_walks()``): the silo's seed rule, the Couette cell's
  seed and slip-line rules with their stress-field lookup, the 3D walks of the linear and
  cylindrical split-bottom cells; each beside its plain-NumPy reference and a loop that
  only draws the same random numbers (``mcspot.kernels.bench``), as ratios.
- Tracer updates per second of each geometry's walk with tracers that has a tracer bench
  (the silo: sorted cells), beside its plain-NumPy tracer walk (the silo's
  ``physics.reference.walk_box_tracers``: the same walk one spot at a time, every tracer's
  distance computed at every step), and the time the tracers add to the plain walk.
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

from . import config, registry
from .engine.ensemble import run_ensemble, warm_up
from .engine.executors import make_executor
from .geometries import make_geometry


def _load() -> float:
    return os.getloadavg()[0]


def _work(counters) -> int:
    """Work units of a walk: spot steps, or walk parts where steps are taken in parts."""
    return counters.get("walk_parts", counters["spot_steps"])


def bench_tracers() -> list[tuple[str, object]]:
    """The tracer benches of the registered geometries that have one: (kind, BenchTracers)."""
    out = []
    for kind in registry.kinds():
        cfg = config.load(assignments=[f"geometry.kind={kind}"])
        bench = make_geometry(cfg).bench_tracers()
        if bench is not None:
            out.append((kind, bench))
    return out


def bench_walks() -> list[tuple[str, object]]:
    """Every walk of every registered geometry: (kind, ``BenchWalk``)."""
    out = []
    for kind in registry.kinds():
        cfg = config.load(assignments=[f"geometry.kind={kind}"])
        out += [(kind, walk) for walk in make_geometry(cfg).bench_walks()]
    return out


def measure_walk(kind: str, walk, spots: int, repeats: int) -> dict:
    """One walk rule in one geometry (``walk``, a ``BenchWalk``): numba kernel, NumPy
    reference, RNG-only bound."""
    rule = walk.rule
    cfg = config.load(assignments=[f"geometry.kind={kind}", f"walk.rule={rule}",
                                   *walk.settings])
    spots = max(1, int(spots * walk.share))
    geometry = make_geometry(cfg)
    reference = walk.reference
    geometry.walk(np.random.default_rng(0), 10)                   # compile
    walk.rng_bound(np.random.default_rng(0), 10, 10)
    best = {"numba": np.inf, "rng_bound": np.inf, **({"numpy": np.inf} if reference else {})}
    steps = {}
    for k in range(repeats):
        t = time.perf_counter()
        steps["numba"] = steps["rng_bound"] = _work(
            geometry.walk(np.random.default_rng(k), spots).counters())
        best["numba"] = min(best["numba"], time.perf_counter() - t)
        if reference is not None:
            t = time.perf_counter()
            steps["numpy"] = reference(geometry, np.random.default_rng(k), spots)
            best["numpy"] = min(best["numpy"], time.perf_counter() - t)
        t = time.perf_counter()
        walk.rng_bound(np.random.default_rng(k), spots, steps["numba"])
        best["rng_bound"] = min(best["rng_bound"], time.perf_counter() - t)
    rates = {name: steps[name] / best[name] for name in best}
    return {"geometry": kind, "rule": rule, "variant": walk.variant, "spots": spots,
            "unit": "walk parts" if "walk_parts" in geometry.walk(
                np.random.default_rng(0), 1).counters() else "spot-steps",
            "spot_steps_per_second": rates,
            "numba_over_numpy": rates["numba"] / rates["numpy"] if reference else None,
            "rng_bound_over_numba": rates["rng_bound"] / rates["numba"]}


def measure_tracers(kind: str, bench, spots: int, repeats: int) -> dict:
    """Tracer updates per second of a geometry's walk with tracers (``bench``, a
    ``BenchTracers``): the numba walk, its NumPy reference, and the same numba walk without
    tracers (the walk's own share of the time)."""
    cfg = config.load(assignments=[f"geometry.kind={kind}", *bench.settings])
    with_tracers = make_geometry(cfg)
    plain = make_geometry(cfg.replace(tracers={"packing_fraction": 0.0, "count": 0}))
    ref_spots = max(1, spots // 100)
    with_tracers.walk(np.random.default_rng(0), 2)                  # compile
    plain.walk(np.random.default_rng(0), 2)
    best = {"numba": np.inf, "numpy": np.inf, "walk_only": np.inf}
    updates = {}
    for k in range(repeats):
        t = time.perf_counter()
        sums = with_tracers.walk(np.random.default_rng(k), spots)
        best["numba"] = min(best["numba"], time.perf_counter() - t)
        updates["numba"] = sums.tracers.updates
        t = time.perf_counter()
        plain.walk(np.random.default_rng(k), spots)
        best["walk_only"] = min(best["walk_only"], time.perf_counter() - t)
        t = time.perf_counter()
        updates["numpy"] = bench.reference(with_tracers, np.random.default_rng(k), ref_spots)
        best["numpy"] = min(best["numpy"], time.perf_counter() - t)
    numba = updates["numba"] / best["numba"]
    numpy = updates["numpy"] / best["numpy"]
    tracer_part = best["numba"] - best["walk_only"]
    return {"geometry": kind, "tracers": with_tracers.tracers.count, "spots": spots,
            "numpy_spots": ref_spots,
            "updates_per_second": {"numba": numba, "numpy": numpy,
                                   "numba_tracer_part": (updates["numba"] / tracer_part
                                                         if tracer_part > 0 else None)},
            "numba_over_numpy": numba / numpy,
            "tracer_share_of_time": tracer_part / best["numba"],
            "target_per_core": 50e6}


def measure_scaling(spots: int, realizations: int, repeats: int, kinds=("processes",)) -> dict:
    """Realizations per second of the default silo with 1 and 2 workers of each executor
    kind, measured alternately; executors are started (and warmed) before timing."""
    cfg = config.load(assignments=[f"run.spots={spots}", f"run.realizations={realizations}"])
    warm_up(cfg)
    executors = {(kind, n): make_executor(kind, n) for kind in kinds for n in (1, 2)}
    best = dict.fromkeys(executors, np.inf)
    try:
        for executor in executors.values():
            run_ensemble(cfg.replace(run={"realizations": 2}), executor)
        for _ in range(repeats):
            for key, executor in executors.items():
                t = time.perf_counter()
                run_ensemble(cfg, executor)
                best[key] = min(best[key], time.perf_counter() - t)
    finally:
        for executor in executors.values():
            executor.close()
    out = {"spots": spots, "realizations": realizations}
    for kind in kinds:
        one, two = realizations / best[(kind, 1)], realizations / best[(kind, 2)]
        out[kind] = {"realizations_per_second": {"1": one, "2": two}, "speedup": two / one}
    return out


def measure_continuum() -> list[dict]:
    """Wall time of the NGF continuum solves: the split-bottom cell on its default grid
    (``physics.fluidity.solve_split_bottom``: 1 d cells graded to 0.25 d at the split,
    H = 0.3 R_s, Ω = 5e-5), once (a solve takes seconds; its Newton iterations are the
    repeats)."""
    from .physics.fluidity import SplitBottomCell, solve_split_bottom
    t = time.perf_counter()
    sol = solve_split_bottom(SplitBottomCell())
    return [{"solver": "NGF split-bottom, default grid", "cells": int(sol.omega.size),
             "iterations": sol.iterations, "seconds": time.perf_counter() - t}]


def measure(spots: int = 400_000, repeats: int = 3, realizations: int = 8,
            dask: bool = False) -> dict:
    load_before = _load()
    walks = [measure_walk(kind, walk, spots, repeats) for kind, walk in bench_walks()]
    scaling = measure_scaling(spots, realizations, repeats,
                              ("processes", "dask") if dask else ("processes",))
    return {"machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
            "cores": os.cpu_count(), "load_average_1min": [load_before, _load()],
            "repeats": repeats, "walks": walks,
            "tracers": [measure_tracers(kind, bench, max(1, spots // 100), repeats)
                        for kind, bench in bench_tracers()],
            "scaling": scaling, "continuum": measure_continuum()}


def format_bench(r: dict) -> str:
    lines = [f"mcspot bench on {r['machine']}, {r['cores']} cores; load average (1 min) "
             f"{r['load_average_1min'][0]:.2f} before, {r['load_average_1min'][1]:.2f} after; "
             f"best of {r['repeats']}"]
    for w in r["walks"]:
        rates = w["spot_steps_per_second"]
        variant = f" ({w['variant']})" if w.get("variant") else ""
        lines += [f"walk: {w['geometry']}{variant}, {w['rule']} rule, one core, {w['spots']} "
                  f"spots",
                  f"  {'implementation':<34}{'M ' + w['unit'] + '/s':>15}  ratio",
                  f"  {'numba kernel':<34}{rates['numba'] / 1e6:>15.1f}  1",
                  f"  {'plain-NumPy reference':<34}{rates['numpy'] / 1e6:>15.1f}  "
                  f"kernel is {w['numba_over_numpy']:.1f}x faster" if "numpy" in rates else
                  f"  {'plain-NumPy reference':<34}{'none':>15}",
                  f"  {'RNG-only loop (same draws)':<34}{rates['rng_bound'] / 1e6:>15.1f}  "
                  f"kernel takes {w['rng_bound_over_numba']:.2f}x its time"]
    for t in r["tracers"]:
        rates = t["updates_per_second"]
        part = rates["numba_tracer_part"]
        lines += [f"tracers: {t['geometry']}, {t['tracers']} tracers, one core, {t['spots']} "
                  f"spots ({t['numpy_spots']} for NumPy)",
                  f"  {'implementation':<34}{'M updates/s':>15}  ratio",
                  f"  {'numba walk with sorted cells':<34}{rates['numba'] / 1e6:>15.2f}  1",
                  f"  {'plain-NumPy reference':<34}{rates['numpy'] / 1e6:>15.2f}  "
                  f"kernel is {t['numba_over_numpy']:.0f}x faster",
                  f"  tracer updates take {100 * t['tracer_share_of_time']:.0f} % of the walk's "
                  f"time" + (f"; counting that share only, {part / 1e6:.1f} M updates/s"
                             if part else "") + f" (target {t['target_per_core'] / 1e6:.0f} M)"]
    for c in r.get("continuum", []):
        lines.append(f"continuum: {c['solver']}, {c['cells']} cells, {c['iterations']} Newton "
                     f"iterations: {c['seconds']:.1f} s")
    s = r["scaling"]
    lines.append(f"scaling: default silo, {s['realizations']} realizations x {s['spots']} spots")
    for kind in ("processes", "dask"):
        if kind in s:
            rate = s[kind]["realizations_per_second"]
            lines.append(f"  {kind:<10} 1 worker {rate['1']:7.2f} realizations/s, 2 workers "
                         f"{rate['2']:7.2f} realizations/s: speed-up {s[kind]['speedup']:.2f}x "
                         f"(target >= 1.8)")
    return "\n".join(lines)
