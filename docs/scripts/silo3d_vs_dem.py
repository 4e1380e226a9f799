"""The 3D spot silo against the DEM silo (issue "Real packings", docs/physics.md §10).

    python docs/scripts/silo3d_vs_dem.py [--reference benchmarks/reference/silo3d_dem.h5]

1. The DEM reference (``mcspot.engine.dem``, LAMMPS; its command is in the file) becomes a
   result file of the spot run's layout (``engine.dem_run.dem_result``).
2. Calibration, each parameter on one DEM quantity. L on the width of the velocity
   profile: the kinematic model's u_z(x, z) (a Gaussian of variance 2 b z convolved with
   the slot, mirrored in the walls) is fitted, with a free amplitude per height and one b,
   to the grain u_z between 2 and 6 slot widths above the bottom, of the DEM and of the
   spot run alike, and L is adjusted until the spot grains' b is the DEM's (L = 2 b_DEM to
   start, the seed rule's b = L/2 for the spots themselves; the grains' profile comes out
   narrower). V_s on the DEM's diffusion length b_p. Both in rounds of two realizations
   (L rescaled by b_DEM/b, V_s by (b_p,DEM/b_p)^2), until both are within 3 % (with
   ``--calibrate-on-pours``, b_DEM and b_p,DEM are the means over the pours; with
   ``--calibration regression``, from the third round the targets are solved for on a
   fit of log b and log b_p, linear in log L and log V_s, over the rounds). Everything
   else (R_s, α, the shell, one spot at a time) keeps the run file's values (Rycroft et
   al. 2010's R_s = 2.6 d and r_e = R_s + d): the velocity field away from its width, the
   packing fraction and the packing's structure are predictions, not fits.
3. The spot silo starts from the DEM's poured packing and drains the same fraction (the
   spots per realization from a pilot realization's grains per spot), and the two are
   compared field by field and on the packing statistics (``analysis.particles``).
4. The grains crossing each height per grain discharged, for both (1 in a steady drain),
   and how much of u_z's miss goes with it.
5. With ``--pours``, more DEM pours of the same silo (other seeds): every pour against every
   other field by field, the spots from each pour's packing against it, the packing
   quantities and the discharge per pour, their mean and spread: the DEM's own spread from
   pour to pour, which its time blocks' errors do not hold.
6. The figure: u_z(x) at three heights, the packing fraction across the silo, g(r) of the
   final packings. Writes the table to --output and the figure to --figure.

    python docs/scripts/silo3d_vs_dem.py --step 2.156 --free-volume 0.2473 --figure '' \
        --pours benchmarks/reference/silo3d_dem_seed2.h5 benchmarks/reference/silo3d_dem_seed3.h5 \
        --output benchmarks/results/silo3d_dem_pours.txt
"""
from __future__ import annotations

import argparse
import math
import os
import shlex
import sys
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from mcspot import config
from mcspot.analysis.particles import (VELOCITY_FIELDS, compare_particle_runs,
                                      format_particle_comparison)
from mcspot.engine import dem
from mcspot.engine.dem_run import dem_result
from mcspot.engine.executors import make_executor
from mcspot.engine.runner import run as run_spots
from mcspot.geometries import make_geometry
from mcspot.io.results import read_result, write_result
from mcspot.physics import packing
from mcspot.physics.continuum import kinematic_velocity_z
from mcspot.plotting import plt, save

RUN_FILE = "runs/silo3d_small.toml"
CALIBRATION_ROUNDS = 5
CALIBRATION_TOLERANCE = 0.03


def fit_diffusion_length(result, geometry, z_lo, z_hi):
    """b of the kinematic model fitted to the grain u_z in the bins with z_lo <= z <= z_hi
    (one amplitude per height), each row weighted by its rms standard error; (b, its
    error). A row's bins share one weight: a bin's own error from two realizations is
    itself so uncertain that weighting by it let a few bins with small errors set b (fits
    of 0.59 d between rounds of 0.83-0.93 d, docs/physics.md §10.5)."""
    grid = result.grid
    rows = np.flatnonzero((grid.z >= z_lo) & (grid.z <= z_hi))
    mean, sem = result.fields["grain_velocity_z"].mean, result.fields["grain_velocity_z"].sem
    kept = [np.isfinite(mean[:, j]) & (sem[:, j] > 0) for j in rows]
    weights = [math.sqrt(float(np.mean(sem[ok, j] ** 2))) for ok, j in zip(kept, rows)]

    def residuals(p):
        b, amplitudes = p[0], p[1:]
        out = []
        for a, j, ok, weight in zip(amplitudes, rows, kept, weights):
            model = a * kinematic_velocity_z(grid.x, grid.z[j], geometry.orifice_lo,
                                             geometry.orifice_hi, b, 1.0, -geometry.width / 2,
                                             geometry.width / 2)
            out.append((mean[ok, j] - model[ok]) / weight)
        return np.concatenate(out)

    start = np.concatenate([[1.0], np.full(len(rows), np.nanmean(mean[:, rows]) * 4)])
    fit = least_squares(residuals, start, bounds=([0.05] + [-np.inf] * len(rows),
                                                  [50.0] + [np.inf] * len(rows)))
    jac = fit.jac
    cov = np.linalg.pinv(jac.T @ jac) * max(1.0, 2 * fit.cost / max(len(fit.fun) - len(start), 1))
    return float(fit.x[0]), float(math.sqrt(cov[0, 0]))


@dataclass
class DemReference:
    """A DEM reference (benchmarks/reference/) as a result file of the spot layout at
    ``path``, with the run-file settings of its silo (``base``)."""
    poured: object
    drain: object
    attrs: dict
    base: list
    cfg: object
    path: str
    result: object


def load_dem(reference, work, name):
    poured, drain, attrs = dem.read_dem_reference(reference)
    silo = drain.silo
    base = [f"geometry.width={silo['width']}", f"geometry.thickness={silo['thickness']}",
            f"geometry.orifice_width={silo['orifice_width']}",
            f"grains.count={len(poured.diameters)}", f"grains.diameter_min={silo['d_min']}",
            f"grains.diameter_max={silo['d_max']}",
            f"dem.drain_fraction={drain.target_fraction}"]
    cfg = config.load(RUN_FILE, base)
    path = os.path.join(work, f"{name}.h5")
    write_result(path, dem_result(cfg, path, poured, drain, attrs.get("command", "")))
    return DemReference(poured, drain, attrs, base, cfg, path, read_result(path))


def run_spots_from(reference, name, step, free_volume, realizations, args, geometry, z_lo,
                   z_hi):
    """A spot run of step L = ``step`` from the DEM reference's poured packing that drains
    its fraction (the spots from a pilot realization's grains per spot): (result, seconds
    per realization, the grains' kinematic b, the line describing it)."""
    settings = reference.base + [f"spot.step={step}", f"spot.free_volume={free_volume}",
                                 f"grains.initial={reference.path}",
                                 f"run.realizations={realizations}",
                                 f"run.workers={args.workers}", *args.set]
    pilot = make_geometry(config.load(RUN_FILE, settings + ["run.spots=2000"]))
    rng = np.random.default_rng(1)
    positions, diameters = pilot.initial_packing(rng)
    per_spot = pilot.walk_packing(rng, 2000, positions, diameters).grains_discharged / 2000
    n = len(reference.poured.diameters)
    spots = int(math.ceil(reference.drain.drain_fraction * n / per_spot))
    cfg = config.load(RUN_FILE, settings + [f"run.spots={spots}"])
    path = os.path.join(args.work, f"{name}.h5")
    with make_executor("processes", args.workers) as executor:
        run_spots(cfg, path, executor, overwrite=True)
    result = read_result(path)
    seconds = float(result.run["compute_seconds"]) / realizations
    b, b_se = fit_diffusion_length(result, geometry, z_lo, z_hi)
    line = (f"spot run {name}: L = {step:.4g} d, V_s = {free_volume:.4g} d^3, "
            f"{per_spot:.4f} grains per spot in the pilot -> {realizations} "
            f"realizations x {spots} spots, "
            f"{float(result.analysis['discharged_fraction']):.3f} drained, "
            f"{seconds:.1f} s per realization (one core each), grain u_z's b = "
            f"{b:.3f} ± {b_se:.2g} d, b_p = {result.tracers['b_p']:.5f} ± "
            f"{result.tracers['b_p_sem']:.2g} d")
    return result, seconds, b, line


def regression_update(history, b_target, b_p_target, cap=1.25):
    """The (L, V_s) at which log b and log b_p, each fitted by least squares as a linear
    function of log L and log V_s over the calibration rounds in ``history`` ((L, V_s, b,
    b_p) per round), reach the targets; each moves at most a factor ``cap`` from the last
    round's, since a fit to a few noisy rounds can point far off."""
    h = np.log(np.asarray(history, dtype=float))
    design = np.column_stack([np.ones(len(h)), h[:, 0], h[:, 1]])
    (a0, a1, a2), *_ = np.linalg.lstsq(design, h[:, 2], rcond=None)
    (c0, c1, c2), *_ = np.linalg.lstsq(design, h[:, 3], rcond=None)
    target = np.array([math.log(b_target) - a0, math.log(b_p_target) - c0])
    try:
        log_step, log_volume = np.linalg.solve(np.array([[a1, a2], [c1, c2]]), target)
    except np.linalg.LinAlgError:
        log_step, log_volume = h[-1, 0], h[-1, 1]
    limit = math.log(cap)
    log_step = h[-1, 0] + float(np.clip(log_step - h[-1, 0], -limit, limit))
    log_volume = h[-1, 1] + float(np.clip(log_volume - h[-1, 1], -limit, limit))
    return math.exp(log_step), math.exp(log_volume)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--reference", default="benchmarks/reference/silo3d_dem.h5")
    p.add_argument("--realizations", type=int, default=4)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--work", default="silo3d_vs_dem", help="folder of the two result files")
    p.add_argument("--output", default="benchmarks/results/silo3d_vs_dem.txt")
    p.add_argument("--figure", default="docs/silo3d_vs_dem.png", help="the figure's path "
                   "('': none)")
    p.add_argument("--step", type=float, help="skip the calibration of L: this spot step")
    p.add_argument("--free-volume", type=float, help="skip the calibration of V_s: this one")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="a spot setting over the run file's (repeatable), e.g. "
                   "relaxation.iterations=2")
    p.add_argument("--pours", nargs="+", default=[], metavar="DEM.h5",
                   help="more DEM references of the same silo, poured with other seeds: the "
                   "DEM's spread from pour to pour, each pour against each other, and the "
                   "spots from each pour's packing against it (section 5)")
    p.add_argument("--calibration", choices=("rescale", "regression"), default="rescale",
                   help="each round's update: rescale L by b_DEM/b and V_s by "
                   "(b_p,DEM/b_p)^2 (the default), or, from the third round, solve for the "
                   "targets with log b and log b_p fitted as linear in log L and log V_s over "
                   "the rounds so far (each move capped at a factor 1.25)")
    p.add_argument("--rounds", type=int, default=CALIBRATION_ROUNDS,
                   help=f"calibration rounds at most (default {CALIBRATION_ROUNDS})")
    p.add_argument("--calibrate-on-pours", action="store_true",
                   help="calibrate L and V_s on the means of b and b_p over the reference and "
                   "--pours instead of the reference's alone")
    args = p.parse_args(argv)
    os.makedirs(args.work, exist_ok=True)
    lines = [f"# python {shlex.join(sys.argv)}", ""]

    dem_run = load_dem(args.reference, args.work, "dem")
    poured, drain, attrs = dem_run.poured, dem_run.drain, dem_run.attrs
    dem_cfg, dem_file = dem_run.cfg, dem_run.result
    geometry = make_geometry(dem_cfg)
    width = geometry.orifice_hi - geometry.orifice_lo
    lines.append(f"DEM reference {args.reference}: {attrs.get('command', '')}")
    a = dem_file.analysis
    lines.append(f"DEM: {len(poured.diameters)} grains, drained {drain.drain_fraction:.3f} in "
                 f"{drain.wall_time_s:.1f} s wall (one core), discharge "
                 f"{a['discharge_rate']:.4g} ± {a['discharge_rate_sem']:.2g} grains/sqrt(d/g), "
                 f"Beverloo {a['beverloo_rate']:.4g} (ratio {a['beverloo_ratio']:.3f})")

    z_lo, z_hi = 2 * width, 6 * width
    b_dem, b_err = fit_diffusion_length(dem_file, geometry, z_lo, z_hi)
    b_p_dem = dem_file.tracers["b_p"]
    lines.append(f"DEM: kinematic b fitted to its grain u_z for {z_lo:g} <= z <= {z_hi:g} d: "
                 f"b = {b_dem:.3f} ± {b_err:.2g} d; b_p = {b_p_dem:.5f} ± "
                 f"{dem_file.tracers['b_p_sem']:.2g} d")
    pours = [load_dem(path, args.work, f"dem_pour{k}") for k, path in enumerate(args.pours, 2)]
    if args.calibrate_on_pours:
        if not pours:
            p.error("--calibrate-on-pours needs --pours")
        widths = [b_dem] + [fit_diffusion_length(r.result, geometry, z_lo, z_hi)[0]
                            for r in pours]
        lengths = [b_p_dem] + [r.result.tracers["b_p"] for r in pours]
        b_dem, b_p_dem = float(np.mean(widths)), float(np.mean(lengths))
        lines.append(f"calibration targets: the means over the {len(widths)} pours, b = "
                     f"{b_dem:.3f} d ({', '.join(f'{b:.3f}' for b in widths)}), b_p = "
                     f"{b_p_dem:.5f} d ({', '.join(f'{b:.5f}' for b in lengths)})")

    def spot_run(name, step, free_volume, realizations):
        result, seconds, b, line = run_spots_from(dem_run, name, step, free_volume,
                                                  realizations, args, geometry, z_lo, z_hi)
        lines.append(line)
        return result, seconds, b

    # L on the width of the grains' u_z, V_s on b_p, both measured on the spot run as on
    # the DEM's: the grains' profile is narrower than the spots' own (b = L/2; the
    # relaxation and the compaction it brings concentrate it), and b_p grows with V_s about
    # as its square root (docs/physics.md §10.5); so each round rescales L by b_DEM/b and
    # V_s by (b_p,DEM/b_p)^2, from L = 2 b_DEM and the run file's V_s, until both are
    # within CALIBRATION_TOLERANCE (relative) or after --rounds rounds (--calibration
    # regression: from the third round, regression_update instead)
    step = args.step or 2.0 * b_dem
    free_volume = args.free_volume or dem_cfg.spot.free_volume
    rounds, settled, history = 0, False, []
    while not (args.step and args.free_volume) and rounds < args.rounds:
        rounds += 1
        result, _, b = spot_run(f"spot_calibration{rounds}", step, free_volume, 2)
        b_p = result.tracers["b_p"]
        history.append((step, free_volume, b, b_p))
        settled = (abs(b / b_dem - 1) < CALIBRATION_TOLERANCE
                   and abs(b_p / b_p_dem - 1) < CALIBRATION_TOLERANCE)
        if settled:
            break
        if args.calibration == "regression" and len(history) >= 3 and not (
                args.step or args.free_volume):
            step, free_volume = regression_update(history, b_dem, b_p_dem)
            continue
        if not args.step:
            step *= b_dem / b
        if not args.free_volume:
            free_volume *= (b_p_dem / b_p) ** 2
    if rounds == 0:
        outcome = ""
    elif settled:
        outcome = f" (within {CALIBRATION_TOLERANCE:.0%} after {rounds} rounds)"
    else:
        outcome = (f" (after {rounds} rounds, not within {CALIBRATION_TOLERANCE:.0%}: the last "
                   f"round's update)")
    lines.append(f"calibration: L = {step:.4g} d"
                 + (" (given with --step)" if args.step else " on the grains' u_z width")
                 + (" (the pours' means)" if args.calibrate_on_pours else "")
                 + (" (regression updates)" if args.calibration == "regression" else "")
                 + f", V_s = {free_volume:.4g} d^3"
                 + (" (given with --free-volume)" if args.free_volume else " on b_p")
                 + outcome)
    spot_file, seconds, _ = spot_run("spot", step, free_volume, args.realizations)
    fraction = float(spot_file.analysis["discharged_fraction"])
    lines.append(f"speed: the DEM drained {drain.drain_fraction:.3f} in {drain.wall_time_s:.1f} s "
                 f"on one core; one spot realization drained {fraction:.3f} in {seconds:.1f} s: "
                 f"ratio {drain.wall_time_s / seconds:.1f} (not side by side: "
                 f"benchmarks/silo3d_speed.py times both in one run)")
    lines.append("")
    c = compare_particle_runs(spot_file, dem_file)
    lines.append(format_particle_comparison(c))
    lines.append("")
    lines += flux_table(spot_file, dem_file, geometry)
    if args.pours:
        lines.append("")
        lines += pour_to_pour(dem_run, spot_file, pours, args, step, free_volume, geometry,
                              z_lo, z_hi)
    text = "\n".join(lines) + "\n"
    with open(args.output, "w") as fh:
        fh.write(text)
    print(text)
    print(f"wrote {args.output}")
    if args.figure:
        print(f"wrote {figure(spot_file, dem_file, geometry, b_dem, args.figure)}")


POUR_QUANTITIES = ("packing fraction, flowing bins", "g(r) first peak position (d)",
                   "g(r) first peak height", "packing fraction, bulk of the final packing",
                   "diffusion length b_p (d)")


def pour_to_pour(first, first_spot, others, args, step, free_volume, geometry, z_lo, z_hi):
    """Section 5 of the module notes: the DEM's spread from pour to pour. Each further pour
    (``--pours``) of the same silo becomes a result file; the spots (this step and free
    volume, not re-calibrated) drain it from its own poured packing. Every pair of DEM pours
    is compared field by field as a spot run is compared with a DEM run: if the time blocks
    told the errors of a pour's drain, two pours agree within them; where they do not, the
    blocks' errors miss the spread from pour to pour. The rms difference between two pours
    is the yardstick for the spots' against the DEM. The packing quantities per pour, their
    mean and their spread (the standard deviation over pours) beside the spots'."""
    pours = [(first.attrs.get("pour_seed", "?"), first, first_spot)]
    out = []
    for k, (path, reference) in enumerate(zip(args.pours, others), start=2):
        spot, _, _, line = run_spots_from(reference, f"spot_pour{k}", step, free_volume,
                                          args.realizations, args, geometry, z_lo, z_hi)
        out.append(f"pour {k}: {path} ({reference.attrs.get('command', '')})")
        out.append(line)
        pours.append((reference.attrs.get("pour_seed", "?"), reference, spot))
    out.append("")
    out.append(f"5. pour to pour: {len(pours)} DEM pours of the same silo (seeds "
               f"{', '.join(str(p[0]) for p in pours)}), the spots (L = {step:.4g} d, V_s = "
               f"{free_volume:.4g} d^3) from each pour's packing")
    out.append("")
    out.append("fields, rel. rms (chi2/dof) on the compared bins: each DEM pour against each "
               "other (block errors of both), and the spots against the pour they start from")
    out.append(f"{'pair':<22}" + "".join(f"{name:>26}" for name in
                                           (*VELOCITY_FIELDS, "packing_fraction")))
    dem_pairs, spot_pairs = [], []
    for i in range(len(pours)):
        for j in range(i + 1, len(pours)):
            c = compare_particle_runs(pours[j][1].result, pours[i][1].result)
            dem_pairs.append(c)
            out.append(f"{f'DEM {j + 1} - DEM {i + 1}':<22}" + _field_cells(c))
    for i, (_, reference, spot) in enumerate(pours):
        c = compare_particle_runs(spot, reference.result)
        spot_pairs.append(c)
        out.append(f"{f'spots {i + 1} - DEM {i + 1}':<22}" + _field_cells(c))
    for label, group in (("mean, DEM pairs", dem_pairs), ("mean, spots - DEM", spot_pairs)):
        cells = []
        for f in range(len(group[0].fields)):
            rms = np.mean([c.fields[f].relative_rms for c in group])
            ratio = np.mean([c.fields[f].chi2 / c.fields[f].dof for c in group])
            cells.append(f"{rms:.3f} ({ratio:.2f})")
        out.append(f"{label:<22}" + "".join(f"{cell:>26}" for cell in cells))
    out.append("")
    out.append("packing quantities per pour (final packings; flowing bins as compared), their "
               "mean ± s.e. over pours and spread (standard deviation over pours)")
    out.append(f"{'quantity':<46}{'':>6}" + "".join(f"{f'pour {k + 1}':>10}"
                                                    for k in range(len(pours)))
               + f"{'mean':>22}{'spread':>10}")
    verdicts = []
    for name in POUR_QUANTITIES:
        values = {"DEM": [], "spots": []}
        for c in spot_pairs:
            row = next(r for r in c.rows if r[0] == name)
            values["spots"].append(row[1])
            values["DEM"].append(row[3])
        out += [_pour_row(name if side == "DEM" else "", side, values[side])
                for side in ("DEM", "spots")]
        if name.startswith("g(r)"):
            dem_v, spot_v = np.array(values["DEM"]), np.array(values["spots"])
            spread = dem_v.std(ddof=1)
            diff = spot_v.mean() - dem_v.mean()
            verdicts.append(f"{name}: spots - DEM {diff:+.3g} over the pours' means, the DEM's "
                            f"spread from pour to pour {spread:.2g}: "
                            f"{'within' if abs(diff) <= spread else 'MISSES'}")
    widths = {"DEM": [fit_diffusion_length(p[1].result, geometry, z_lo, z_hi)[0] for p in pours],
              "spots": [fit_diffusion_length(p[2], geometry, z_lo, z_hi)[0] for p in pours]}
    out += [_pour_row(f"kinematic b of the grain u_z, {z_lo:g}-{z_hi:g} d (d)"
                      if side == "DEM" else "", side, widths[side]) for side in ("DEM", "spots")]
    a = [p[1].result.analysis for p in pours]
    out.append(_pour_row("discharge (grains per sqrt(d/g))", "DEM",
                         [x["discharge_rate"] for x in a]))
    out.append(_pour_row("discharge / Beverloo (slot, L = T)", "DEM",
                         [x["beverloo_ratio"] for x in a]))
    out.append("(Beverloo's rho_b here from the result file's bulk fraction of the poured "
               "packing; docs/scripts/dem_validation.py's from its own bulk box)")
    out.append("")
    out += verdicts
    return out


def _pour_row(name, side, values):
    """A row of section 5's table: the values per pour, their mean ± s.e. over the pours
    and their spread (standard deviation over the pours)."""
    v = np.asarray(values, dtype=float)
    spread = v.std(ddof=1)
    return (f"{name:<46}{side:>6}" + "".join(f"{x:>10.4g}" for x in v)
            + f"{f'{v.mean():.4g} ± {spread / math.sqrt(len(v)):.2g}':>22}{spread:>10.2g}")


def _field_cells(c):
    return "".join(f"{f'{f.relative_rms:.3f} ({f.chi2 / f.dof:.2f})':>26}" for f in c.fields)


def grain_flux(result, geometry):
    """The grains crossing each bin row downwards per grain discharged: F(z) = −Σ_x φ u_z
    h_x T / v̄ (v̄ the mean grain volume), 1 at every height in a steady drain, above 1 at z
    where the packing below z compacts over the run."""
    grid = result.grid
    volume = float(np.mean(packing.grain_volumes(result.tracers["diameter"])))
    phi = result.fields["packing_fraction"].mean
    u = result.fields["grain_velocity_z"].mean
    return -np.nansum(phi * u, axis=0) * grid.hx * geometry.thickness / volume


def flux_table(spot, dem_file, geometry):
    """F(z) and the packing fraction (mean over x) of both runs at every height from the
    bottom to 9.5 slot widths, and u_z's rms difference before and after each row of the
    spot run is rescaled by F_DEM/F_spot (from 2 slot widths up, the compared rows): what
    of the velocity miss is the flux (the spots' compaction or dilation below z), what is
    the profile's shape, and where the packing compacts or dilates."""
    grid = spot.grid
    f_spot = grain_flux(spot, geometry)
    f_dem = grain_flux(dem_file, geometry)
    phi_spot = np.nanmean(spot.fields["packing_fraction"].mean, axis=0)
    phi_dem = np.nanmean(dem_file.fields["packing_fraction"].mean, axis=0)
    first = spot.tracers["samples"][0]          # the DEM's poured packing, both runs' start
    kept = np.isfinite(first[:, 0])
    phi_poured = np.nanmean(packing.packing_fraction_field(
        first[kept], spot.tracers["diameter"][kept], grid.x_edges, grid.z_edges,
        geometry.thickness), axis=0)
    inside = np.abs(grid.x) <= geometry.width / 2 - 1.0       # a diameter inside the walls
    width = geometry.orifice_hi - geometry.orifice_lo
    rows = [j for j in range(grid.shape[1]) if grid.z[j] <= 9.5 * width]
    out = ["grains crossing each height downwards per grain discharged (F = 1: a steady "
           "drain), the packing fraction (mean over x, all y) poured (both runs' start) and "
           "over each drain, and from z = 2 slot widths u_z's rms difference over the DEM's "
           "rms in that row, as run and with the spot row rescaled by F_DEM/F_spot (its shape "
           "alone):",
           f"{'z (d)':>7}{'F spot':>9}{'F DEM':>9}{'phi poured':>12}{'phi spot':>10}"
           f"{'phi DEM':>9}{'rms':>8}{'shape':>8}"]
    for j in rows:
        line = (f"{grid.z[j]:7.1f}{f_spot[j]:9.3f}{f_dem[j]:9.3f}{phi_poured[j]:12.3f}"
                f"{phi_spot[j]:10.3f}{phi_dem[j]:9.3f}")
        if grid.z[j] >= 2 * width:
            a = spot.fields["grain_velocity_z"].mean[inside, j]
            b = dem_file.fields["grain_velocity_z"].mean[inside, j]
            scale = f_dem[j] / f_spot[j]
            rms = math.sqrt(np.mean((a - b) ** 2) / np.mean(b ** 2))
            shape = math.sqrt(np.mean((scale * a - b) ** 2) / np.mean(b ** 2))
            line += f"{rms:8.3f}{shape:8.3f}"
        out.append(line)
    return out


def figure(spot, dem_file, geometry, b_dem, path):
    grid = spot.grid
    fig, (ax0, ax1, ax2) = plt.subplots(1, 3, figsize=(15, 4.8))
    width = geometry.orifice_hi - geometry.orifice_lo
    colours = plt.cm.viridis(np.linspace(0.1, 0.85, 3))
    rows = [int(np.argmin(np.abs(grid.z - k * width))) for k in (2, 4, 6)]
    x_fine = np.linspace(grid.x_lo, grid.x_hi, 200)
    for colour, j in zip(colours, rows):
        for result, marker, label in ((dem_file, "s", "DEM"), (spot, "o", "spots")):
            f = result.fields["grain_velocity_z"]
            ax0.errorbar(grid.x, -f.mean[:, j], yerr=f.sem[:, j], fmt=marker, ms=3.5,
                         color=colour, mfc="none" if label == "DEM" else colour,
                         label=f"{label}, z = {grid.z[j]:.0f} d")
        kin = -kinematic_velocity_z(x_fine, grid.z[j], geometry.orifice_lo, geometry.orifice_hi,
                                    b_dem, 1.0, grid.x_lo, grid.x_hi)
        f = dem_file.fields["grain_velocity_z"].mean[:, j]
        scale = np.nansum(-f) * grid.hx / np.trapezoid(kin, x_fine)
        ax0.plot(x_fine, scale * kin, "-", color=colour, lw=0.8)
    ax0.set(xlabel="x (d)", ylabel="-u_z (d per grain discharged)",
            title=f"grain velocity (lines: kinematic model, b = {b_dem:.2f} d)")
    ax0.legend(fontsize=7)
    band = (grid.z >= 2 * width) & (grid.z <= 6 * width)
    for result, marker, label in ((dem_file, "s-", "DEM"), (spot, "o-", "spots")):
        phi = result.fields["packing_fraction"].mean[:, band].mean(axis=1)
        ax1.plot(grid.x, phi, marker, ms=3.5, label=label)
    ax1.set(xlabel="x (d)", ylabel="packing fraction",
            title=f"packing fraction, {2 * width:g} <= z <= {6 * width:g} d")
    ax1.legend(fontsize=8)
    for result, style, label in ((dem_file, "-", "DEM"), (spot, "--", "spots")):
        final = result.tracers["samples"][-1]
        ok = np.isfinite(final[:, 0])
        d = result.tracers["diameter"][ok]
        r_max = min(2.5, geometry.thickness / 2 - 0.2)
        r, g = packing.radial_distribution(final[ok], d, geometry.box, r_max, 0.025)
        ax2.plot(r, g, style, lw=1, label=label)
    ax2.set(xlabel="r (d)", ylabel="g(r)", title="pair distribution, final packings",
            xlim=(0.7, 2.5))
    ax2.legend(fontsize=8)
    return save(fig, path)


if __name__ == "__main__":
    main()
