"""Spot silo against DEM silo: wall time for the same drained fraction, one core each, side
by side in one run (issue "Real packings": Rycroft et al.'s "over 100 times faster").

    python benchmarks/silo3d_speed.py [--fraction 0.1] [--step L] [--free-volume V] \
        > benchmarks/results/silo3d_speed.txt

Both start from the DEM reference's poured packing (benchmarks/reference/silo3d_dem.h5), so
neither side's preparation counts: the DEM re-settles it with the bottom closed (not timed,
``engine.dem.drain``) and drains ``--fraction`` of the grains; the spot silo (the settings of
runs/silo3d_small.toml, spot step ``--step`` and free volume ``--free-volume``: the
calibrated ones of docs/scripts/silo3d_vs_dem.py) injects spots until the same number of grains
has drained (the pilot's grains per spot). Each runs in this process, one after the other,
on one core; the spot run ``--repeat`` times (half before the DEM, half after, the same
seed) and the ratio takes the median, since the machine's speed drifts; and ``--during``
times more inside the DEM's drain, spread over it (their time taken out of the DEM's), whose
mean saw the machine's drift as the DEM did: the second ratio. The DEM's k_n is the
reference's (2·10^4 m g/d: the largest overlap under the bottom pressure 0.0054 d, below the
1 % of d asked; benchmarks/results/dem_validation.txt) unless ``--k-n`` sets another (k_t =
2/7 k_n and the time step t_contact/50 follow it), since its time step goes as k_n^-1/2;
the largest overlap of the re-settled packing as the slot opens is printed beside it, with
the criterion's verdict.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

from mcspot import config  # noqa: E402
from mcspot.engine import dem  # noqa: E402
from mcspot.geometries import make_geometry  # noqa: E402

RUN_FILE = "runs/silo3d_small.toml"


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--reference", default="benchmarks/reference/silo3d_dem.h5")
    p.add_argument("--fraction", type=float, default=0.1)
    p.add_argument("--step", type=float, default=None, help="spot step L (default: the run "
                   "file's)")
    p.add_argument("--free-volume", type=float, default=None, help="V_s (default: the run "
                   "file's)")
    p.add_argument("--repeat", type=int, default=5, help="timed spot runs, half before the "
                   "DEM and half after it (the ratio takes their median, the upper middle one "
                   "of an even number: the machine's speed drifts over the DEM's minutes)")
    p.add_argument("--during", type=int, default=6, help="timed spot runs inside the DEM's "
                   "drain, spread over it (their time taken out of the DEM's; the ratio to "
                   "their mean sees the machine's drift as the DEM does; 0: none)")
    p.add_argument("--k-n", type=float, default=None, help="the DEM's normal stiffness "
                   "(m g/d; default: the reference's), k_t and the time step following it")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="a spot setting over the run file's (repeatable), e.g. "
                   "relaxation.iterations=2")
    args = p.parse_args(argv)
    if args.repeat < 1:
        p.error(f"--repeat must be at least 1, not {args.repeat}")
    print(f"# python {' '.join(sys.argv)}")
    poured, reference, attrs = dem.read_dem_reference(args.reference)
    silo = dem.DemSilo(**reference.silo)
    constants = dem.DemConstants.of_run(reference.constants)
    if args.k_n:
        constants = constants.with_stiffness(args.k_n)
    n = len(poured.diameters)
    target = int(round(args.fraction * n))
    settings = [f"grains.initial={args.reference}", f"grains.count={n}"]
    if args.step:
        settings.append(f"spot.step={args.step}")
    if args.free_volume:
        settings.append(f"spot.free_volume={args.free_volume}")
    cfg = config.load(RUN_FILE, settings + args.set)
    g = make_geometry(cfg)
    print(f"# silo {silo.width:g} x {silo.thickness:g} d, slot {silo.orifice_width:g} d, {n} "
          f"grains; drain {target} grains ({args.fraction:g})")

    # the spot silo: compile and measure grains per spot on a pilot, then the timed run
    rng = np.random.default_rng(11)
    positions, diameters = g.initial_packing(rng)
    pilot = g.walk_packing(rng, 1000, positions.copy(), diameters)
    spots = int(math.ceil(target / max(pilot.grains_discharged / 1000, 1e-9) * 1.05))

    def spot_run():
        start = time.perf_counter()
        sums = g.walk_packing(np.random.default_rng(12), spots, positions.copy(), diameters)
        seconds = time.perf_counter() - start
        # the spot at which the target was reached: the run's time scaled to it
        exits = np.sort(sums.exit_spot[sums.exit_spot >= 0])
        reached = exits[target - 1] + 1 if len(exits) >= target else spots
        return seconds * reached / spots, reached, sums.steps * reached // spots

    times = [spot_run() for _ in range((args.repeat + 1) // 2)]
    # --during spot runs inside the DEM's drain, at evenly spaced samples of it (one per unit
    # of simulated time; the reference's drain says how many there will be): their time is
    # taken out of the DEM's, and their mean saw the machine as the DEM did
    t_ref, c_ref = reference.drained_times, reference.drained_count
    samples_expected = float(np.interp(target, c_ref, t_ref)) if c_ref[-1] >= target else 0.0
    spacing = max(1, int(samples_expected / max(args.during, 1)))
    during, paused, calls = [], [0.0], [0]

    def interleave(_message):
        calls[0] += 1
        if args.during and len(during) < args.during and calls[0] % spacing == spacing // 2:
            start = time.perf_counter()
            during.append(spot_run())
            paused[0] += time.perf_counter() - start

    run = dem.drain(silo, constants, poured, args.fraction, 1.0, progress=interleave)
    times += [spot_run() for _ in range(args.repeat // 2)]
    dem_time = run.wall_time_s - paused[0]
    spot_time, reached, steps = sorted(times)[len(times) // 2]
    print(f"spot: {reached} spots ({steps} spot steps) drain {target} grains in "
          f"{spot_time:.2f} s, the median of {len(times)} runs "
          f"({', '.join(f'{t[0]:.2f}' for t in times)} s; {(len(times) + 1) // 2} before the "
          f"DEM, the rest after) ({g.describe()})")
    overlaps = dem.max_overlaps(run.samples[0], run.diameters, silo, closed_bottom=True)
    worst = max(overlaps["grain_grain"], overlaps["grain_wall"])
    print(f"DEM k_n = {constants.k_n:g} m g/d: the largest overlap of the re-settled packing as "
          f"the slot opens {worst:.4f} d (grain-grain {overlaps['grain_grain']:.4f}, grain-wall "
          f"{overlaps['grain_wall']:.4f}): {'below' if worst < 0.01 else 'NOT below'} 1 % of d")
    print(f"DEM: {run.steps} steps of dt = {run.dt:.3g} sqrt(d/g), {run.grain_steps:.3g} "
          f"grain-steps, drain {run.drain_fraction:.3f} in {dem_time:.2f} s "
          f"(re-settle {run.resettle_time_s:.1f} s not counted; k_n = {constants.k_n:g}"
          + (f"; {paused[0]:.1f} s of spot runs inside it taken out" if during else "") + ")")
    print(f"ratio DEM / spot wall time: {dem_time / spot_time:.1f} (the median spot run)")
    if during:
        mean = float(np.mean([t[0] for t in during]))
        print(f"spot runs during the DEM: {', '.join(f'{t[0]:.2f}' for t in during)} s, mean "
              f"{mean:.2f} s; ratio DEM / their mean: {dem_time / mean:.1f}")


if __name__ == "__main__":
    main()
