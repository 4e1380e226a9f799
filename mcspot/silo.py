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

from . import kernels, tracers as tr
from .config import Config
from .continuum import (automatic_refinement, kinematic_velocity_z, segment_overlap,
                        solve_box_fokker_planck)
from .grid import Grid
from .tracers import TracerRun, TracerSetup

FIELDS = {
    "spot_density": ("1/d^2", "spots per unit area, spots injected at the discharge rate"),
    "velocity_x": ("d/step", "bare grain velocity, x component, for the configured discharge"),
    "velocity_z": ("d/step", "bare grain velocity, z component, for the configured discharge"),
}
TRACER_FIELDS = {
    "tracer_velocity_x": ("d/step", "tracer velocity, x component, in the units of velocity_x "
                          "(so: velocity_x smoothed by the normalised influence function)"),
    "tracer_velocity_z": ("d/step", "tracer velocity, z component, in the units of velocity_z"),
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
    tracers: TracerRun | None = None

    def counters(self) -> dict[str, int]:
        """Whole-number tallies of the realization, summed over the ensemble."""
        out = {"spots": self.injected, "spots_exited": self.exited,
               "spots_stuck": self.stuck, "spot_steps": self.steps}
        if self.tracers is not None:
            t = self.tracers
            out.update(tracers=len(t.exit_step), tracers_discharged=int((t.exit_step >= 0).sum()),
                       tracer_updates=t.updates)
        return out


@dataclass(frozen=True)
class Silo:
    """The silo geometry; its methods are what the ensemble driver, the writer and the
    comparison use of any geometry (see ``mcspot.geometry``)."""
    NUISANCE = "source offset (steps)"

    width: float
    height: float
    orifice_lo: float
    orifice_hi: float
    step: float
    discharge: float
    max_steps: int
    grid: Grid
    tracers: TracerSetup | None = None

    @property
    def FIELDS(self) -> dict:
        return {**FIELDS, **TRACER_FIELDS} if self.tracers else FIELDS

    @classmethod
    def from_config(cls, cfg: Config) -> "Silo":
        g = cfg.geometry
        half = g.width / 2.0
        lo = max(-half, g.orifice_center - g.orifice_width / 2.0)
        hi = min(half, g.orifice_center + g.orifice_width / 2.0)
        setup = TracerSetup.from_config(cfg, g.width * g.height)
        return cls(g.width, g.height, lo, hi, cfg.spot.step, cfg.flow.discharge,
                   cfg.walk.max_steps, Grid.covering(-half, half, 0.0, g.height, cfg.grid.spacing),
                   setup)

    def describe(self) -> str:
        text = (f"silo {self.width:g} x {self.height:g} d, orifice "
                f"{self.orifice_hi - self.orifice_lo:g} d, L = {self.step:g} d, seed rule")
        return text + (f"; {self.tracers.describe()}" if self.tracers else "")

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
        state, cells, influence, tsums, samples, interval = self._tracer_state(rng, n_spots)
        exited, stuck, steps, updates = kernels.walk_box(
            rng, n_spots, self.step, self.x_left, self.x_right, 0.0, self.height,
            self.orifice_lo, self.orifice_hi, field, fx0, fz0, fhx, fhz,
            g.x_lo, g.z_lo, g.hx, g.hz, sums, self.max_steps,
            state, cells, influence, tsums, samples, interval)
        run = TracerRun(samples, state[2], tsums, updates) if self.tracers else None
        return RealizationSums(sums[..., 0], sums[..., 1], sums[..., 2], n_spots, exited,
                               stuck, steps, run)

    def _tracer_state(self, rng, n_spots):
        """The kernel's tracer arguments (``tracers.no_tracers()`` when there are none)."""
        t = self.tracers
        if not t:
            return tr.no_tracers(bin_anchors=True)
        tx, tz = tr.initial_positions(rng, t.count, t.initial, self.x_left, self.x_right,
                                      self.height)
        return tr.tracer_arguments(t, tx, tz, (self.x_left, self.x_right, 0.0, self.height),
                                   self.grid.shape, n_spots, bin_anchors=True)

    def fields(self, sums: RealizationSums) -> dict[str, np.ndarray]:
        """Per-realization estimates of the FIELDS from the kernel's sums."""
        scale = self.discharge / (sums.injected * self.grid.bin_areas)
        out = {"spot_density": scale * sums.occupancy,
               "velocity_x": -scale * sums.flux_x,
               "velocity_z": -scale * sums.flux_z}
        if sums.tracers is not None:
            factor = self.tracers.influence.velocity_factor(
                self.discharge / sums.injected, self.tracer_counts(sums.tracers.samples))
            out["tracer_velocity_x"] = factor * sums.tracers.flux[..., 0]
            out["tracer_velocity_z"] = factor * sums.tracers.flux[..., 1]
        return out

    def tracer_counts(self, samples: np.ndarray) -> np.ndarray:
        """Tracers per bin, averaged over the samples but the last (one before every
        ``sample_interval`` spots: the time average of the tracers that moved)."""
        g = self.grid
        inside = samples[:-1] if len(samples) > 1 else samples
        x, z = inside[..., 0].ravel(), inside[..., 1].ravel()
        ok = np.isfinite(x)
        counts, _, _ = np.histogram2d(x[ok], z[ok], bins=(g.x_edges, g.z_edges))
        return counts / len(inside)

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
            parity = -1.0 if name.endswith("velocity_x") else 1.0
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
        if self.tracers:
            stencil = self.tracers.influence.normalised_stencil(fine.hx, fine.hz)
            values["tracer_velocity_x"] = tr.smooth(values["velocity_x"], stencil)
            values["tracer_velocity_z"] = tr.smooth(values["velocity_z"], stencil)
        if not coarsen:
            return values
        return {name: self.grid.coarsen(v, factor) for name, v in values.items()}

    def kinematic_velocity_z(self, x, z):
        """Kinematic-model u_z with b = L/2 (Gaussian of variance 2bz = Lz)."""
        return kinematic_velocity_z(x, z, self.orifice_lo, self.orifice_hi, self.step / 2.0,
                                    self.discharge, self.x_left, self.x_right)

    def comparison_mask(self, compare, field: str = "") -> np.ndarray:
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

    def dispersion(self, samples: np.ndarray):
        """One realization's horizontal dispersion against distance fallen, from mirror
        pairs (none without a centred orifice or with random starts), and its fit b_p:
        (fall, value, sem, count, b_p, b_p_sem)."""
        t = self.tracers
        centre = 0.5 * (self.orifice_lo + self.orifice_hi)
        if abs(centre) > 1e-12:         # the mirror pairs need a symmetric silo
            pair = np.full(samples.shape[1], -1, dtype=np.int64)
        else:
            pair = tr.mirror_pairs(samples[0, :, 0], samples[0, :, 1], 0.0,
                                   2.0 * t.influence.radius)
        fall, value, sem, count = tr.msd_against_fall(samples, pair,
                                                      np.arange(0.0, self.height + 1.0, 1.0))
        b_p, b_p_sem = tr.diffusion_length(fall, value, sem, count, tr.FIT_FALL * self.height)
        return fall, value, sem, count, b_p, b_p_sem

    def realization_scalars(self, sums: RealizationSums) -> dict[str, float]:
        """Per-realization numbers kept for every realization: b_p, where tracers give it."""
        if sums.tracers is None:
            return {}
        return {"b_p": float(self.dispersion(sums.tracers.samples)[4])}

    def tracer_summary(self, run: TracerRun, b_p_values=()) -> dict:
        """What the result file keeps of the first realization's tracers: trajectories,
        discharge steps, and the horizontal dispersion against distance fallen; b_p is the
        mean of the per-realization values ``b_p_values`` with its standard error over
        realizations where at least two are finite, else the first realization's fit with
        its (optimistic) error."""
        t = self.tracers
        step = np.arange(run.samples.shape[0], dtype=np.int64) * t.sample_interval
        fall, value, sem, count, first, first_sem = self.dispersion(run.samples)
        b_p, b_p_sem, n = tr.mean_over_realizations(b_p_values, first, first_sem)
        return {"samples": run.samples, "exit_step": run.exit_step, "step": step,
                "time": step / self.discharge, "edges": [self.width, self.height],
                "origin": [self.x_left, 0.0],
                "dispersion": {"fall": fall, "value": value, "sem": sem, "count": count},
                "b_p": b_p, "b_p_sem": b_p_sem, "b_p_realizations": n,
                "b_p_first_realization": first, "b_p_first_realization_sem": first_sem,
                "fit_fall": tr.FIT_FALL * self.height}
