"""The DEM of the 3D silo, validated before it is compared (issue 14, item 4).

    python docs/scripts/dem_validation.py --run benchmarks/reference/silo3d_dem.h5
    python docs/scripts/dem_validation.py benchmarks/reference/silo3d_dem.h5 \
        > benchmarks/results/dem_validation.txt
    python docs/scripts/dem_validation.py benchmarks/reference/silo3d_dem.h5 \
        --stiffness 20000 15000 10000 7500 6000 5000 > benchmarks/results/dem_stiffness.txt

The first command makes the reference run (LAMMPS, one core: the comparison silo W = 16,
T = 6, w = 4, 5500 grains of d uniform in [0.9, 1.1], poured with seed 1 and drained 25 %,
positions sampled every 0.5 sqrt(d/g) and stored every 1.0) and writes its reduced result with
mcspot.engine.dem.write_dem_reference. The second reads it and reports:

(a) the poured packing fraction in the bulk (away from the walls, the bottom and the top),
    from the exact fraction of a grid of points inside some grain; expected about 0.57-0.60 for
    mu = 0.5 near-monodisperse spheres (frictionless random close packing near 0.64);
(b) the steady discharge rate (grains per sqrt(d/g), the slope of drained count against time
    past the first 20 % of the drained grains) against Beverloo's law for a slot,
    W = C rho_b sqrt(g) L (w - k d)^{3/2}, C = 0.58, k = 1.5 (Beverloo, Leniger & van de Velde,
    Chem. Eng. Sci. 15, 260 (1961), their constants, in the slot form with the slot length
    L = T, as issue 14 asks), rho_b = phi_bulk rho_grain; within 20 %;
(c) the largest overlap under the bottom pressure (grain-grain and grain-wall) on the poured
    packing against the 1 % of d criterion that chose k_n.
The third re-settles the reference's poured packing at each k_n given and reports the same
overlap criterion: how soft the DEM could be.
"""
import argparse
import math
import os
import pickle
import sys
import time

import numpy as np

from mcspot.engine import dem

SILO = dem.DemSilo(width=16.0, thickness=6.0, orifice_width=4.0, orifice_center=0.0,
                   n_grains=5500, d_min=0.9, d_max=1.1)
SEED = 1
DRAIN_FRACTION = 0.25
SAMPLE_INTERVAL = 0.5
STORE_EVERY = 2


def make_reference(path, backup, seed=SEED):
    """backup: a path prefix for pickles of the packing and the full-resolution run; seed:
    the pour's (the reference's is SEED; other seeds give independent pours of the same
    silo, benchmarks/reference/silo3d_dem_seed*.h5)."""
    constants = dem.DemConstants()

    def progress(line):
        print(line, file=sys.stderr, flush=True)

    packing = dem.pour(SILO, constants, rng_seed=seed, progress=progress)
    with open(f"{backup}.packing.pkl", "wb") as f:
        pickle.dump(packing, f)
    run = dem.drain(SILO, constants, packing, DRAIN_FRACTION, SAMPLE_INTERVAL, progress=progress)
    with open(f"{backup}.run.pkl", "wb") as f:
        pickle.dump(run, f)
    command = (f"python docs/scripts/dem_validation.py --run {path}"
               + (f" --seed {seed}" if seed != SEED else ""))
    dem.write_dem_reference(path, run, packing, command=command, sample_every=STORE_EVERY,
                            extra_attrs={"sample_interval_run": SAMPLE_INTERVAL,
                                         "sample_every_stored": STORE_EVERY})
    progress(f"wrote {path}: pour {packing.time_s:.0f} s, drain {run.wall_time_s:.0f} s")


def bulk_packing_fraction(positions, diameters, box, spacing=0.05):
    """The fraction of a regular grid of points in box = (x0, x1, y0, y1, z0, z1) lying inside
    some grain (exact for the points; the grid's error is far below 0.005 at this spacing over
    a box of many grains), and the standard error from the spread over z-slabs of 2 d."""
    from scipy.spatial import cKDTree
    x0, x1, y0, y1, z0, z1 = box
    gx = np.arange(x0 + spacing / 2, x1, spacing)
    gy = np.arange(y0 + spacing / 2, y1, spacing)
    gz = np.arange(z0 + spacing / 2, z1, spacing)
    tree = cKDTree(positions)
    r = diameters / 2
    slab_means = []
    zs = np.arange(z0, z1 - 1e-9, 2.0)
    inside_all = 0
    total = 0
    for za in zs:
        zz = gz[(gz >= za) & (gz < za + 2.0)]
        pts = np.stack(np.meshgrid(gx, gy, zz, indexing="ij"), axis=-1).reshape(-1, 3)
        dist, idx = tree.query(pts, k=8)
        inside = np.any(dist < r[np.minimum(idx, len(r) - 1)], axis=1)
        slab_means.append(inside.mean())
        inside_all += inside.sum()
        total += len(pts)
    slab_means = np.array(slab_means)
    return inside_all / total, slab_means.std(ddof=1) / math.sqrt(len(slab_means)), slab_means


def fill_height(positions, diameters, silo):
    """The height of the free surface: the mean top of the grains in the highest layer (the
    top grain of each 2 d x 2 d column)."""
    tops = []
    for xa in np.arange(-silo.width / 2, silo.width / 2 - 1e-9, 2.0):
        for ya in np.arange(0.0, silo.thickness - 1e-9, 2.0):
            s = ((positions[:, 0] >= xa) & (positions[:, 0] < xa + 2)
                 & (positions[:, 1] >= ya) & (positions[:, 1] < ya + 2))
            if s.any():
                i = np.flatnonzero(s)[np.argmax(positions[s, 2])]
                tops.append(positions[i, 2] + diameters[i] / 2)
    return float(np.mean(tops))


def report(path):
    packing, run, attrs = dem.read_dem_reference(path)
    silo = dem.DemSilo(**run.silo)
    c = run.constants
    x, d = packing.positions, packing.diameters
    n = len(d)
    print(f"# {' '.join(['python', 'docs/scripts/dem_validation.py'] + sys.argv[1:])}")
    print(f"# reference: {path}, made by: {attrs['command']}")
    print(f"# silo W = {silo.width:g}, T = {silo.thickness:g}, slot w = {silo.orifice_width:g} "
          f"at c = {silo.orifice_center:g}, N = {n}, d uniform in [{silo.d_min:g}, "
          f"{silo.d_max:g}]; units d, sqrt(d/g), m (d = 1 sphere)")
    print(f"# contacts: Hookean k_n = {c['k_n']:g} m g/d, k_t = {c['k_t']:g} (2/7 k_n, the "
          f"stiffness itself), restitution e = {c['restitution']:g}, x_gamma_t = "
          f"{c['x_gamma_t']:g}, mu = {c['mu']:g} (grains), {c['mu_wall']:g} (walls, bottom)")
    print(f"# time step dt = {c['dt']:.4g} sqrt(d/g) = t_contact(d_min) / "
          f"{c['steps_per_contact']:g}, t_contact(d_min) = {c['t_contact_dmin']:.4g}")
    print()
    h = fill_height(x, d, silo)
    print("## pour")
    print(f"settled: {bool(packing.settled)}, after {packing.sim_time:.1f} sqrt(d/g) "
          f"({packing.steps} steps), kinetic energy per grain {packing.ke_per_grain:.2g} m g d "
          f"(criterion < {c['ke_tol']:g} at two checks {c['settle_check']:g} apart)")
    print(f"fill height {h:.2f} d; wall time {packing.time_s:.1f} s, "
          f"{packing.grain_steps / packing.time_s / 1e6:.2f} M grain-steps/s")
    print()
    print("## (a) packing fraction of the poured packing")
    boxes = [("bulk: 3 d from the side walls, 1.5 d from the front and back, 4 d above the "
              "bottom, 4 d below the surface",
              (-silo.width / 2 + 3, silo.width / 2 - 3, 1.5, silo.thickness - 1.5, 4.0, h - 4.0)),
             ("centre slab: 3 d from the side walls, 2 d from the front and back",
              (-silo.width / 2 + 3, silo.width / 2 - 3, 2.0, silo.thickness - 2.0, 4.0, h - 4.0)),
             ("whole cross-section, 4 d above the bottom to 4 d below the surface",
              (-silo.width / 2, silo.width / 2, 0.0, silo.thickness, 4.0, h - 4.0))]
    phis, ses = {}, {}
    for name, box in boxes:
        z1 = box[4] + 2.0 * math.floor((box[5] - box[4]) / 2.0)
        box = box[:5] + (z1,)
        phi, se, _ = bulk_packing_fraction(x, d, box)
        phis[name], ses[name] = phi, se
        print(f"phi = {phi:.4f} +- {se:.4f}  ({name}; x [{box[0]:g}, {box[1]:g}], y "
              f"[{box[2]:g}, {box[3]:g}], z [{box[4]:g}, {box[5]:.1f}])")
    phi_bulk, se_bulk = phis[boxes[0][0]], ses[boxes[0][0]]
    beyond = max(0.57 - phi_bulk, phi_bulk - 0.60, 0.0)
    verdict = ("PASS" if beyond == 0.0 else
               f"OUTSIDE by {beyond:.4f}, within its standard error of the range"
               if beyond <= se_bulk else f"OUTSIDE by {beyond:.4f}")
    print(f"expected 0.57-0.60 (mu = 0.5; frictionless about 0.64): {verdict}")
    print()
    print("## (b) discharge rate against Beverloo")
    rate, se = dem.discharge_rate(run)
    t, cnt = run.drained_times, run.drained_count
    print(f"drained {cnt[-1]} grains ({run.drain_fraction:.3f} of N) in {t[-1]:.1f} sqrt(d/g); "
          f"first grain out at t = {t[np.argmax(cnt > 0)]:.2f}")
    print(f"steady rate (fit past the first 20 % drained) = {rate:.3f} +- {se:.3f} "
          f"grains per sqrt(d/g)")
    mean_vol = math.pi / 6 * np.mean(d ** 3)
    for C, k, L, label in [(0.58, 1.5, silo.thickness, "C = 0.58, k = 1.5, L = T (the form asked)"),
                           (0.58, 1.5, silo.thickness - 1.5,
                            "C = 0.58, k = 1.5, L = T - k d (the wall-corrected length)")]:
        bev = dem.beverloo_rate(silo, phi_bulk, C=C, k=k, length=L, mean_grain_volume=mean_vol)
        print(f"Beverloo {label}: {bev:.3f} grains per sqrt(d/g); DEM / Beverloo = "
              f"{rate / bev:.3f}")
    bev = dem.beverloo_rate(silo, phi_bulk, mean_grain_volume=mean_vol)
    ratio = rate / bev
    print(f"(rho_b / m_mean = phi_bulk / <pi D^3 / 6> = {phi_bulk:.4f} / {mean_vol:.4f} "
          f"= {phi_bulk / mean_vol:.4f} grains per d^3, <D^3> of these grains)")
    ok_b = abs(ratio - 1) <= 0.2
    print(f"within 20 % of Beverloo (the form asked): {'PASS' if ok_b else 'FAIL'} "
          f"(ratio {ratio:.3f} +- {ratio * se / rate:.3f}, the rate's standard error; "
          f"{(ratio - 1.2) / (ratio * se / rate):+.1f} standard errors from 1.2)")
    print(f"the C that fits (k = 1.5, L = T): {0.58 * ratio:.3f} +- {0.58 * ratio * se / rate:.3f}")
    print("note: 0.58 is Beverloo's constant for circular orifices. The free-fall-arch estimate "
          "(exit speed sqrt(g x arch radius) with a semicircular exit profile) gives for a circle "
          "C = (pi/4)(2/3) = pi/6 and for a slot C = pi/4: a slot's C 3/2 times a circle's, "
          f"0.87 from 0.58, which would put the ratio at {ratio / 1.5:.3f}")
    # Beverloo's C and k for a non-circular orifice through its hydraulic diameter D_h = 4A/P
    # (our derivation from the circular law W = (4C/pi) rho_b A sqrt(g D), not a quoted form),
    # on the slot's rectangle reduced by k d in both directions
    C, k = 0.58, 1.5
    a, b = silo.thickness - k, silo.orifice_width - k
    hydraulic = (4 * C / math.pi) * (phi_bulk / mean_vol) * a * b * math.sqrt(4 * a * b
                                                                          / (2 * (a + b)))
    slot = dem.beverloo_rate(silo, phi_bulk, C=1.03, k=k, length=a, mean_grain_volume=mean_vol)
    print(f"other forms, for scale: Beverloo's C = {C} and k = {k} through the hydraulic "
          f"diameter of the reduced slot ({a:g} x {b:g} d; our derivation): {hydraulic:.3f}, "
          f"DEM / law = {rate / hydraulic:.3f}; the slot coefficient 1.03 with (T - k d) "
          f"(w - k d)^{{3/2}} (Nedderman 1992, after Myers & Sellers, quoted second-hand, "
          f"not checked against the book): {slot:.3f}, DEM / law = {rate / slot:.3f}")
    print("drained count against time (every 5 sqrt(d/g)):")
    for tt in np.arange(0.0, t[-1] + 1e-9, 5.0):
        i = int(np.searchsorted(t, tt - 1e-9))
        print(f"  t = {t[i]:6.1f}  drained {cnt[i]:5d}")
    print()
    print("## (c) the largest overlap under the bottom pressure")
    ov = dem.max_overlaps(x, d, silo)
    print(f"largest grain-grain overlap {ov['grain_grain']:.5f} d (at z = "
          f"{ov['z_grain_grain']:.2f}); largest grain-wall overlap {ov['grain_wall']:.5f} d "
          f"(at z = {ov['z_grain_wall']:.2f})")
    worst = max(ov["grain_grain"], ov["grain_wall"])
    ok_c = worst < 0.01
    print(f"criterion: below 0.01 d at k_n = {c['k_n']:g}: {'PASS' if ok_c else 'FAIL'}")
    print()
    print("## cost (one core)")
    print(f"pour: {packing.time_s:.1f} s wall, {packing.sim_time:.1f} sqrt(d/g), "
          f"{packing.grain_steps:.3g} grain-steps, "
          f"{packing.grain_steps / packing.time_s / 1e6:.2f} M grain-steps/s")
    print(f"re-settle before opening (not part of the drain): {run.resettle_time_s:.1f} s wall, "
          f"{run.resettle_sim_time:.1f} sqrt(d/g)")
    print(f"drain: {run.wall_time_s:.1f} s wall for {run.drain_fraction:.3f} drained, "
          f"{run.steps} steps, {run.grain_steps:.3g} grain-steps, "
          f"{run.grain_steps / run.wall_time_s / 1e6:.2f} M grain-steps/s "
          f"({run.wall_time_s / run.grain_steps * 1e6:.3f} us per grain-step)")


def stiffness_scan(path, stiffnesses):
    """The overlap criterion that chooses k_n, at other stiffnesses: the reference's poured
    packing re-settled with the bottom closed at each k_n (k_t = 2/7 k_n, the time step
    t_contact/50 following it; ``engine.dem.drain``'s re-settle, the drain then stopped at
    its first grains out), and the largest overlap of the re-settled packing against 1 % of
    d. Re-settled from the reference's pour, not poured at each k_n."""
    packing, run, attrs = dem.read_dem_reference(path)
    silo = dem.DemSilo(**run.silo)
    reference = dem.DemConstants.of_run(run.constants)
    print(f"# {' '.join(['python', 'docs/scripts/dem_validation.py'] + sys.argv[1:])}")
    print(f"# the poured packing of {path} (poured at k_n = {reference.k_n:g} m g/d), "
          f"re-settled with the bottom closed at each k_n; the criterion: the largest overlap "
          f"under the bottom pressure below 0.01 d")
    stored = dem.max_overlaps(packing.positions, packing.diameters, silo, closed_bottom=True)
    print(f"as poured (k_n = {reference.k_n:g}): largest grain-grain overlap "
          f"{stored['grain_grain']:.4f} d, grain-wall {stored['grain_wall']:.4f} d")
    print(f"{'k_n (m g/d)':>12}{'dt (sqrt(d/g))':>16}{'re-settle (sqrt(d/g))':>23}"
          f"{'grain-grain (d)':>17}{'at z':>7}{'grain-wall (d)':>16}{'at z':>7}  criterion")
    for k_n in stiffnesses:
        constants = reference.with_stiffness(k_n)
        settled = dem.drain(silo, constants, packing, 1.0 / len(packing.diameters), 0.5)
        o = dem.max_overlaps(settled.samples[0], settled.diameters, silo, closed_bottom=True)
        worst = max(o["grain_grain"], o["grain_wall"])
        print(f"{k_n:>12g}{constants.time_step(silo):>16.3g}{settled.resettle_sim_time:>23.2f}"
              f"{o['grain_grain']:>17.4f}{o['z_grain_grain']:>7.1f}{o['grain_wall']:>16.4f}"
              f"{o['z_grain_wall']:>7.1f}  {'PASS' if worst < 0.01 else 'FAIL'}", flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("path", help="the reference HDF5 file")
    ap.add_argument("--run", action="store_true", help="make the reference run and write it")
    ap.add_argument("--backup", default=os.path.join(os.environ.get("TMPDIR", "/tmp"),
                                                     "silo3d_dem"),
                    help="path prefix for pickles of the packing and the full run (--run)")
    ap.add_argument("--seed", type=int, default=SEED, help=f"the pour's seed (--run; the "
                    f"reference's: {SEED})")
    ap.add_argument("--stiffness", type=float, nargs="+", metavar="K_N",
                    help="re-settle the reference's packing at each of these k_n and report "
                    "the overlap criterion (benchmarks/results/dem_stiffness.txt)")
    args = ap.parse_args(argv)
    if args.stiffness:
        stiffness_scan(args.path, args.stiffness)
    elif args.run:
        t0 = time.perf_counter()
        make_reference(args.path, args.backup, args.seed)
        print(f"done in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    else:
        report(args.path)


if __name__ == "__main__":
    main()
