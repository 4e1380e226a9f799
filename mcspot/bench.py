"""``mcspot bench``: throughput measured side by side in one process.

- Spot-steps (walk parts, where a step is taken in parts) per second of each walk kernel
  listed in ``WALKS``: the silo's seed rule, the Couette cell's seed and slip-line rules
  with their stress-field lookup, and the linear split-bottom cell's 3D walk; each beside its plain-NumPy reference
  (``mcspot.reference``) and a loop that only draws the same random numbers
  (``mcspot.kernels.bench``), as ratios.
- Tracer updates per second of the silo walk with tracers (sorted cells), beside the
  plain-NumPy tracer walk (``mcspot.reference.walk_box_tracers``: the same walk one spot at
  a time, every tracer's distance computed at every step), and the time the tracers add to
  the plain walk.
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
from .geometry import make_geometry
from .kernels.bench import draw_like_annulus_walk, draw_like_box_walk
from .tracers import initial_positions
from .reference import walk_annulus as numpy_annulus_walk
from .reference import walk_closed_box as numpy_box_walk
from .reference import walk_box_seed_rule as numpy_walk
from .reference import walk_split_bottom as numpy_split_bottom_walk
from .reference import walk_box_tracers as numpy_tracer_walk


def _load() -> float:
    return os.getloadavg()[0]


# every walk rule in every geometry that bench measures: (settings for ``config.load``,
# spots as a fraction of the silo's, so that each walk takes a similar time)
COUETTE = ["geometry.kind=couette", "couette.burn_in=0", "couette.steps=50", "walk.substeps=16",
           "grid.spacing=0.5"]
WALKS = {("silo", "seed"): ([], 1.0),
         ("couette", "seed"): (COUETTE, 1 / 300),
         ("couette", "slipline"): (COUETTE + ["walk.rule=slipline"], 1 / 300),
         ("linear_split_bottom", "seed"): (["linear.burn_in=0", "linear.steps=50"], 1 / 300),
         ("split_bottom", "seed"): (["geometry.split_radius=60", "geometry.outer_radius=80",
                                     "geometry.height=24", "geometry.ring_boundary=split",
                                     "walk.substeps=16"], 1 / 100)}


def _silo_seed_numpy(geometry, rng, spots) -> int:
    out = numpy_walk(rng, spots, geometry.step, (0.0, 1.0), geometry.x_left, geometry.x_right,
                     0.0, geometry.height, geometry.orifice_lo, geometry.orifice_hi,
                     geometry.grid, geometry.max_steps)
    return out[5]


def _couette_numpy(geometry, rng, spots) -> int:
    x, y = geometry.initial_positions(rng, spots)
    table, r0, dr = geometry.step_table
    _, steps = numpy_annulus_walk(rng, geometry.rule, x, y, geometry.burn_in, geometry.steps,
                                  geometry.substeps, geometry.step, geometry.backward,
                                  geometry.inner_radius, geometry.outer_radius, table, r0, dr,
                                  geometry.grid)
    return steps * geometry.substeps


def _linear_numpy(geometry, rng, spots) -> int:
    x, z = geometry.initial_positions(rng, spots)
    table, x0, dx = geometry.drift_table
    g = geometry.grid
    _, steps = numpy_box_walk(rng, x, z, geometry.burn_in, geometry.steps, geometry.substeps,
                              geometry.step, g.x_lo, g.x_hi, g.z_lo, g.z_hi, table, x0, dx, g)
    return steps * geometry.substeps


def _split_bottom_numpy(geometry, rng, spots) -> int:
    table, du = geometry.ring_table
    _, _, steps = numpy_split_bottom_walk(
        rng, np.full(spots, geometry.split_radius), geometry.substeps, geometry.step,
        geometry.vertical_drift, geometry.inner_radius, geometry.outer_radius, geometry.height,
        table, du, geometry.boundary, geometry.boundary_dz, geometry.grid, geometry.max_steps)
    return steps * geometry.substeps


# the plain-NumPy reference of a walk: (geometry, rng, spots) -> work units (steps or parts)
REFERENCES = {("silo", "seed"): _silo_seed_numpy, ("couette", "seed"): _couette_numpy,
              ("couette", "slipline"): _couette_numpy,
              ("linear_split_bottom", "seed"): _linear_numpy,
              ("split_bottom", "seed"): _split_bottom_numpy}


def _work(counters) -> int:
    """Work units of a walk: spot steps, or walk parts where steps are taken in parts."""
    return counters.get("walk_parts", counters["spot_steps"])


def _rng_bound(kind, rule, rng, spots, work) -> None:
    """Draw what the walk draws: a uniform per spot and two normals per step (silo); two
    normals (seed rule) or two uniforms (slip-line rule) per part (Couette)."""
    if kind == "silo":
        draw_like_box_walk(rng, spots, work)
    elif kind in ("linear_split_bottom", "split_bottom"):
        # three normals a part: two per part, then two per pair of parts
        draw_like_annulus_walk(rng, work, True)
        draw_like_annulus_walk(rng, (work + 1) // 2, True)
    else:
        draw_like_annulus_walk(rng, work, rule == "seed")


def measure_walk(kind: str, rule: str, spots: int, repeats: int) -> dict:
    """One walk rule in one geometry: numba kernel, NumPy reference, RNG-only bound."""
    settings, share = WALKS[(kind, rule)]
    cfg = config.load(assignments=[f"geometry.kind={kind}", f"walk.rule={rule}", *settings])
    spots = max(1, int(spots * share))
    geometry = make_geometry(cfg)
    reference = REFERENCES.get((kind, rule))
    geometry.walk(np.random.default_rng(0), 10)                   # compile
    _rng_bound(kind, rule, np.random.default_rng(0), 10, 10)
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
        _rng_bound(kind, rule, np.random.default_rng(k), spots, steps["numba"])
        best["rng_bound"] = min(best["rng_bound"], time.perf_counter() - t)
    rates = {name: steps[name] / best[name] for name in best}
    return {"geometry": kind, "rule": rule, "spots": spots,
            "unit": "walk parts" if "walk_parts" in geometry.walk(
                np.random.default_rng(0), 1).counters() else "spot-steps",
            "spot_steps_per_second": rates,
            "numba_over_numpy": rates["numba"] / rates["numpy"] if reference else None,
            "rng_bound_over_numba": rates["rng_bound"] / rates["numba"]}


# the tracer bench: the default silo full of tracer grains at the packing fraction; the
# default 4000 spots drain about a seventh of it
TRACERS = ["tracers.packing_fraction=0.8", "run.spots=100000", "tracers.sample_interval=1000"]


def measure_tracers(spots: int, repeats: int) -> dict:
    """Tracer updates per second: the numba walk with tracers, the NumPy reference, and the
    same numba walk without tracers (the walk's own share of the time)."""
    cfg = config.load(assignments=TRACERS)
    with_tracers = make_geometry(cfg)
    plain = make_geometry(cfg.replace(tracers={"packing_fraction": 0.0}))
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
        g, t_setup = with_tracers, with_tracers.tracers
        tx, tz = initial_positions(np.random.default_rng(k), t_setup.count, t_setup.initial,
                                   g.x_left, g.x_right, g.height)
        t = time.perf_counter()
        updates["numpy"], _, _ = numpy_tracer_walk(
            np.random.default_rng(k), ref_spots, g.step, g.x_left, g.x_right, g.height,
            g.orifice_lo, g.orifice_hi, tx, tz, t_setup.influence, g.max_steps)
        best["numpy"] = min(best["numpy"], time.perf_counter() - t)
    numba = updates["numba"] / best["numba"]
    numpy = updates["numpy"] / best["numpy"]
    tracer_part = best["numba"] - best["walk_only"]
    return {"tracers": with_tracers.tracers.count, "spots": spots, "numpy_spots": ref_spots,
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


def measure(spots: int = 400_000, repeats: int = 3, realizations: int = 8,
            dask: bool = False) -> dict:
    load_before = _load()
    walks = [measure_walk(kind, rule, spots, repeats) for kind, rule in WALKS]
    scaling = measure_scaling(spots, realizations, repeats,
                              ("processes", "dask") if dask else ("processes",))
    return {"machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
            "cores": os.cpu_count(), "load_average_1min": [load_before, _load()],
            "repeats": repeats, "walks": walks,
            "tracers": measure_tracers(max(1, spots // 100), repeats),
            "scaling": scaling}


def format_bench(r: dict) -> str:
    lines = [f"mcspot bench on {r['machine']}, {r['cores']} cores; load average (1 min) "
             f"{r['load_average_1min'][0]:.2f} before, {r['load_average_1min'][1]:.2f} after; "
             f"best of {r['repeats']}"]
    for w in r["walks"]:
        rates = w["spot_steps_per_second"]
        lines += [f"walk: {w['geometry']}, {w['rule']} rule, one core, {w['spots']} spots",
                  f"  {'implementation':<34}{'M ' + w['unit'] + '/s':>15}  ratio",
                  f"  {'numba kernel':<34}{rates['numba'] / 1e6:>15.1f}  1",
                  f"  {'plain-NumPy reference':<34}{rates['numpy'] / 1e6:>15.1f}  "
                  f"kernel is {w['numba_over_numpy']:.1f}x faster" if "numpy" in rates else
                  f"  {'plain-NumPy reference':<34}{'none':>15}",
                  f"  {'RNG-only loop (same draws)':<34}{rates['rng_bound'] / 1e6:>15.1f}  "
                  f"kernel takes {w['rng_bound_over_numba']:.2f}x its time"]
    t = r["tracers"]
    rates = t["updates_per_second"]
    part = rates["numba_tracer_part"]
    lines += [f"tracers: silo, {t['tracers']} tracers, one core, {t['spots']} spots "
              f"({t['numpy_spots']} for NumPy)",
              f"  {'implementation':<34}{'M updates/s':>15}  ratio",
              f"  {'numba walk with sorted cells':<34}{rates['numba'] / 1e6:>15.2f}  1",
              f"  {'plain-NumPy reference':<34}{rates['numpy'] / 1e6:>15.2f}  "
              f"kernel is {t['numba_over_numpy']:.0f}x faster",
              f"  tracer updates take {100 * t['tracer_share_of_time']:.0f} % of the walk's time"
              + (f"; counting that share only, {part / 1e6:.1f} M updates/s" if part else "")
              + f" (target {t['target_per_core'] / 1e6:.0f} M)"]
    s = r["scaling"]
    lines.append(f"scaling: default silo, {s['realizations']} realizations x {s['spots']} spots")
    for kind in ("processes", "dask"):
        if kind in s:
            rate = s[kind]["realizations_per_second"]
            lines.append(f"  {kind:<10} 1 worker {rate['1']:7.2f} realizations/s, 2 workers "
                         f"{rate['2']:7.2f} realizations/s: speed-up {s[kind]['speedup']:.2f}x "
                         f"(target >= 1.8)")
    return "\n".join(lines)
