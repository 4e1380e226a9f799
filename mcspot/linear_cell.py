"""The linear split-bottom cell (seed paper section 4, Eq. 5; physics notes §5.3).

A long box: walls at x = ±width/2, periodic along y (the direction in which the two halves of
the bottom slide), bottom z = 0, free surface z = height; all of them reflect spots, so the
cell is closed. The drift is the vector d(x) = (−αx, d_y(x), 1) (``kernels.linear_cell_drift``),
used as it is: ẑ in the centre plane. Not normalising it away from the centre keeps the x and
z parts a gradient field, so the steady state carries no spot flux in x or z at all:

    ρ = A exp(−α x²/L + 2 z/L),   u_y = −L d_y(x) ρ,   u_x = u_z = 0,

Gaussian in x with variance L/(2α) and, in the centre plane, seed Eq. 5. (A normalised d̂
would make d_z depend on x and drive a circulation in the x-z plane.) Like the Couette cell
the density is a layer against the surface, of thickness L/2: each spot step is taken in
``[walk] substeps`` parts, and ``compare`` fits the outer amplitude.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from . import kernels
from .config import Config
from .cells import ClosedCellSums
from .grid import Grid
from .stats import weighted_line_slope

FIELDS = {
    "spot_density": ("1", "spot density, mean 1 over the cross-section"),
    "velocity_x": ("d/step", "bare grain velocity across the cell, at unit mean spot density"),
    "velocity_y": ("d/step", "bare grain velocity along the cell"),
    "velocity_z": ("d/step", "bare grain velocity, vertical"),
}
TABLE_NODES = 8193


@dataclass(frozen=True, eq=False)
class LinearSplitBottom:
    FIELDS = FIELDS
    NUISANCE = "outer amplitude - 1"

    width: float
    height: float
    alpha: float
    shear_drift: float
    shear_width: float
    step: float
    substeps: int
    start: str
    burn_in: int
    steps: int
    grid: Grid
    exclude_walls: float

    @classmethod
    def from_config(cls, cfg: Config) -> "LinearSplitBottom":
        g, c = cfg.geometry, cfg.linear
        half = g.width / 2
        return cls(g.width, g.height, g.alpha, g.shear_drift, g.shear_width, cfg.spot.step,
                   cfg.walk.substeps, c.start, c.burn_in, c.steps,
                   Grid.covering(-half, half, 0.0, g.height, cfg.grid.spacing),
                   cfg.compare.exclude_walls)

    def describe(self) -> str:
        parts = f", {self.substeps} sub-steps" if self.substeps > 1 else ""
        return (f"linear split-bottom {self.width:g} x {self.height:g} d, alpha = {self.alpha:g}, "
                f"L = {self.step:g} d, seed rule{parts}")

    @cached_property
    def drift_table(self):
        x = np.linspace(-self.width / 2, self.width / 2, TABLE_NODES)
        return (kernels.linear_cell_table(x, self.alpha, self.shear_drift, self.shear_width),
                float(x[0]), float(x[1] - x[0]))

    def drift(self, x: np.ndarray) -> np.ndarray:
        """The tabulated drift vector at ``x`` (the nearest node, as the kernel reads it)."""
        table, x0, dx = self.drift_table
        i = np.clip(np.rint((np.asarray(x) - x0) / dx).astype(int), 0, len(table) - 1)
        return table[i]

    @cached_property
    def _profiles(self):
        """Separable continuum: ρ = f(x) g(z) from m = L d, C = L² I (kernels.seed_rule_moments)
        with zero flux in x and z; f on fine cells inside the x bins."""
        factor = max(1, math.ceil(self.grid.hx / (self.step / 200.0)))
        x = self.grid.refined(factor).x
        d = self.drift(x)
        if np.ptp(d[:, 2]) > 0:
            raise ValueError("the zero-flux solution needs d_z independent of x")
        m = np.array([kernels.seed_rule_moments(dx, dz, self.step) for dx, dz in d[:, [0, 2]]])
        rate_x = 2 * m[:, 0] / m[:, 2]                  # d ln ρ/dx = 2 m_x / C_xx
        log_f = np.concatenate([[0.0], np.cumsum(0.5 * (rate_x[1:] + rate_x[:-1]) * np.diff(x))])
        f = np.exp(log_f - log_f.max())
        rate_z = 2 * m[0, 1] / m[0, 4]                  # d ln ρ/dz = 2 m_z / C_zz = 2/L
        return x, factor, f, d, rate_z

    def continuum(self, refine: int = 0) -> tuple[dict[str, np.ndarray], int]:
        x, factor, f, d, rate_z = self._profiles
        e = self.grid.z_edges
        top = e[-1]
        g = (np.exp(rate_z * (e[1:] - top)) - np.exp(rate_z * (e[:-1] - top))) / (rate_z * np.diff(e))
        fx = f.reshape(self.grid.nx, factor).mean(axis=1)
        uy = (-self.step * d[:, 1] * f).reshape(self.grid.nx, factor).mean(axis=1)
        norm = fx.mean() * g.mean()
        rho = np.outer(fx, g) / norm
        zero = np.zeros(self.grid.shape)
        return {"spot_density": rho, "velocity_x": zero, "velocity_y": np.outer(uy, g) / norm,
                "velocity_z": zero}, factor

    def nuisance_response(self, refine: int = 0) -> dict[str, np.ndarray]:
        fields, _ = self.continuum(refine)
        return {name: fields[name] for name in ("spot_density", "velocity_y")}

    def initial_positions(self, rng: np.random.Generator, n: int):
        if self.start == "uniform":
            return (rng.uniform(-self.width / 2, self.width / 2, n),
                    rng.uniform(0.0, self.height, n))
        x, _, f, _, rate_z = self._profiles
        cdf = np.cumsum(f) / f.sum()
        xs = np.interp(rng.random(n), cdf, x)
        # z from ρ ∝ exp(rate z) on [0, H]
        u = rng.random(n)
        zs = self.height + np.log(u + (1 - u) * math.exp(-rate_z * self.height)) / rate_z
        return xs, zs

    def walk(self, rng: np.random.Generator, n_spots: int) -> ClosedCellSums:
        x, z = self.initial_positions(rng, n_spots)
        sums = np.zeros((*self.grid.shape, 4))
        table, x0, dx = self.drift_table
        g = self.grid
        steps = kernels.walk_closed_box(rng, x, z, self.burn_in, self.steps, self.substeps,
                                        self.step, g.x_lo, g.x_hi, g.z_lo, g.z_hi, table, x0, dx,
                                        g.x_lo, g.z_lo, g.hx, g.hz, sums)
        return ClosedCellSums.from_kernel(sums, n_spots, steps, self.substeps)

    @staticmethod
    def realization_scalars(sums) -> dict[str, float]:
        return {}

    @staticmethod
    def counters(sums: ClosedCellSums) -> dict[str, int]:
        return sums.counters()

    def fields(self, sums: ClosedCellSums) -> dict[str, np.ndarray]:
        scale = self.grid.nx * self.grid.nz / sums.steps        # mean density 1, equal bins
        return {"spot_density": scale * sums.occupancy,
                "velocity_x": -scale * sums.flux[..., 0],
                "velocity_y": -scale * sums.flux[..., 1],
                "velocity_z": -scale * sums.flux[..., 2]}

    def comparison_mask(self, compare, field: str = "") -> np.ndarray:
        """Bins whose centres lie at least ``exclude_walls`` L from the surface, where the
        density sits (the wall layer the continuum does not resolve)."""
        keep = self.grid.z <= self.height - compare.exclude_walls * self.step
        return np.broadcast_to(keep[None, :], self.grid.shape)

    @staticmethod
    def comparison_region(compare) -> str:
        return f"bins with centres at least {compare.exclude_walls:g} L below the surface"

    def centre_columns(self) -> np.ndarray:
        """The one or two columns of bins nearest the centre plane x = 0."""
        distance = np.abs(self.grid.x)
        return np.flatnonzero(distance <= distance.min() + 1e-9)

    def analysis(self, fields: dict, continuum: dict) -> dict:
        """Centre-plane slope of ln ρ(z) against 2/L (seed Eq. 5), fitted below the wall layer
        over the bins measured to 10 % or better; the lateral variance of ρ at the highest such
        height against L/(2α); the density ratio over the filling height."""
        cols = self.centre_columns()
        rho = fields["spot_density"]
        mean = rho.mean[cols].mean(axis=0)
        sem = np.sqrt((rho.sem[cols] ** 2).mean(axis=0) / len(cols))
        z = self.grid.z
        exclude_walls = self.exclude_walls
        rows = (z <= self.height - exclude_walls * self.step) & (mean > 0) & (sem > 0)
        rows &= sem < 0.1 * np.where(mean > 0, mean, np.inf)
        out = {"slope_expected": 2.0 / self.step, "step": self.step,
               "density_ratio_continuum": math.exp(2 * self.height / self.step),
               "lateral_variance_expected": self.step / (2 * self.alpha)}
        if rows.sum() >= 2:
            slope, se = weighted_line_slope(z[rows], np.log(mean[rows]), sem[rows] / mean[rows])
            out.update(slope=slope, slope_sem=se, slope_range=[float(z[rows].min()),
                                                                float(z[rows].max())])
        else:
            out.update(slope=float("nan"), slope_sem=float("nan"), slope_range=[])
        x = self.grid.x
        top = np.flatnonzero(z <= self.height - exclude_walls * self.step)[-1]
        profile, cont = rho.mean[:, top], continuum["spot_density"][:, top]
        sheppard = self.grid.hx ** 2 / 12
        out["lateral_variance"] = float((x * x * profile).sum() / profile.sum() - sheppard)
        out["lateral_variance_continuum"] = float((x * x * cont).sum() / cont.sum() - sheppard)
        return out
