"""The 2D flat-bottom silo (physics notes §5.1).

Walls at x = ±width/2, flat bottom at z = 0 with the orifice on it, free surface at
z = height. Spots enter uniformly across the orifice, walk up with drift d̂ = ẑ, reflect off
the walls and the bottom, and leave at the free surface. Grains flow the other way.
``[flow] drift = "mcp"`` replaces d̂ = ẑ by the seed rule's d̂ ∝ (σ/P) b from the silo's
Mohr-Coulomb field marched by characteristics, active state, b = ∇P − ρ_g g
(docs/physics.md §9.7); the walk and the continuum read the same node field. In that field
``[walk] rule = "slipline"`` walks the stochastic flow rule along the slip lines, and
either rule can be walked in parts of a step (``[walk] substeps``, §9.9).

Units: lengths in grain diameters, time in spot steps. Spots are injected at the configured
``discharge`` per step; the grain area displaced per unit of spot displacement is taken as
one, so that u = −J and the grain discharge through every horizontal line is the configured
one (the spot free volume only rescales time).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import kernels, registry
from ..kernels import walk_box_rule
from ..config import Config, ConfigError, Setting, fmt, one_of, positive
from ..physics import characteristics as chars, reference, tracers as tr
from ..physics.continuum import (automatic_refinement, kinematic_velocity_z, segment_overlap,
                                 solve_box_fokker_planck)
from ..physics.grid import Grid
from ..physics.tracers import TracerRun, TracerSetup
from ..physics.stress import StressField, bias_direction, slip_angle
from ..plotting import LogNorm, beside, plt, profile_rows, sample_rows, save
from .base import (FRICTION_ANGLE, TRACER_SETTINGS, BenchTracers, BenchWalk, Geometry,
                   NuisanceBound, check_backward_fraction, check_box, box_face_sums,
                   check_tracers)

DRIFTS = ("vertical", "mcp")
RULES = {"seed": kernels.SEED_RULE, "slipline": kernels.SLIPLINE_RULE}
_drift_rule, _drift_text = one_of(*DRIFTS)
_state_rule, _state_text = one_of(*chars.STATES)
# the MCP march: intervals along each half-level (docs/physics.md §9.4: the wall stress
# converges from n = 20 on)
MCP_NODES = 40

# the slip-line walk's parts per step at least: with n parts the vertical step variance is
# (1 − 1/n) of a whole step's second moment, so the continuum's cells stay at Péclet < 1
SLIPLINE_MIN_SUBSTEPS = 4

# the largest |δ| the bottom layer accounts for: 25 % above the largest measured, 0.0258
SOURCE_OFFSET_BOUND = 0.033

FIELDS = {
    "spot_density": ("1/d^2", "spots per unit area, spots injected at the discharge rate"),
    "velocity_x": ("d/step", "bare grain velocity, x component, for the configured discharge"),
    "velocity_z": ("d/step", "bare grain velocity, z component, for the configured discharge"),
}
FACE_FIELDS = {
    "face_velocity_x": ("d/step", "bare grain velocity normal to the x faces of the bins "
                        "(the walls included: 0), from the spots' signed crossings", "x"),
    "face_velocity_z": ("d/step", "bare grain velocity normal to the z faces of the bins "
                        "(bottom: the orifice's discharge; top: the free surface's), from "
                        "the spots' signed crossings", "z"),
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
    # signed face crossings (axis name -> face array, ``Geometry.face_shape``): the
    # injections are crossings into the bottom row through its bottom faces, the exits
    # crossings of the top faces; ``content_change``: the spots left inside per bin (the
    # stuck ones; none at the start), so that the net crossings out of every bin plus
    # ``content_change`` are 0
    crossings: dict | None = None
    content_change: np.ndarray | None = None
    walk_parts: int | None = None       # a walk in parts (``Silo.in_parts``)

    def counters(self) -> dict[str, int]:
        """Whole-number tallies of the realization, summed over the ensemble."""
        out = {"spots": self.injected, "spots_exited": self.exited,
               "spots_stuck": self.stuck, "spot_steps": self.steps}
        if self.walk_parts is not None:
            out["walk_parts"] = self.walk_parts
        if self.tracers is not None:
            t = self.tracers
            out.update(tracers=len(t.exit_step), tracers_discharged=int((t.exit_step >= 0).sum()),
                       tracer_updates=t.updates)
        return out


@registry.register(default=True)
@dataclass(frozen=True)
class Silo(Geometry):
    """The silo geometry, the built-in default run; its methods are what the ensemble
    driver, the writer and the comparison use of any geometry (``geometries.base``)."""
    kind = "silo"
    NUISANCE = "source offset (steps)"
    BARE_FIELDS = FIELDS
    TRACER_FIELDS = TRACER_FIELDS
    SETTINGS = {
        "geometry": {
            "width": Setting(60.0, float, "a width > 0 (grain diameters)", positive),
            "height": Setting(90.0, float, "a height > 0 (grain diameters)", positive),
            "orifice_width": Setting(6.0, float, "an orifice width > 0 (grain diameters)",
                                     positive),
            "orifice_center": Setting(0.0, float, "a finite position", math.isfinite),
        },
        "flow": {"discharge": Setting(1.0, float, "a grain discharge > 0 (grain areas per "
                                      "step)", positive),
                 "face_tally": Setting(False, bool, "true or false (tally the spots' face "
                                       "crossings: the face fields, exact continuity; about "
                                       "6x the walk time)"),
                 "drift": Setting("vertical", str, "'vertical' (d = z-hat, the kinematic "
                                  "model) or 'mcp' (d ∝ (σ/P) b from the Mohr-Coulomb field "
                                  "marched by characteristics, docs/physics.md §9.7)",
                                  _drift_rule)},
        "material": {
            **FRICTION_ANGLE,
            "wall_friction_angle": Setting(15.0, float, "an angle in [0, friction_angle] "
                                           "degrees", lambda v: 0 <= v < 90),
            "state": Setting("active", str, _state_text + " (the Mohr-Coulomb state of "
                             "[flow] drift = 'mcp'; docs/physics.md §9.7)", _state_rule),
        },
        **TRACER_SETTINGS,
        "compare": {
            "exclude_bottom": Setting(5.0, float, "a distance >= 0 (in units of L)",
                                      lambda v: v >= 0),
            "exclude_top": Setting(4.0, float, "a distance >= 0 (in units of L)",
                                   lambda v: v >= 0),
        },
    }
    # the built-in run at a few seconds (mcspot run --quick; runs/silo.toml has the same)
    SMOKE = {"run": {"realizations": 6, "spots": 10000}}

    width: float
    height: float
    orifice_lo: float
    orifice_hi: float
    step: float
    discharge: float
    max_steps: int
    grid: Grid
    tracers: TracerSetup | None = None
    face_tally: bool = False
    drift: str = "vertical"
    friction_angle: float = math.radians(30.0)          # radians
    wall_friction_angle: float = math.radians(15.0)     # radians
    state: str = "active"
    rule: str = "seed"
    backward: float = 0.0           # the slip-line rule's backward fraction
    substeps: int = 1

    @property
    def FACE_FIELDS(self) -> dict[str, tuple[str, str, str]]:
        """The face fields, where ``[flow] face_tally`` asks for them: here the midpoint
        credit is the velocity the continuum describes (``fields``), and the tally costs
        about five times the walk (benchmarks/results/flux_efficiency_box.txt)."""
        return FACE_FIELDS if self.face_tally else {}

    @classmethod
    def check(cls, c: Config) -> None:
        g = c.geometry
        half = g.width / 2.0
        if g.orifice_width > g.width:
            raise ConfigError(f"[geometry] orifice_width = {fmt(g.orifice_width)}: must not "
                              f"exceed [geometry] width = {fmt(g.width)}")
        lo, hi = g.orifice_center - g.orifice_width / 2, g.orifice_center + g.orifice_width / 2
        if lo < -half - 1e-12 or hi > half + 1e-12:
            raise ConfigError(f"[geometry] orifice_center = {fmt(g.orifice_center)}: the "
                              f"orifice [{lo:g}, {hi:g}] must lie between the walls at "
                              f"x = ±{half:g}")
        m = c.material
        if m.wall_friction_angle > m.friction_angle:
            raise ConfigError(f"[material] wall_friction_angle = {fmt(m.wall_friction_angle)}: "
                              f"must not exceed [material] friction_angle = "
                              f"{fmt(m.friction_angle)} (a rougher wall shears the material "
                              f"instead)")
        if c.flow.drift == "mcp" and m.state == "passive":
            raise ConfigError("[material] state = 'passive' with [flow] drift = 'mcp': the "
                              "passive field's bias b = grad P - rho g points down under the "
                              "free surface (its P grows faster than the weight), so the spots "
                              "sink there and stop at max_steps (docs/physics.md §9.7); "
                              "allowed with 'mcp': 'active'")
        check_box(c)
        if c.walk.rule not in ("seed", "slipline"):
            raise ConfigError(f"[walk] rule = {fmt(c.walk.rule)}: allowed for kind 'silo': "
                              f"'seed', or 'slipline' with [flow] drift = 'mcp'")
        if c.walk.rule == "slipline" and c.flow.drift != "mcp":
            raise ConfigError("[walk] rule = 'slipline': the slip-line rule walks along "
                              "the slip lines of a stress field; set [flow] drift = "
                              "'mcp' (the silo's Mohr-Coulomb field)")
        if c.walk.rule == "seed" and c.walk.substeps != 1 and c.flow.drift != "mcp":
            raise ConfigError(f"[walk] substeps = {c.walk.substeps}: the silo's seed-rule walk "
                              f"with [flow] drift = 'vertical' takes whole steps; allowed: 1 "
                              f"(parts of a step: with drift 'mcp')")
        if (c.walk.rule == "slipline" or c.walk.substeps != 1) and (
                c.tracers.count or c.tracers.packing_fraction or c.flow.face_tally):
            raise ConfigError(f"[walk] rule = {c.walk.rule!r}, substeps = {c.walk.substeps}: "
                              f"the silo's walk in parts has no tracers and no face tally "
                              f"yet; set [tracers] count = 0, packing_fraction = 0 and [flow] "
                              f"face_tally = false")
        check_backward_fraction(c)
        if c.walk.rule == "slipline" and c.walk.substeps < SLIPLINE_MIN_SUBSTEPS:
            raise ConfigError(f"[walk] substeps = {c.walk.substeps}: the silo's slip-line walk "
                              f"needs at least {SLIPLINE_MIN_SUBSTEPS} parts per step (in whole "
                              f"steps the rule rises by the same height at every step where "
                              f"the slip lines are uniform, so the continuum has no vertical "
                              f"diffusion there; docs/physics.md §9.9)")
        check_tracers(c, g.width * g.height, f"{g.width:g} x {g.height:g} d silo",
                      "half the smaller of width and height", min(g.width, g.height) / 2)

    @classmethod
    def from_config(cls, cfg: Config) -> "Silo":
        g = cfg.geometry
        half = g.width / 2.0
        lo = max(-half, g.orifice_center - g.orifice_width / 2.0)
        hi = min(half, g.orifice_center + g.orifice_width / 2.0)
        setup = TracerSetup.from_config(cfg, g.width * g.height)
        return cls(g.width, g.height, lo, hi, cfg.spot.step, cfg.flow.discharge,
                   cfg.walk.max_steps, Grid.covering(-half, half, 0.0, g.height, cfg.grid.spacing),
                   setup, cfg.flow.face_tally, cfg.flow.drift,
                   math.radians(cfg.material.friction_angle),
                   math.radians(cfg.material.wall_friction_angle), cfg.material.state,
                   cfg.walk.rule, cfg.walk.backward_fraction, cfg.walk.substeps)

    @classmethod
    def continuum_cells(cls, cfg, geometry) -> int:
        """The solver runs on the bins refined by f and by 2f (and 2f for the response)."""
        f = cfg.continuum.refine or automatic_refinement(geometry.grid, cfg.spot.step)
        return math.prod(geometry.grid.shape) * 5 * f * f

    @classmethod
    def steps_per_spot(cls, cfg) -> float:
        """A spot rises through the height at about half a step per step, or is stopped."""
        return min(cfg.walk.max_steps, math.ceil(2 * cfg.geometry.height / cfg.spot.step))

    def describe(self) -> str:
        rule = "seed rule" if self.rule == "seed" else "slip-line rule"
        if self.substeps > 1:
            rule += f" in {self.substeps} parts"
        text = (f"silo {self.width:g} x {self.height:g} d, orifice "
                f"{self.orifice_hi - self.orifice_lo:g} d, L = {self.step:g} d, {rule}")
        if self.drift == "mcp":
            text += (f", MCP drift ({self.state}, phi = {math.degrees(self.friction_angle):g}"
                     f" deg, phi_w = {math.degrees(self.wall_friction_angle):g} deg)")
        return text + (f"; {self.tracers.describe()}" if self.tracers else "")

    @property
    def x_left(self) -> float:
        return -self.width / 2.0

    @property
    def x_right(self) -> float:
        return self.width / 2.0

    def drift_field(self):
        """The drift d̂ on nodes, (field, x0, z0, hx, hz), as ``kernels.DriftField`` reads
        it: with ``[flow] drift = 'vertical'`` d̂ = ẑ everywhere, a constant (1×1) field;
        with ``'mcp'`` the Mohr-Coulomb drift on the bins' corners (``mcp_drift_nodes``)."""
        if self.drift == "mcp":
            return _mcp_drift_cached(self.width, self.height, self.grid.hx, self.grid.hz,
                                     self.friction_angle, self.wall_friction_angle,
                                     self.state)
        field = np.zeros((1, 1, 2))
        field[..., 1] = 1.0
        return field, self.x_left, 0.0, self.width, self.height

    def stress_field(self) -> chars.CharacteristicField:
        """The silo's Mohr-Coulomb field marched by characteristics (docs/physics.md §9):
        free surface at the top, walls of friction φ_w, the configured state."""
        return _march(self.width, self.height, self.friction_angle, self.wall_friction_angle,
                      self.state)

    def walk(self, rng: np.random.Generator, n_spots: int,
             tally: bool | None = None) -> RealizationSums:
        """One realization's sums; ``tally`` (default ``face_tally``) adds the face
        crossings."""
        tally = self.face_tally if tally is None else tally
        sums = np.zeros((*self.grid.shape, 3))
        if self.in_parts:
            return self._walk_table(rng, n_spots, sums)
        field, fx0, fz0, fhx, fhz = self.drift_field()
        g = self.grid
        shapes = ((g.nx + 1, g.nz), (g.nx, g.nz + 1), g.shape)     # x faces, z faces, bins
        faces = tuple(np.zeros(shape if tally else (0, 0)) for shape in shapes)
        state, cells, influence, tsums, samples, interval = self._tracer_state(rng, n_spots)
        exited, stuck, steps, updates = kernels.walk_box(
            rng, n_spots, self.step,
            kernels.SiloBox(self.x_left, self.x_right, 0.0, self.height, self.orifice_lo,
                            self.orifice_hi),
            kernels.DriftField(field, fx0, fz0, fhx, fhz), kernels.Bins(g.x_lo, g.z_lo, g.hx, g.hz),
            sums, faces, self.max_steps,
            kernels.TracerArgs(state, cells, influence, tsums, samples, interval))
        run = TracerRun(samples, state[2], tsums, updates) if self.tracers else None
        return RealizationSums(sums[..., 0], sums[..., 1], sums[..., 2], n_spots, exited,
                               stuck, steps, run, *box_face_sums(faces, tally))

    @property
    def in_parts(self) -> bool:
        """Walked from a table of step parameters (``walk_box_rule``): the slip-line rule,
        or the seed rule in parts of a step."""
        return self.rule == "slipline" or self.substeps > 1

    def _walk_table(self, rng, n_spots, sums) -> RealizationSums:
        """Either rule in the Mohr-Coulomb field from the step table, in parts (no tracers,
        no face tally: ``check``)."""
        g = self.grid
        exited, stuck, parts = walk_box_rule.walk_box_table(
            rng, n_spots, self.step, self.backward, self.substeps, RULES[self.rule],
            kernels.SiloBox(self.x_left, self.x_right, 0.0, self.height, self.orifice_lo,
                            self.orifice_hi),
            self.step_table(), kernels.Bins(g.x_lo, g.z_lo, g.hx, g.hz), sums, self.max_steps)
        return RealizationSums(sums[..., 0], sums[..., 1], sums[..., 2], n_spots, exited,
                               stuck, parts // self.substeps, walk_parts=parts)

    def step_table(self):
        """The rule's step parameters on the MCP drift's nodes, as ``walk_box_rule`` reads
        them: (values, x0, z0, hx, hz): the slip-line rule's (``mcp_slipline_table``) or
        the seed rule's (d_x, d_z, 0, 0, 0) from ``drift_field``."""
        if self.rule == "seed":
            field, x0, z0, hx, hz = self.drift_field()
            values = np.zeros((*field.shape[:2], 5))
            values[..., :2] = field
            return values, x0, z0, hx, hz
        return _mcp_table_cached(self.width, self.height, self.grid.hx, self.grid.hz,
                                 self.friction_angle, self.wall_friction_angle, self.state)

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
        g = self.grid
        scale = self.discharge / (sums.injected * g.bin_areas)
        rate = self.discharge / sums.injected
        # the cell-centred velocity stays the midpoint credit: the Fokker-Planck flux of the
        # midpoint density, as the continuum has it; the face tally's bin means are the
        # paths' current, which differs from it at O(L³ ∂²ρ), resolved from ~4 M spots on
        # (docs/physics.md §2); the faces: u = −J, crossings per unit face length
        out = {"spot_density": scale * sums.occupancy,
               "velocity_x": -scale * sums.flux_x,
               "velocity_z": -scale * sums.flux_z}
        if sums.crossings is not None:
            out["face_velocity_x"] = -rate / g.hz * sums.crossings["x"]
            out["face_velocity_z"] = -rate / g.hx * sums.crossings["z"]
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
        xs, zs = np.meshgrid(fine.x, fine.z, indexing="ij")
        if self.in_parts:
            moments = walk_box_rule.table_moment_field(
                *self.step_table(), RULES[self.rule], self.step, self.backward,
                self.substeps, xs.ravel(), zs.ravel()).reshape(*fine.shape, 5)
        else:
            field, fx0, fz0, fhx, fhz = self.drift_field()
            moments = kernels.seed_rule_moment_field(field, fx0, fz0, fhx, fhz, self.step,
                                                     xs.ravel(),
                                                     zs.ravel()).reshape(*fine.shape, 5)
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

    def nuisance_bound(self) -> NuisanceBound:
        """|δ| ≤ 0.033 steps: 25 % above the largest source offset measured (0.0258; L 2-4,
        orifice 3-12 d, bins 2-3 d: docs/physics.md §5, docs/scripts/nuisance_series.py)."""
        return NuisanceBound(SOURCE_OFFSET_BOUND, "the bottom layer's extra source variance, "
                             "measured (docs/physics.md §5)")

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

    def figure(self, result, path) -> list[str]:
        """The silo figure: velocity field (left) and u_z(x) at several heights (right): Monte Carlo with
        standard errors, continuum solution, kinematic-model Gaussian of variance 2bz, b = L/2;
        with tracers also the layer and trajectory figures (``beside`` it)."""
        grid, geometry = result.grid, self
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
        written = [save(fig, path)]
        if result.tracers is not None:
            written += [self.layers_figure(result, beside(path, "layers")),
                        self.trajectories_figure(result, beside(path, "trajectories"))]
        return written

    def layers_figure(self, result, path, bands: int = 9) -> str:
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
        return save(fig, path)

    def trajectories_figure(self, result, path, count: int = 60) -> str:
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
        return save(fig, path)

    def bench_walks(self) -> list[BenchWalk]:
        mcp = ("flow.drift=mcp",)
        return [BenchWalk("seed", (), 1.0, _numpy_walk, _draws),
                BenchWalk("seed", mcp, 1.0, _numpy_walk, _draws, "MCP field"),
                BenchWalk("slipline", (*mcp, "walk.substeps=16"), 0.1, _numpy_table_walk,
                          _draws_slipline, "MCP field, 16 parts per step")]

    def bench_tracers(self) -> BenchTracers:
        # the default silo full of tracer grains; the bench's 4000 spots drain a seventh
        return BenchTracers(("tracers.packing_fraction=0.8", "run.spots=100000",
                             "tracers.sample_interval=1000"), _numpy_tracer_walk)


_CACHE: dict = {}


def _march(width, height, phi, phi_w, state) -> chars.CharacteristicField:
    key = ("march", width, height, phi, phi_w, state)
    if key not in _CACHE:
        material = chars.Material(phi, phi_w, state)
        _CACHE[key] = chars.march(chars.SiloDomain(width / 2.0, height, 0.0), material,
                                  n=MCP_NODES)
    return _CACHE[key]


def _mcp_drift_cached(width, height, hx, hz, phi, phi_w, state):
    key = ("drift", width, height, hx, hz, phi, phi_w, state)
    if key not in _CACHE:
        _CACHE[key] = mcp_drift_nodes(_march(width, height, phi, phi_w, state), width, height,
                                      hx, hz)
    return _CACHE[key]


def _mcp_table_cached(width, height, hx, hz, phi, phi_w, state):
    key = ("table", width, height, hx, hz, phi, phi_w, state)
    if key not in _CACHE:
        _CACHE[key] = mcp_slipline_table(_march(width, height, phi, phi_w, state), width,
                                         height, hx, hz)
    return _CACHE[key]


def _mcp_nodes(field: chars.CharacteristicField, width: float, height: float, hx: float,
               hz: float):
    """ψ and the bias b = ∇P + γ ẑ on nodes covering the silo at spacings close to
    (hx, hz): (ψ, b, x0, z0, dx, dz) (``mcp_drift_nodes``)."""
    nx = max(2, round(width / hx)) + 1
    nz = max(2, round(height / hz)) + 1
    dx, dz = width / (nx - 1), height / (nz - 1)
    grid = Grid(-width / 2 - dx / 2, width / 2 + dx / 2, -dz / 2, height + dz / 2, nx, nz)
    xs, zs = np.meshgrid(grid.x, grid.z, indexing="ij")
    pressure, psi = field.sample(xs, zs)
    if not (np.all(np.isfinite(pressure)) and np.all(np.isfinite(psi))):
        raise ValueError("the marched field does not cover the silo's nodes")
    stress = StressField(grid, field.material.friction_angle, pressure, psi)
    return psi, bias_direction(stress, (0.0, -field.material.gamma)), -width / 2, 0.0, dx, dz


def mcp_slipline_table(field: chars.CharacteristicField, width: float, height: float,
                       hx: float, hz: float):
    """The slip-line rule's step parameters (α̂, β̂ turned along the bias, p_α:
    ``kernels.slipline_choice``) on the nodes of ``mcp_drift_nodes``, as (values, x0, z0,
    hx, hz)."""
    psi, bias, x0, z0, dx, dz = _mcp_nodes(field, width, height, hx, hz)
    eps = slip_angle(field.material.friction_angle)
    out = np.empty((*psi.shape, 5))
    for i in range(psi.shape[0]):
        for j in range(psi.shape[1]):
            out[i, j] = kernels.slipline_choice(psi[i, j], eps, bias[i, j, 0], bias[i, j, 1])
    return out, x0, z0, dx, dz


def mcp_drift_nodes(field: chars.CharacteristicField, width: float, height: float,
                    hx: float, hz: float):
    """The seed-rule drift d̂ ∝ (σ/P) b of a marched Mohr-Coulomb field on nodes covering
    the silo at spacings close to (hx, hz), as (field, x0, z0, hx, hz).

    b = ∇P − ρ_g g = ∇P + γ ẑ (z up, g = −g ẑ): minus the force on a fluidised region
    (``stress.bias_direction``), so spots go against the grains (docs/physics.md §9.7).
    ∇P by central differences on the nodes (one-sided at the walls, the bottom and the
    top). The march runs to the bottom (z = 0), so every node has a field: the bottom and
    the orifice are not imposed on it (the march cannot; §9.6, §9.7)."""
    psi, bias, x0, z0, dx, dz = _mcp_nodes(field, width, height, hx, hz)
    nx, nz = psi.shape
    s = field.material.sin_phi
    out = np.empty((nx, nz, 2))
    for i in range(nx):
        for j in range(nz):
            out[i, j] = kernels.steps.mcp_drift_direction(psi[i, j], s, bias[i, j, 0],
                                                          bias[i, j, 1])
    return out, -width / 2, 0.0, dx, dz


def _numpy_walk(geometry: Silo, rng, spots) -> int:
    """The plain-NumPy silo walk (``physics.reference``), the seed rule in the configured
    drift: its spot steps."""
    field = geometry.drift_field() if geometry.drift == "mcp" else None
    out = reference.walk_box_seed_rule(rng, spots, geometry.step, (0.0, 1.0), geometry.x_left,
                                       geometry.x_right, 0.0, geometry.height,
                                       geometry.orifice_lo, geometry.orifice_hi, geometry.grid,
                                       geometry.max_steps, drift_field=field)
    return out[5]


def _numpy_table_walk(geometry: Silo, rng, spots) -> int:
    """The plain-NumPy walk in parts in the MCP field (``physics.reference``): its parts."""
    out = reference.walk_box_table(rng, spots, geometry.step, geometry.backward,
                                   geometry.substeps, geometry.rule == "seed",
                                   (geometry.x_left, geometry.x_right, 0.0, geometry.height,
                                    geometry.orifice_lo, geometry.orifice_hi),
                                   geometry.step_table(), geometry.grid, geometry.max_steps)
    return out[5]


def _draws_slipline(rng, spots, parts) -> None:
    """What the slip-line table walk draws: two uniforms per spot and per part."""
    kernels.bench.draw_like_box_walk(rng, 2 * spots, 0)
    kernels.bench.draw_like_annulus_walk(rng, parts, False)


def _draws(rng, spots, work) -> None:
    """What the silo walk draws: a uniform per spot and two normals per step."""
    kernels.bench.draw_like_box_walk(rng, spots, work)


def _numpy_tracer_walk(geometry: Silo, rng, spots) -> int:
    """The plain-NumPy silo walk with tracers, from the run's tracer starts: its updates."""
    t = geometry.tracers
    tx, tz = tr.initial_positions(rng, t.count, t.initial, geometry.x_left, geometry.x_right,
                                  geometry.height)
    updates, _, _ = reference.walk_box_tracers(rng, spots, geometry.step, geometry.x_left,
                                               geometry.x_right, geometry.height,
                                               geometry.orifice_lo, geometry.orifice_hi, tx, tz,
                                               t.influence, geometry.max_steps)
    return updates
