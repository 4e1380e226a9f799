"""The slip-line nets and the spots' drift in the silo and the wedge hopper (issue 15,
docs/physics.md §9.7-9.9).

    python docs/scripts/slip_line_nets.py [--figure docs/slip_line_nets.png]

Top row, the silo of the default run (60 × 90 d) in its active Mohr-Coulomb field marched
by characteristics from the free surface (φ = 30°, φ_w = 15°); bottom row, the hopper of
runs/hopper.toml in Jenike's passive radial field. Left: the α lines (at ψ − ε, blue) and
β lines (at ψ + ε, red), drawn as the streamlines of the slip-line rule's α̂ and β̂ (each
turned along the bias b = ∇P − ρ_g g: the directions spots step along). Right: the seed
rule's unit drift d̂ ∝ (σ/P) b, the mean direction of both rules' steps, coloured by its
horizontal component (inward at the silo's walls, outward, toward the walls, in the
hopper). The tables are the walks' own (``Silo.step_table``, ``Hopper.step_table``).
"""
from __future__ import annotations

import argparse

import numpy as np

from mcspot import config
from mcspot.geometries import make_geometry
from mcspot.physics import reference
from mcspot.plotting import plt, save


def silo_fields():
    silo = make_geometry(config.load(assignments=["flow.drift=mcp", "walk.rule=slipline",
                                                  "walk.substeps=16"]))
    values, x0, z0, hx, hz = silo.step_table()
    x = x0 + hx * np.arange(values.shape[0])
    z = z0 + hz * np.arange(values.shape[1])
    drift, *_ = silo.drift_field()
    return silo, x, z, values.transpose(1, 0, 2), drift.transpose(1, 0, 2), None


def hopper_fields(points: int = 161):
    hopper = make_geometry(config.load("runs/hopper_slipline.toml"))
    values, r0, t0, hr, ht = hopper.step_table()
    drift, *_ = hopper.drift_nodes()
    half = hopper.r_out * np.sin(hopper.half_angle)
    x = np.linspace(-half, half, points)
    z = np.linspace(0.0, hopper.height, points)
    X, Z = np.meshgrid(x, z)                     # (z, x): streamplot's order
    q = Z - hopper.apex_z
    r, theta = np.hypot(X, q), np.arctan2(X, q)
    inside = (np.abs(theta) <= hopper.half_angle) & (r >= hopper.r_in) & (r <= hopper.r_out)
    rows = reference.bilinear_rows(values, r0, t0, hr, ht, r.ravel(), theta.ravel())
    d = reference.bilinear_rows(drift, r0, t0, hr, ht, r.ravel(), theta.ravel())
    rows = np.where(inside.ravel()[:, None], rows, np.nan).reshape(*X.shape, 5)
    d = np.where(inside.ravel()[:, None], d, np.nan).reshape(*X.shape, 2)
    return hopper, x, z, rows, d, inside


def panel_net(ax, x, z, rows, title):
    for k, colour, name in ((0, "tab:blue", "α"), (2, "tab:red", "β")):
        ax.streamplot(x, z, rows[..., k], rows[..., k + 1], color=colour, density=0.9,
                      linewidth=0.7, arrowsize=0.6)
        ax.plot([], [], color=colour, label=f"{name} lines")
    ax.set(xlabel="x (d)", ylabel="z (d)", aspect="equal", title=title)
    ax.legend(loc="upper right", fontsize=8)


def panel_drift(ax, fig, x, z, d, title, every: int):
    X, Z = np.meshgrid(x, z)
    image = ax.pcolormesh(x, z, d[..., 0], cmap="coolwarm", vmin=-0.6, vmax=0.6,
                          shading="nearest")
    fig.colorbar(image, ax=ax, label="d̂_x")
    s = (slice(None, None, every), slice(None, None, every))
    ax.quiver(X[s], Z[s], d[..., 0][s], d[..., 1][s], scale=30, width=0.004)
    ax.set(xlabel="x (d)", aspect="equal", title=title)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--figure", default="docs/slip_line_nets.png")
    args = p.parse_args(argv)
    fig, axes = plt.subplots(2, 2, figsize=(11, 13))
    silo, x, z, rows, d, _ = silo_fields()
    panel_net(axes[0, 0], x, z, rows, "silo, active MCP field: slip lines")
    panel_drift(axes[0, 1], fig, x, z, d, "silo: the spots' drift d̂ ∝ (σ/P) b", 3)
    hopper, x, z, rows, d, inside = hopper_fields()
    panel_net(axes[1, 0], x, z, rows, "hopper, Jenike's passive field: slip lines")
    panel_drift(axes[1, 1], fig, x, z, d, "hopper: the spots' drift d̂ ∝ (σ/P) b", 10)
    for ax in axes[1]:
        for side in (-1, 1):
            ax.plot([side * hopper.orifice_width / 2,
                     side * hopper.r_out * np.sin(hopper.half_angle)],
                    [0, hopper.apex_z + hopper.r_out * np.cos(hopper.half_angle)], "k-")
    print(f"wrote {save(fig, args.figure)}")


if __name__ == "__main__":
    main()
