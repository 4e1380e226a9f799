"""The 2D silo's three spot models against the DEM silo (issue 15, docs/physics.md §9.9).

    python docs/scripts/silo_rules_vs_dem.py [--reference benchmarks/reference/silo3d_dem.h5]

At the DEM silo's size (16 d wide, a 4 d slot; benchmarks/reference/silo3d_dem.h5, the
LAMMPS run of the issue "Real packings", 25 % drained from a 54.8 d deep packing), the
downward grain velocity profiles u_z(x) of

- the kinematic model: the seed rule with d̂ = ẑ ([flow] drift = 'vertical');
- the seed rule in the silo's Mohr-Coulomb field ([flow] drift = 'mcp', active state);
- the stochastic flow rule (SFR): the slip-line rule in the same field (16 parts per step)

against the DEM's grain u_z. Each model's profile is its continuum solution (the Monte
Carlo agrees with it for the vertical drift and the SFR at 6.4·10⁵ spots; the MCP seed
rule's only to about 10⁵, §9.7), in a silo filled to 48 d (the DEM's surface went from 54.8
to about 41 d during the drain). Each profile is normalised by its sum over x at each
height (shape only), and each model's one parameter, the step L, is fitted to the DEM on
8 ≤ z ≤ 24 d (2 to 6 slot widths; the same band as the 3D calibration, §10.5). The models
are then judged on 24 < z ≤ 36 d, which no fit saw: χ² of the normalised profiles with the
DEM's standard errors, and the rms difference relative to the DEM's rms. Writes the table
to --output and the figure to --figure.
"""
from __future__ import annotations

import argparse
import os
import sys

import numpy as np
from scipy.optimize import minimize_scalar

from mcspot import config
from mcspot.engine import dem
from mcspot.engine.dem_run import dem_result
from mcspot.geometries.silo import Silo
from mcspot.io.results import read_result, write_result
from mcspot.plotting import plt, save

HEIGHT = 48.0
CALIBRATION = (8.0, 24.0)
PREDICTION = (24.0, 36.0)
MODELS = {
    "kinematic (seed rule, d = z)": ["flow.drift=vertical"],
    "seed rule in the MCP field": ["flow.drift=mcp"],
    "SFR (slip-line rule, MCP field)": ["flow.drift=mcp", "walk.rule=slipline",
                                        "walk.substeps=16"],
}


def normalised(u_z: np.ndarray) -> np.ndarray:
    """u_z(x) divided by its sum over x at every height."""
    return u_z / u_z.sum(axis=0, keepdims=True)


def dem_profiles(reference: str, work: str):
    """The DEM's grain u_z on the 3D silo's (x, z) bins, normalised, with the standard
    errors normalised alike, and the bins' centres."""
    poured, drain, attrs = dem.read_dem_reference(reference)
    silo = drain.silo
    cfg = config.load("runs/silo3d_small.toml", [
        f"geometry.width={silo['width']}", f"geometry.thickness={silo['thickness']}",
        f"geometry.orifice_width={silo['orifice_width']}",
        f"grains.count={len(poured.diameters)}", f"grains.diameter_min={silo['d_min']}",
        f"grains.diameter_max={silo['d_max']}", f"dem.drain_fraction={drain.target_fraction}"])
    path = os.path.join(work, "dem.h5")
    write_result(path, dem_result(cfg, path, poured, drain, attrs.get("command", "")))
    result = read_result(path)
    mean = -result.fields["grain_velocity_z"].mean
    sem = result.fields["grain_velocity_z"].sem
    total = mean.sum(axis=0, keepdims=True)
    return mean / total, sem / np.abs(total), result.grid, silo, attrs.get("command", "")


def model_profile(assignments, silo, step: float, grid) -> np.ndarray:
    """A model's continuum −u_z, normalised, on the DEM's bins (the same x edges; z rows
    up to the 2D silo's height)."""
    cfg = config.load(assignments=[
        f"geometry.width={silo['width']}", f"geometry.orifice_width={silo['orifice_width']}",
        f"geometry.height={HEIGHT}", f"grid.spacing={grid.hx}", f"spot.step={step}",
        *assignments])
    silo2d = Silo.from_config(cfg)
    assert np.allclose(silo2d.grid.x, grid.x)
    values, _ = silo2d.continuum()
    return normalised(-values["velocity_z"])


def band(grid, rows_of_model: int, lo: float, hi: float, closed: bool) -> np.ndarray:
    """Rows with lo <= z <= hi (``closed``) or lo < z <= hi, within the model's rows."""
    z = grid.z[:rows_of_model]
    return np.flatnonzero(((z >= lo) if closed else (z > lo)) & (z <= hi))


def misfit(model, target, sem, rows):
    z = (model[:, rows] - target[:, rows]) / sem[:, rows]
    rel = np.sqrt(np.mean((model[:, rows] - target[:, rows]) ** 2) / np.mean(target[:, rows] ** 2))
    return float(np.sum(z * z)), z.size, float(rel)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--reference", default="benchmarks/reference/silo3d_dem.h5")
    p.add_argument("--work", default="silo_rules_vs_dem", help="folder of the DEM's result file")
    p.add_argument("--output", default="benchmarks/results/silo_rules_vs_dem.txt")
    p.add_argument("--figure", default="docs/silo_rules_vs_dem.png")
    args = p.parse_args(argv)
    os.makedirs(args.work, exist_ok=True)
    target, sem, grid, silo, command = dem_profiles(args.reference, args.work)
    lines = [f"# python {' '.join(sys.argv)}", "",
             f"DEM reference {args.reference}: {command}",
             f"2D spot silos {silo['width']:g} d wide, slot {silo['orifice_width']:g} d, filled "
             f"to {HEIGHT:g} d; profiles: continuum -u_z(x) normalised per height; L fitted on "
             f"{CALIBRATION[0]:g} <= z <= {CALIBRATION[1]:g} d, judged on "
             f"{PREDICTION[0]:g} < z <= {PREDICTION[1]:g} d", "",
             f"{'model':<34}{'L (d)':>8}{'chi2 fit':>10}{'bins':>6}{'rel rms':>9}"
             f"{'chi2 pred':>11}{'bins':>6}{'rel rms':>9}"]
    fitted = {}
    for name, assignments in MODELS.items():
        rows_fit = None

        def cost(step):
            nonlocal rows_fit
            model = model_profile(assignments, silo, step, grid)
            rows_fit = band(grid, model.shape[1], *CALIBRATION, True)
            return misfit(model, target, sem, rows_fit)[0]
        limit = min(silo["width"], HEIGHT) / 2 * 0.95
        best = minimize_scalar(cost, bounds=(0.3, limit), method="bounded",
                               options={"xatol": 1e-3})
        model = model_profile(assignments, silo, best.x, grid)
        rows_pred = band(grid, model.shape[1], *PREDICTION, False)
        fit = misfit(model, target, sem, rows_fit)
        pred = misfit(model, target, sem, rows_pred)
        fitted[name] = (best.x, model)
        at_bound = " (at the bound)" if best.x > limit - 0.01 else ""
        lines.append(f"{name:<34}{best.x:>8.3f}{fit[0]:>10.1f}{fit[1]:>6d}{fit[2]:>9.3f}"
                     f"{pred[0]:>11.1f}{pred[1]:>6d}{pred[2]:>9.3f}{at_bound}")
    text = "\n".join(lines) + "\n"
    os.makedirs(os.path.dirname(args.output) or ".", exist_ok=True)
    with open(args.output, "w") as f:
        f.write(text)
    print(text, end="")
    print(f"wrote {args.output}")
    print(f"wrote {figure(target, sem, grid, fitted, args.figure)}")


def figure(target, sem, grid, fitted, path) -> str:
    heights = [10.0, 20.0, 30.0, 36.0]
    fig, axes = plt.subplots(1, len(heights), figsize=(4 * len(heights), 4.2), sharey=True)
    styles = ["--", "-", "-."]
    for ax, h in zip(axes, heights):
        j = int(np.argmin(np.abs(grid.z - h)))
        ax.errorbar(grid.x, target[:, j], yerr=sem[:, j], fmt="ko", ms=3, label="DEM (LAMMPS)")
        for style, (name, (step, model)) in zip(styles, fitted.items()):
            ax.plot(grid.x, model[:, j], style, label=f"{name}, L = {step:.2f} d")
        ax.set(xlabel="x (d)", title=f"z = {grid.z[j]:.0f} d")
    axes[0].set_ylabel("−u_z(x) / Σ_x (−u_z)")
    axes[0].legend(fontsize=7)
    fig.suptitle("downward grain velocity profiles: DEM silo vs three spot models (L fitted on "
                 f"{CALIBRATION[0]:g}-{CALIBRATION[1]:g} d)")
    return save(fig, path)


if __name__ == "__main__":
    main()
