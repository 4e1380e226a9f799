"""The 2D flat-bottom silo (physics notes §5.1).

Walls at x = ±width/2, flat bottom at z = 0 with the orifice on it, free surface at
z = height. Spots enter uniformly across the orifice, walk up with drift d̂ = ẑ, reflect off
the walls and the bottom, and leave at the free surface. Grains flow the other way.

Units: lengths in grain diameters, time in spot steps. Spots are injected at the configured
``discharge`` per step; the grain area displaced per unit of spot displacement is taken as
one, so that u = −J and the grain discharge through every horizontal line is the configured
one (the spot free volume only rescales time).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernels
from .config import Config
from .continuum import (automatic_refinement, kinematic_velocity_z, segment_overlap,
                        solve_box_fokker_planck)
from .grid import Grid

FIELDS = {
    "spot_density": ("1/d^2", "spots per unit area, spots injected at the discharge rate"),
    "velocity_x": ("d/step", "bare grain velocity, x component, for the configured discharge"),
    "velocity_z": ("d/step", "bare grain velocity, z component, for the configured discharge"),
}


@dataclass(frozen=True)
class RealizationSums:
    """What one realization's kernel call accumulates."""
    occupancy: np.ndarray
    flux_x: np.ndarray
    flux_z: np.ndarray
    injected: int
    exited: int
    stuck: int
    steps: int


@dataclass(frozen=True)
class Silo:
    """The silo geometry; its methods are what the ensemble driver, the writer and the
    comparison use of any geometry (see ``mcspot.geometry``)."""
    FIELDS = FIELDS
    NUISANCE = "source offset (steps)"

    width: float
    height: float
    orifice_lo: float
    orifice_hi: float
    step: float
    discharge: float
    max_steps: int
    grid: Grid

    @classmethod
    def from_config(cls, cfg: Config) -> "Silo":
        g = cfg.geometry
        half = g.width / 2.0
        lo = max(-half, g.orifice_center - g.orifice_width / 2.0)
        hi = min(half, g.orifice_center + g.orifice_width / 2.0)
        return cls(g.width, g.height, lo, hi, cfg.spot.step, cfg.flow.discharge,
                   cfg.walk.max_steps, Grid.covering(-half, half, 0.0, g.height, cfg.grid.spacing))

    def describe(self) -> str:
        return (f"silo {self.width:g} x {self.height:g} d, orifice "
                f"{self.orifice_hi - self.orifice_lo:g} d, L = {self.step:g} d, seed rule")

    @property
    def x_left(self) -> float:
        return -self.width / 2.0

    @property
    def x_right(self) -> float:
        return self.width / 2.0

    def drift_field(self):
        """d̂ = ẑ everywhere, as a constant (1×1) field: (field, x0, z0, hx, hz)."""
        field = np.zeros((1, 1, 2))
        field[..., 1] = 1.0
        return field, self.x_left, 0.0, self.width, self.height

    def walk(self, rng: np.random.Generator, n_spots: int) -> RealizationSums:
        sums = np.zeros((*self.grid.shape, 3))
        field, fx0, fz0, fhx, fhz = self.drift_field()
        g = self.grid
        exited, stuck, steps = kernels.walk_box_seed_rule(
            rng, n_spots, self.step, self.x_left, self.x_right, 0.0, self.height,
            self.orifice_lo, self.orifice_hi, field, fx0, fz0, fhx, fhz,
            g.x_lo, g.z_lo, g.hx, g.hz, sums, self.max_steps)
        return RealizationSums(sums[..., 0], sums[..., 1], sums[..., 2], n_spots, exited,
                               stuck, steps)

    @staticmethod
    def counters(sums: RealizationSums) -> dict[str, int]:
        """Whole-number tallies of one realization, summed over the ensemble."""
        return {"spots": sums.injected, "spots_exited": sums.exited,
                "spots_stuck": sums.stuck, "spot_steps": sums.steps}

    def fields(self, sums: RealizationSums) -> dict[str, np.ndarray]:
        """Per-realization estimates of the FIELDS from the kernel's sums."""
        scale = self.discharge / (sums.injected * self.grid.bin_areas)
        return {"spot_density": scale * sums.occupancy,
                "velocity_x": -scale * sums.flux_x,
                "velocity_z": -scale * sums.flux_z}

    def continuum(self, refine: int = 0) -> tuple[dict[str, np.ndarray], int]:
        """Continuum FIELDS averaged over the bins, the kinematic-model u_z at bin centres,
        and the refinement used.

        The solver runs on the bins refined by ``refine`` and by twice that, and the two are
        Richardson-extrapolated (the scheme is second order, so the result is fourth order).
        """
        factor = refine or automatic_refinement(self.grid, self.step)
        coarse, fine = self._continuum_on(factor), self._continuum_on(2 * factor)
        out = {name: (4.0 * fine[name] - coarse[name]) / 3.0 for name in fine}
        gx, gz = np.meshgrid(self.grid.x, self.grid.z, indexing="ij")
        out["kinematic_velocity_z"] = self.kinematic_velocity_z(gx, gz)
        return out, factor

    def nuisance_response(self, refine: int = 0) -> dict[str, np.ndarray]:
        """∂(field)/∂δ for an effective source offset of δ steps (docs/physics.md).

        The discrete walk's first steps fix the far field only up to the source's x-variance,
        w²/12 + δ L². The continuum problem is invariant under x-translations and mirror
        walls, so widening the source by δ L² changes every field by δ (L²/2) ∂²/∂x².
        """
        factor = refine or automatic_refinement(self.grid, self.step)
        fine = self.grid.refined(2 * factor)
        out = {}
        for name, values in self._continuum_on(2 * factor, coarsen=False).items():
            # ghost cells mirrored in the walls; u_x changes sign under the mirror
            parity = -1.0 if name == "velocity_x" else 1.0
            padded = np.concatenate([parity * values[:1], values, parity * values[-1:]])
            second = (padded[2:] - 2.0 * values + padded[:-2]) / fine.hx ** 2
            out[name] = self.grid.coarsen(0.5 * self.step ** 2 * second, 2 * factor)
        return out

    def _continuum_on(self, factor: int, coarsen: bool = True) -> dict[str, np.ndarray]:
        fine = self.grid.refined(factor)
        field, fx0, fz0, fhx, fhz = self.drift_field()
        xs, zs = np.meshgrid(fine.x, fine.z, indexing="ij")
        moments = kernels.seed_rule_moment_field(field, fx0, fz0, fhx, fhz, self.step,
                                                 xs.ravel(), zs.ravel()).reshape(*fine.shape, 5)
        source = self.discharge * segment_overlap(fine.x_edges, self.orifice_lo, self.orifice_hi) \
            / (self.orifice_hi - self.orifice_lo)
        sol = solve_box_fokker_planck(fine, moments, source)
        values = {"spot_density": sol.density, "velocity_x": -sol.flux_x,
                  "velocity_z": -sol.flux_z}
        if not coarsen:
            return values
        return {name: self.grid.coarsen(v, factor) for name, v in values.items()}

    def kinematic_velocity_z(self, x, z):
        """Kinematic-model u_z with b = L/2 (Gaussian of variance 2bz = Lz)."""
        return kinematic_velocity_z(x, z, self.orifice_lo, self.orifice_hi, self.step / 2.0,
                                    self.discharge, self.x_left, self.x_right)

    def comparison_mask(self, compare) -> np.ndarray:
        """Bins whose centres lie at least ``exclude_bottom`` L above the bottom and
        ``exclude_top`` L below the absorbing free surface (``compare``: the [compare] config)."""
        z = self.grid.z
        keep = (z >= compare.exclude_bottom * self.step) & \
            (z <= self.height - compare.exclude_top * self.step)
        return np.broadcast_to(keep[None, :], self.grid.shape)

    @staticmethod
    def comparison_region(compare) -> str:
        return (f"bins with centres {compare.exclude_bottom:g} L above the bottom to "
                f"{compare.exclude_top:g} L below the free surface")

    def analysis(self, fields: dict, continuum: dict) -> dict:
        return {}
