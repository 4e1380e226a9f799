"""Figures from result files."""
from __future__ import annotations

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


PLOTTERS = {"silo": plot_silo}


def plot(result: ResultFile, path) -> None:
    PLOTTERS[result.config.geometry.kind](result, path)
