"""Figures from result files."""
from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import LogNorm  # noqa: E402

from .geometry import make_geometry  # noqa: E402
from .io import ResultFile  # noqa: E402


def profile_rows(nz: int, count: int = 4) -> list[int]:
    """Rows spread over the lower three quarters of the cell, first one off the bottom."""
    return sorted({int(round(k)) for k in np.linspace(nz * 0.1, nz * 0.75, count)})


def plot_silo(result: ResultFile, path) -> None:
    """Velocity field (left) and u_z(x) at several heights (right): Monte Carlo with
    standard errors, continuum solution, kinematic-model Gaussian of variance 2bz, b = L/2."""
    grid = result.grid
    geometry = make_geometry(result.config)
    ux, uz = result.fields["velocity_x"].mean, result.fields["velocity_z"].mean
    speed = np.hypot(ux, uz)
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(12, 5.2), gridspec_kw={"width_ratios": [1, 1.3]})
    positive = speed[speed > 0]
    norm = LogNorm(vmin=max(positive.min(), positive.max() * 1e-3), vmax=positive.max())
    image = ax0.pcolormesh(grid.x_edges, grid.z_edges, np.clip(speed, norm.vmin, None).T,
                           shading="flat", cmap="viridis", norm=norm)
    fig.colorbar(image, ax=ax0, label="|u| (d per step, unit discharge)")
    ax0.streamplot(grid.x, grid.z, ux.T, uz.T, color="white", linewidth=0.6, density=0.9,
                   arrowsize=0.7)
    ax0.plot([geometry.orifice_lo, geometry.orifice_hi], [0, 0], color="red", lw=4,
             label="orifice", solid_capstyle="butt")
    ax0.set(xlabel="x (d)", ylabel="z (d)", aspect="equal", xlim=(grid.x_lo, grid.x_hi),
            ylim=(grid.z_lo, grid.z_hi), title="grain velocity (Monte Carlo mean), streamlines")
    ax0.legend(loc="upper right", fontsize=8)

    sem = result.fields["velocity_z"].sem
    x_fine = np.linspace(grid.x_lo, grid.x_hi, 400)
    colours = plt.cm.plasma(np.linspace(0.05, 0.8, 4))
    for colour, j in zip(colours, profile_rows(grid.nz)):
        z = grid.z[j]
        ax1.errorbar(grid.x, -uz[:, j], yerr=sem[:, j], fmt="o", ms=3, color=colour,
                     label=f"z = {z:.0f} d")
        if "velocity_z" in result.continuum:
            ax1.plot(grid.x, -result.continuum["velocity_z"][:, j], "-", color=colour, lw=1.2)
        ax1.plot(x_fine, -geometry.kinematic_velocity_z(x_fine, z), "--", color=colour, lw=1)
    ax1.plot([], [], "k-", label="continuum (Fokker-Planck)")
    ax1.plot([], [], "k--", label="kinematic Gaussian, var 2bz, b = L/2")
    cfg = result.config
    ax1.set(xlabel="x (d)", ylabel="downward grain velocity −u_z (d per step)",
            title=f"u_z(x) profiles: L = {cfg.spot.step:g} d, "
                  f"{int(result.attrs['realizations'])} realizations, ±1 s.e.")
    ax1.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_couette(result: ResultFile, path) -> None:
    """Seed Fig. 2 (drift field on a quarter of the cell; u_θ(r) on a log scale, Monte Carlo
    and continuum) and seed Fig. 6 (angle from r̂ to the minor principal stress)."""
    import math

    from .stress import couette_psi
    cfg, grid = result.config, result.grid
    geometry = make_geometry(cfg)
    r_in, r_out, step = geometry.inner_radius, geometry.outer_radius, geometry.step
    fig, (ax0, ax1, ax2) = plt.subplots(1, 3, figsize=(16, 5.2))

    radii = np.linspace(r_in + 0.02 * (r_out - r_in), r_out, 9)
    angles = np.linspace(0.0, math.pi / 2, 10)
    d = geometry.drift_direction(radii)
    rr, tt = np.meshgrid(radii, angles, indexing="ij")
    dr, dt = d[:, 0][:, None], d[:, 1][:, None]
    ux = dr * np.cos(tt) - dt * np.sin(tt)
    uy = dr * np.sin(tt) + dt * np.cos(tt)
    ax0.quiver(rr * np.cos(tt), rr * np.sin(tt), ux, uy, color="tab:blue", angles="xy",
               scale_units="xy", scale=1.0 / (0.6 * (r_out - r_in) / 9), width=0.004)
    arc = np.linspace(0, math.pi / 2, 100)
    for radius, label in ((r_in, "inner wall (driven)"), (r_out, "outer wall")):
        ax0.plot(radius * np.cos(arc), radius * np.sin(arc), "k-", lw=1.5 if radius == r_in else 1)
    ax0.set(aspect="equal", xlabel="x (d)", ylabel="y (d)",
            title=f"drift direction d̂, φ = {cfg.material.friction_angle:g}°")

    sem = result.fields["velocity_theta"].sem.mean(axis=1) / math.sqrt(grid.nz)
    mean = result.fields["velocity_theta"].mean.mean(axis=1)
    ok = mean > 0
    ax1.errorbar(grid.x[ok] - r_in, mean[ok], yerr=sem[ok], fmt="o", ms=3,
                 label=f"Monte Carlo ({cfg.walk.rule} rule, {cfg.walk.substeps} sub-step"
                       f"{'s' if cfg.walk.substeps > 1 else ''})")
    ax1.plot(grid.x - r_in, result.continuum["velocity_theta"][:, 0], "k-", lw=1.2,
             label="continuum")
    from .compare import compare
    analysis = compare(result).analysis
    ax1.set(yscale="log", xlabel="r − R_i (d)", ylabel="u_θ / inner-wall speed",
            xlim=(0, min(r_out - r_in, 8 * step)),
            title=f"azimuthal velocity: decay length {analysis['decay_length'] / step:.3f} L "
                  f"(continuum {analysis['continuum_decay_length'] / step:.3f} L)")
    positive = mean[ok]
    if positive.size:
        ax1.set_ylim(max(positive.min(), 1e-6), 2)
    ax1.legend(fontsize=8)

    r = np.linspace(r_in, r_out, 400)
    minor = couette_psi(r, r_in, geometry.friction_angle, geometry.rotation) + math.pi / 2
    ax2.plot(r / r_in, minor, "k-", label="MCP: angle from r̂ to minor principal stress")
    for value, name in ((math.pi / 4, "π/4"), (3 * math.pi / 4, "3π/4")):
        ax2.axhline(value, ls="--", color="tab:red", lw=1)
        ax2.text(r[-1] / r_in, value, " " + name + " (co-axial)", va="bottom", ha="right",
                 color="tab:red", fontsize=8)
    ax2.set(xlabel="r / R_i", ylabel="angle (rad)", ylim=(0, math.pi),
            title="co-axiality (seed Fig. 6)")
    ax2.legend(fontsize=8, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_linear(result: ResultFile, path) -> None:
    """Linear split-bottom cell: ln ρ(z) in the centre plane against 2z/L (seed Eq. 5); the
    density and the along-cell velocity u_y across the cell at the highest compared height."""
    geometry = make_geometry(result.config)
    grid, step = result.grid, geometry.step
    analysis = geometry.analysis(result.fields, result.continuum)
    cols = geometry.centre_columns()
    rho = result.fields["spot_density"]
    mean = rho.mean[cols].mean(axis=0)
    sem = np.sqrt((rho.sem[cols] ** 2).mean(axis=0) / len(cols))
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(12, 5))
    ok = mean > 0
    ax0.errorbar(grid.z[ok], np.log(mean[ok]), yerr=sem[ok] / mean[ok], fmt="o", ms=3,
                 label="Monte Carlo, centre plane")
    cont = result.continuum["spot_density"][cols].mean(axis=0)
    ax0.plot(grid.z, np.log(cont), "k-", lw=1, label="continuum")
    ax0.plot(grid.z, np.log(cont[-1]) + 2 * (grid.z - grid.z[-1]) / step, "r--", lw=1,
             label="slope 2/L (seed Eq. 5)")
    ax0.set(xlabel="z (d)", ylabel="ln ρ", ylim=(np.log(cont[-1]) - 2 * geometry.height / step,
                                                np.log(cont[-1]) + 1),
            title=f"centre plane: slope {analysis['slope']:.4f} ± {analysis['slope_sem']:.4f} "
                  f"per d, 2/L = {2 / step:.4f}")
    ax0.legend(fontsize=8)
    top = np.flatnonzero(grid.z <= geometry.height - geometry.exclude_walls * step)[-1]
    ax1.errorbar(grid.x, rho.mean[:, top], yerr=rho.sem[:, top], fmt="o", ms=3,
                 label="ρ, Monte Carlo")
    ax1.plot(grid.x, result.continuum["spot_density"][:, top], "k-", lw=1, label="ρ, continuum")
    uy = result.fields["velocity_y"]
    ax1.errorbar(grid.x, uy.mean[:, top], yerr=uy.sem[:, top], fmt="s", ms=3,
                 label="u_y, Monte Carlo")
    ax1.plot(grid.x, result.continuum["velocity_y"][:, top], "k--", lw=1, label="u_y, continuum")
    ax1.set(xlabel="x (d)", ylabel="density (mean 1) / velocity (d per step)",
            title=f"across the cell at z = {grid.z[top]:g} d: lateral variance "
                  f"{analysis['lateral_variance']:.2f} d², L/(2α) = "
                  f"{analysis['lateral_variance_expected']:g} d²")
def tracer_figure_paths(path) -> tuple[str, str]:
    """Where ``plot`` puts the tracer figures beside ``path``: -layers and -trajectories."""
    stem, ext = os.path.splitext(os.fspath(path))
    return f"{stem}-layers{ext or '.png'}", f"{stem}-trajectories{ext or '.png'}"


def sample_rows(n_samples: int, count: int = 4) -> list[int]:
    return sorted({int(round(k)) for k in np.linspace(0, n_samples - 1, count)})


def plot_layers(result: ResultFile, path, bands: int = 9) -> None:
    """Tracers coloured by horizontal layer of their starting height, at several sampled
    times of the first realization's drainage."""
    t, cfg = result.tracers, result.config
    samples = t["samples"]
    width, height = cfg.geometry.width, cfg.geometry.height
    layer = np.floor(samples[0, :, 1] / height * bands).astype(int) % 2
    rows = sample_rows(len(samples))
    fig, axes = plt.subplots(1, len(rows), figsize=(3.2 * len(rows), 4.6), sharey=True)
    colours = np.array(["tab:blue", "tab:orange"])
    size = max(0.5, min(8.0, 4000.0 / samples.shape[1]))
    for ax, k in zip(np.atleast_1d(axes), rows):
        ok = np.isfinite(samples[k, :, 0])
        ax.scatter(samples[k, ok, 0], samples[k, ok, 1], s=size, c=colours[layer[ok]],
                   linewidths=0)
        ax.set(xlim=(-width / 2, width / 2), ylim=(0, height), aspect="equal",
               xlabel="x (d)", title=f"{int(t['step'][k])} spots\n{int((~ok).sum())} discharged")
    np.atleast_1d(axes)[0].set_ylabel("z (d)")
    fig.suptitle("tracers coloured by starting layer (first realization)")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_trajectories(result: ResultFile, path, count: int = 60) -> None:
    """Trajectories of tracers spread over the silo (left) and the horizontal dispersion
    against distance fallen with the fit 2 b_p Δz (right)."""
    t, cfg = result.tracers, result.config
    samples = t["samples"]
    width, height = cfg.geometry.width, cfg.geometry.height
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(11, 5.2), gridspec_kw={"width_ratios": [1, 1.2]})
    pick = np.linspace(0, samples.shape[1] - 1, min(count, samples.shape[1])).astype(int)
    colours = plt.cm.viridis(np.linspace(0, 1, len(pick)))
    for colour, i in zip(colours, pick):
        ax0.plot(samples[:, i, 0], samples[:, i, 1], "-", color=colour, lw=0.8)
        ax0.plot(samples[0, i, 0], samples[0, i, 1], "o", color=colour, ms=2)
    ax0.set(xlim=(-width / 2, width / 2), ylim=(0, height), aspect="equal", xlabel="x (d)",
            ylabel="z (d)", title=f"{len(pick)} tracer trajectories (dots: start)")
    d = t["dispersion"]
    ok = d["count"] >= 20
    ax1.errorbar(d["fall"][ok], d["value"][ok], yerr=d["sem"][ok], fmt="o", ms=3,
                 label="tracers (mirror pairs), ±1 s.e.")
    if np.isfinite(t["b_p"]):
        z = np.linspace(0, t["fit_fall"], 50)
        ax1.plot(z, 2 * t["b_p"] * z, "k-",
                 label=f"2 b_p Δz fitted for Δz ≤ {t['fit_fall']:.3g} d: b_p = {t['b_p']:.3g} d, "
                       f"Pe = d/b_p = {1 / t['b_p']:.3g}")
    ax1.set(xlabel="distance fallen Δz (d)", ylabel="horizontal dispersion ⟨δx²⟩ (d²)",
            title="one tracer's horizontal dispersion (first realization)")
    ax1.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_split_bottom(result: ResultFile, path) -> None:
    """Cylindrical split-bottom cell (seed Fig. 4): ω(r) at three heights, Monte Carlo with
    standard errors, continuum and the erf fits (left); R_c(z) with the fitted width as a
    band, beside R_b(z), the split and the torque-minimisation band (right)."""
    from .shear_zone import erf_profile
    from .torque_minimization import band
    geometry = make_geometry(result.config)
    grid, step = result.grid, geometry.step
    a = geometry.analysis(result.fields, result.continuum)
    omega = result.fields["angular_velocity"]
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(12, 5))
    heights = np.array(a["height"])
    picks = sorted({int(round(k)) for k in np.linspace(0, len(heights) - 1, 3)}) \
        if len(heights) else []
    rs = geometry.split_radius
    window = np.abs(grid.x - rs) <= 6 * step
    for colour, k in zip(("tab:blue", "tab:orange", "tab:green"), picks):
        iz = int(np.argmin(np.abs(grid.z - heights[k])))
        x = grid.x[window]
        ax0.errorbar((x - rs) / step, omega.mean[window, iz], yerr=omega.sem[window, iz],
                     fmt="o", ms=3, color=colour, label=f"z = {grid.z[iz]:.3g} d")
        ax0.plot((x - rs) / step, result.continuum["angular_velocity"][window, iz], "-",
                 color=colour, lw=0.8)
        fine = np.linspace(x[0], x[-1], 400)
        ax0.plot((fine - rs) / step, erf_profile(fine, a["center"][k], a["width"][k], -1.0),
                 "--", color=colour, lw=0.8,
                 label=f"erf fit: R_c − R_s = {(a['center'][k] - rs) / step:+.3f} L, "
                       f"W = {a['width'][k] / step:.3f} L")
    ax0.set(xlabel="(r − R_s) / L", ylabel="ω = u_θ / (Ω r)",
            title="ω(r) at three heights (lines: continuum; dashed: erf fits)")
    ax0.legend(fontsize=7)
    if len(heights):
        centre, width = np.array(a["center"]), np.array(a["width"])
        ax1.fill_betweenx(heights, centre - width, centre + width, color="tab:blue", alpha=0.25,
                          label="R_c ± W (Monte Carlo)")
        ax1.errorbar(centre, heights, xerr=a["center_sem"], fmt="o", ms=3, color="tab:blue",
                     label="R_c (Monte Carlo)")
    z = np.linspace(0, geometry.height, 200)
    ax1.plot(geometry.boundary_at(z), z, "k-", lw=1, label=f"R_b(z) ('{geometry.ring_boundary}')")
    try:
        b = band(rs, geometry.height)
        ax1.plot(b.r, b.z, "r--", lw=1, label="torque minimisation (Unger et al. 2004)")
    except ValueError:
        pass
    ax1.axvline(rs, color="grey", lw=0.5)
    ax1.set(xlabel="r (d)", ylabel="z (d)", ylim=(0, geometry.height),
            xlim=(rs - max(6 * step, 0.3 * geometry.height), rs + 6 * step),
            title="shear-band centre and width against height")
    ax1.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_split_bottom_summary(analyses: list[dict], path, outer_radius: float | None = None) -> None:
    """R_c(H) and W(H) at the surface from split-bottom runs at several filling heights
    (their ``analysis`` dicts), beside torque minimisation, the empirical centre law
    (R_s − R_c)/R_s = (H/R_s)^{5/2}, and the empirical width law W ∝ H^{2/3}, which has no
    universal prefactor: it is drawn through W = 50 d at H = 0.5 R_s (the experiments' zones
    exceed 50 grains, physics notes §6)."""
    from .torque_minimization import band_center, max_open_height
    rows = sorted(analyses, key=lambda a: a["fill_height"])
    rs, step = rows[0]["split_radius"], rows[0]["step"]
    h = np.array([a["fill_height"] for a in rows]) / rs
    centre = np.array([a["surface_center"] for a in rows]) / rs
    centre_sem = np.array([a["surface_center_sem"] for a in rows]) / rs
    width = np.array([a["surface_width"] for a in rows]) / step
    width_sem = np.array([a["surface_width_sem"] for a in rows]) / step
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(12, 5))
    fine = np.linspace(0.02, min(0.999 * max_open_height(1.0), 0.7), 80)
    ax0.plot(fine, [band_center(1.0, x) for x in fine], "r-", lw=1,
             label="torque minimisation (Unger et al. 2004)")
    ax0.plot(fine, 1 - fine ** 2.5, "k--", lw=1, label="experiment: 1 − (H/R_s)^{5/2}")
    ax0.errorbar(h, centre, yerr=centre_sem, fmt="o", ms=4, label="spot model (layer approx.)")
    ax0.set(xlabel="H / R_s", ylabel="R_c(H) / R_s at the surface", ylim=(0.5, 1.05),
            title="shear-band centre")
    ax0.legend(fontsize=8)
    ax1.errorbar(h, width, yerr=width_sem, fmt="o", ms=4, label="spot model (layer approx.)")
    ax1.plot(fine, 50.0 / step * (fine / 0.5) ** (2 / 3), "k--", lw=1,
             label="experiment: W ∝ H^{2/3} (through 50 d at H = 0.5 R_s)")
    ax1.axhline(1.0, color="grey", lw=0.5)
    ax1.set(xlabel="H / R_s", ylabel="W / L at the surface", yscale="log",
            title="shear-band width: the spot model's stays of order L")
    ax1.legend(fontsize=8)
    if outer_radius:
        fig.suptitle(f"R_s = {rs:g} d, R_o = {outer_radius:g} d, L = {step:g} d")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


PLOTTERS = {"silo": plot_silo, "couette": plot_couette, "linear_split_bottom": plot_linear,
            "split_bottom": plot_split_bottom}


def plot(result: ResultFile, path) -> list[str]:
    """The geometry's figure at ``path``; with tracers also the layer and trajectory figures
    (``tracer_figure_paths``). Returns the paths written."""
    PLOTTERS[result.config.geometry.kind](result, path)
    written = [os.fspath(path)]
    if result.tracers is not None and result.config.geometry.kind == "silo":
        layers, trajectories = tracer_figure_paths(path)
        plot_layers(result, layers)
        plot_trajectories(result, trajectories)
        written += [layers, trajectories]
    return written
