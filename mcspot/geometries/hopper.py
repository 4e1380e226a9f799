"""The 2D wedge hopper (issue 15; docs/physics.md §9.8).

Two plane walls at half-angle θ_w from the vertical through the virtual apex
(0, z_apex), z_apex = −b_o / tan θ_w, so that they pass through the orifice edges
(±b_o, 0), b_o = orifice_width / 2; coordinates as in the silo (x across, 0 on the axis, z
up, the orifice at z = 0). The walk's domain is the sector between the orifice arc
r = r_in = b_o / sin θ_w (through the orifice edges; on the axis it lies b_o tan(θ_w/2)
above the flat orifice) and the top arc r = r_out = height − z_apex (through the top of the
axis), r measured from the apex: the arcs are where the Mohr-Coulomb march starts and stops
(docs/physics.md §9.3, §9.6).

Spots enter on the orifice arc, uniform in θ (a radial source, the flow into a sink at the
apex), walk by the seed rule ΔR = L (d̂ + ξ), d̂ ∝ (σ/P) b, or the slip-line rule (along α̂
or β̂, chosen by the bias), b = ∇P − ρ_g g from the hopper's Mohr-Coulomb field (Jenike's
radial field; the field marched by characteristics from the flat free surface is refused,
docs/physics.md §9.8), in parts of a step if asked, are mirrored by the walls and
reflected radially by the orifice arc, and leave at the top arc, where grains are fed.
Grains flow the other way: u = −J.

Fields on a polar (r, θ) grid about the apex (θ from the upward axis, positive toward +x):
the spot density and the grain velocity's radial and angular components. Units as in the
silo: lengths in grain diameters, time in spot steps, spots injected at ``discharge`` per
step.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .. import registry
from ..config import Config, ConfigError, Setting, fmt, one_of, positive
from ..kernels import bench as kernels_bench
from ..kernels import SEED_RULE, SLIPLINE_RULE, slipline_choice
from ..kernels.steps import drift_direction, mcp_drift_direction
from ..kernels.walk_box_rule import table_moment_field
from ..kernels.walk_hopper import walk_hopper
from ..physics.stress import slip_angle
from ..physics import characteristics as chars, radial_stress, reference
from ..physics.continuum import add_stencil_flux, cross_diffusion_stencil
from ..physics.grid import Grid
from ..plotting import plt, save
from .base import FRICTION_ANGLE, BenchWalk, Geometry, check_backward_fraction
from .silo import SLIPLINE_MIN_SUBSTEPS, Silo

STRESS_FIELDS = ("marched", "radial")
RULES = {"seed": SEED_RULE, "slipline": SLIPLINE_RULE}
_stress_rule, _stress_text = one_of(*STRESS_FIELDS)
_state_rule, _state_text = one_of(*chars.STATES)
# the march's intervals along each half-arc (docs/physics.md §9.5: the cycle means
# converge from n = 20 on); the drift's nodes are the march's spacing in θ
MCP_NODES = 40

FIELDS = {
    "spot_density": ("1/d^2", "spots per unit area, spots injected at the discharge rate"),
    "velocity_r": ("d/step", "bare grain velocity along r-hat (away from the apex), for "
                   "the configured discharge"),
    "velocity_theta": ("d/step", "bare grain velocity along theta-hat (toward the right "
                       "wall on the right half), for the configured discharge"),
}


@dataclass(frozen=True)
class HopperSums:
    """What one realization's kernel call accumulates, on the polar bins."""
    occupancy: np.ndarray
    flux_r: np.ndarray
    flux_theta: np.ndarray
    injected: int
    exited: int
    stuck: int
    steps: int
    walk_parts: int | None = None       # a walk in parts (the slip-line rule's)

    def counters(self) -> dict[str, int]:
        out = {"spots": self.injected, "spots_exited": self.exited,
               "spots_stuck": self.stuck, "spot_steps": self.steps}
        if self.walk_parts is not None:
            out["walk_parts"] = self.walk_parts
        return out


@registry.register
@dataclass(frozen=True)
class Hopper(Geometry):
    """The wedge hopper; see the module notes."""
    kind = "hopper"
    NUISANCE = ""
    BARE_FIELDS = FIELDS
    SETTINGS = {
        "geometry": {
            "half_angle": Setting(20.0, float, "an angle in (0, 60) degrees (the walls' "
                                  "angle from the vertical)", lambda v: 0 < v < 60),
            "height": Setting(60.0, float, "a height > 0 (grain diameters, orifice to "
                              "free surface on the axis)", positive),
            "orifice_width": Setting(6.0, float, "an orifice width > 0 (grain diameters)",
                                     positive),
        },
        "flow": {
            "discharge": Setting(1.0, float, "a grain discharge > 0 (grain areas per step)",
                                 positive),
            "stress": Setting("radial", str, _stress_text + " ('radial': Jenike's radial "
                              "stress field; 'marched': the field marched by characteristics "
                              "from the flat free surface, refused where its bias points "
                              "toward the apex; docs/physics.md §9.8)", _stress_rule),
        },
        "material": {
            **FRICTION_ANGLE,
            "wall_friction_angle": Silo.SETTINGS["material"]["wall_friction_angle"],
            "state": Setting("passive", str, _state_text + " (a discharging hopper is "
                             "passive, Jenike; docs/physics.md §9.2)", _state_rule),
        },
        "hopper": {
            "theta_bins": Setting(10, int, "an integer >= 1 (angular bins across the "
                                  "hopper)", positive),
        },
        "compare": {
            "exclude_bottom": Setting(5.0, float, "a distance >= 0 (in units of L, from the "
                                      "orifice arc)", lambda v: v >= 0),
            "exclude_top": Setting(4.0, float, "a distance >= 0 (in units of L, from the top "
                                   "arc)", lambda v: v >= 0),
        },
    }
    DEFAULTS = {"spot": {"step": 2.0}, "run": {"spots": 100000, "realizations": 16}}
    SMOKE = {"run": {"realizations": 6, "spots": 10000}}

    half_angle: float               # radians
    height: float
    orifice_width: float
    step: float
    discharge: float
    max_steps: int
    grid: Grid
    stress: str = "radial"
    friction_angle: float = math.radians(30.0)
    wall_friction_angle: float = math.radians(15.0)
    state: str = "passive"
    exclude_bottom: float = 5.0     # [compare], in L: the rows ``radial_flow`` reads
    exclude_top: float = 4.0
    rule: str = "seed"
    backward: float = 0.0           # the slip-line rule's backward fraction
    substeps: int = 1

    # --- the shape --------------------------------------------------------------------

    @property
    def apex_z(self) -> float:
        return -0.5 * self.orifice_width / math.tan(self.half_angle)

    @property
    def r_in(self) -> float:
        return 0.5 * self.orifice_width / math.sin(self.half_angle)

    @property
    def r_out(self) -> float:
        return self.height - self.apex_z

    @staticmethod
    def _radii(g) -> tuple[float, float, float]:
        """(apex z, r_in, r_out) from the [geometry] settings (angles in degrees)."""
        t = math.radians(g.half_angle)
        apex = -0.5 * g.orifice_width / math.tan(t)
        return apex, 0.5 * g.orifice_width / math.sin(t), g.height - apex

    @classmethod
    def check(cls, c: Config) -> None:
        g, m, L = c.geometry, c.material, c.spot.step
        _, r_in, r_out = cls._radii(g)
        if r_out - r_in <= 2 * L:
            raise ConfigError(f"[geometry] height = {fmt(g.height)}: the hopper from the "
                              f"orifice arc (r = {r_in:.4g} d from the apex) to the top arc "
                              f"(r = {r_out:.4g} d) must be deeper than two steps "
                              f"(2 L = {2 * L:g} d)")
        if c.grid.spacing > r_out - r_in:
            raise ConfigError(f"[grid] spacing = {fmt(c.grid.spacing)}: must not exceed the "
                              f"hopper's depth between the arcs, {r_out - r_in:.4g} d")
        if m.wall_friction_angle > m.friction_angle:
            raise ConfigError(f"[material] wall_friction_angle = {fmt(m.wall_friction_angle)}: "
                              f"must not exceed [material] friction_angle = "
                              f"{fmt(m.friction_angle)} (a rougher wall shears the material "
                              f"instead)")
        if c.walk.rule not in RULES:
            raise ConfigError(f"[walk] rule = {fmt(c.walk.rule)}: the hopper walks a rule "
                              f"in the Mohr-Coulomb field; allowed for kind 'hopper': 'seed', "
                              f"'slipline'")
        if c.walk.rule == "slipline" and c.walk.substeps < SLIPLINE_MIN_SUBSTEPS:
            raise ConfigError(f"[walk] substeps = {c.walk.substeps}: the slip-line walk needs "
                              f"at least {SLIPLINE_MIN_SUBSTEPS} parts per step (docs/physics.md "
                              f"§9.9)")
        check_backward_fraction(c)
        if c.flow.stress == "radial":
            try:
                radial_stress.radial_stress_field(cls._material(c), math.radians(g.half_angle))
            except RuntimeError as err:
                raise ConfigError(f"[flow] stress = 'radial': {err} (half_angle "
                                  f"{fmt(g.half_angle)} deg, [material] state "
                                  f"{m.state!r})") from None
        inward = cls.from_config(c).inward_fraction()
        if inward > 0:
            raise ConfigError(f"[flow] stress = {c.flow.stress!r}: the seed rule's drift points "
                              f"toward the apex (d·r̂ <= 0) at {100 * inward:.0f} % of the "
                              f"drift's nodes, so spots would be trapped (the marched field's "
                              f"saw-tooth, docs/physics.md §9.8); allowed here: 'radial'")

    @staticmethod
    def _material(c) -> chars.Material:
        m = c.material
        return chars.Material(math.radians(m.friction_angle),
                              math.radians(m.wall_friction_angle), m.state)

    @classmethod
    def from_config(cls, cfg: Config) -> "Hopper":
        g = cfg.geometry
        _, r_in, r_out = cls._radii(g)
        t = math.radians(g.half_angle)
        nr = max(1, math.ceil((r_out - r_in) / cfg.grid.spacing - 1e-9))
        grid = Grid(r_in, r_out, -t, t, nr, cfg.hopper.theta_bins, ("r", "theta"))
        return cls(t, g.height, g.orifice_width, cfg.spot.step, cfg.flow.discharge,
                   cfg.walk.max_steps, grid, cfg.flow.stress,
                   math.radians(cfg.material.friction_angle),
                   math.radians(cfg.material.wall_friction_angle), cfg.material.state,
                   cfg.compare.exclude_bottom, cfg.compare.exclude_top, cfg.walk.rule,
                   cfg.walk.backward_fraction, cfg.walk.substeps)

    @classmethod
    def continuum_cells(cls, cfg, geometry) -> int:
        return math.prod(geometry.grid.shape) * 5 * geometry._refinement() ** 2

    @classmethod
    def steps_per_spot(cls, cfg) -> float:
        _, r_in, r_out = cls._radii(cfg.geometry)
        return min(cfg.walk.max_steps, math.ceil(2 * (r_out - r_in) / cfg.spot.step))

    def describe(self) -> str:
        return (f"wedge hopper, half-angle {math.degrees(self.half_angle):g} deg, height "
                f"{self.height:g} d, orifice {self.orifice_width:g} d (arcs r = {self.r_in:.4g}"
                f" to {self.r_out:.4g} d from the apex at z = {self.apex_z:.4g} d), L = "
                f"{self.step:g} d, {'seed rule' if self.rule == 'seed' else 'slip-line rule'}"
                f"{'' if self.substeps == 1 else f' in {self.substeps} parts'} in the "
                f"{self.stress} Mohr-Coulomb field "
                f"({self.state}, phi = {math.degrees(self.friction_angle):g} deg, phi_w = "
                f"{math.degrees(self.wall_friction_angle):g} deg)")

    # --- the stress field and the drift -----------------------------------------------

    @property
    def material(self) -> chars.Material:
        return chars.Material(self.friction_angle, self.wall_friction_angle, self.state)

    def stress_sampler(self):
        """(x, z) -> (P, ψ) of the configured field, P in units of ρ_g g d."""
        if self.stress == "radial":
            field = radial_stress.radial_stress_field(self.material, self.half_angle)

            def sample(x, z):           # RadialField.sample takes flat arrays
                x, z = np.broadcast_arrays(np.asarray(x, float), np.asarray(z, float))
                p, psi = field.sample(x.ravel(), z.ravel(), self.apex_z)
                return p.reshape(x.shape), psi.reshape(x.shape)
            return sample
        return _march(self.half_angle, self.height, self.apex_z, self.r_in,
                      self.friction_angle, self.wall_friction_angle, self.state).sample

    def drift_nodes(self) -> tuple[np.ndarray, float, float, float, float]:
        """The seed rule's unit drift (d_x, d_z) ∝ (σ/P) b on polar nodes as (field, r0, θ0,
        hr, hθ): also the direction of the slip-line rule's mean step (§4b)."""
        values, r0, t0, hr, ht = self.step_table("seed")
        return np.ascontiguousarray(values[..., :2]), r0, t0, hr, ht

    def step_table(self, rule: str | None = None):
        """The walk rule's step parameters on the polar nodes (``mcp_step_table``)."""
        return _table_cached(self.stress, self.half_angle, self.height, self.orifice_width,
                             self.friction_angle, self.wall_friction_angle, self.state,
                             rule or self.rule, self.stress_sampler)

    def moments_at(self, r, theta) -> np.ndarray:
        """The rule's step moments at points (r, θ) in the local (r̂, θ̂) frame: (..., 5)
        = m_r, m_θ, C_rr, C_rθ, C_θθ, from the walk's own interpolated table rows."""
        r, theta = np.broadcast_arrays(np.asarray(r, float), np.asarray(theta, float))
        return table_moments_polar(self.step_table(), RULES[self.rule], self.step,
                                   self.backward, self.substeps, r, theta)

    def inward_fraction(self) -> float:
        """The share of the drift's nodes where d̂·r̂ ≤ 0 (spots pushed toward the apex)."""
        field, _, t0, _, ht = self.drift_nodes()
        theta = t0 + ht * np.arange(field.shape[1])
        radial = field[..., 0] * np.sin(theta) + field[..., 1] * np.cos(theta)
        return float(np.mean(radial <= 0))

    # --- the walk ---------------------------------------------------------------------

    def walk(self, rng: np.random.Generator, n_spots: int) -> HopperSums:
        sums = np.zeros((*self.grid.shape, 3))
        g = self.grid
        exited, stuck, parts = walk_hopper(
            rng, n_spots, self.step, self.backward, self.substeps, RULES[self.rule],
            (self.half_angle, self.r_in, self.r_out), self.step_table(),
            (g.x_lo, g.z_lo, g.hx, g.hz), sums, self.max_steps)
        return HopperSums(sums[..., 0], sums[..., 1], sums[..., 2], n_spots, exited, stuck,
                          parts // self.substeps, parts if self.substeps > 1 else None)

    def fields(self, sums: HopperSums) -> dict[str, np.ndarray]:
        scale = self.discharge / (sums.injected * self.grid.bin_areas)
        return {"spot_density": scale * sums.occupancy,
                "velocity_r": -scale * sums.flux_r,
                "velocity_theta": -scale * sums.flux_theta}

    # --- the continuum ----------------------------------------------------------------

    def _refinement(self, refine: int = 0) -> int:
        """Solver cells per bin side: no wider than L/4 in r, nor along the orifice arc."""
        if refine:
            return refine
        g = self.grid
        widest = max(g.hx, self.r_in * g.hz)
        return max(1, math.ceil(widest / (self.step / 4.0) - 1e-9))

    def continuum(self, refine: int = 0) -> tuple[dict[str, np.ndarray], int]:
        """The steady Fokker-Planck solution in the sector, averaged over the bins, on the
        bins refined by f and 2f, Richardson-extrapolated (second-order scheme); also the
        radial-flow reference u_r = −Q / (2 θ_w r)."""
        factor = self._refinement(refine)
        coarse, fine = self._continuum_on(factor), self._continuum_on(2 * factor)
        out = {name: (4.0 * fine[name] - coarse[name]) / 3.0 for name in fine}
        r = np.broadcast_to(self.grid.r[:, None], self.grid.shape)
        out["radial_flow_velocity_r"] = self.radial_flow_velocity_r(r)
        return out, factor

    def nuisance_response(self, refine: int = 0) -> dict[str, np.ndarray]:
        return {}

    def radial_flow_velocity_r(self, r):
        """Radial mass flow with a uniform angular profile: u_r = −Q / (2 θ_w r)."""
        return -self.discharge / (2.0 * self.half_angle * np.asarray(r, dtype=float))

    def _continuum_on(self, factor: int) -> dict[str, np.ndarray]:
        fine = self.grid.refined(factor)
        sol = solve_wedge_fokker_planck(fine, self.moments_at, self.discharge)
        values = {"spot_density": sol[0], "velocity_r": -sol[1], "velocity_theta": -sol[2]}
        return {name: coarsen_by_area(fine, v, factor) for name, v in values.items()}

    # --- the comparison ---------------------------------------------------------------

    def comparison_mask(self, compare, field: str = "") -> np.ndarray:
        return self._rows(compare.exclude_bottom, compare.exclude_top)

    def _rows(self, exclude_bottom: float, exclude_top: float) -> np.ndarray:
        r = self.grid.r
        keep = (r >= self.r_in + exclude_bottom * self.step) & \
            (r <= self.r_out - exclude_top * self.step)
        return np.broadcast_to(keep[:, None], self.grid.shape)

    @staticmethod
    def comparison_region(compare) -> str:
        return (f"bins with centres {compare.exclude_bottom:g} L beyond the orifice arc to "
                f"{compare.exclude_top:g} L inside the top arc")

    def analysis(self, fields: dict, continuum: dict) -> dict:
        """How radial the flow is (``radial_flow``), Monte Carlo and continuum: keys
        ``ray_exponent_min_monte_carlo``, ``angle_ratio_continuum``, ..."""
        if "velocity_r" not in fields or "velocity_r" not in continuum:
            return {}
        out = {}
        for who, ur, ut in (("monte_carlo", fields["velocity_r"].mean,
                             fields["velocity_theta"].mean),
                            ("continuum", continuum["velocity_r"], continuum["velocity_theta"])):
            out.update({f"{k}_{who}": v for k, v in self.radial_flow(ur, ut).items()})
        return out

    @staticmethod
    def analysis_lines(analysis: dict) -> list[str]:
        return [f"radial flow ({who.replace('_', ' ')}): |u_r| ∝ r^k along the rays with k "
                f"from {analysis[f'ray_exponent_min_{who}']:.3f} to "
                f"{analysis[f'ray_exponent_max_{who}']:.3f} (radial mass flow: -1 on every "
                f"ray), Σ|u_θ| / Σ|u_r| = {analysis[f'angle_ratio_{who}']:.3f} (streamlines "
                f"through the apex: 0)"
                for who in ("monte_carlo", "continuum") if f"angle_ratio_{who}" in analysis]

    def radial_flow(self, velocity_r: np.ndarray, velocity_theta: np.ndarray) -> dict:
        """How radial a velocity field is in the rows the comparison keeps. Radial mass flow
        (streamlines through the apex, speed ∝ 1/r along every ray) has
        ``ray_exponent_min`` = ``ray_exponent_max`` = −1 (the slopes of log |u_r| against
        log r, ray by ray, i.e. θ bin by θ bin) and ``angle_ratio`` = Σ|u_θ| / Σ|u_r| = 0.
        (The θ-mean of u_r is ∝ 1/r whatever the angular profile, by continuity, so it is
        no test.)"""
        rows = np.flatnonzero(self._rows(self.exclude_bottom, self.exclude_top)[:, 0])
        if len(rows) < 2 or np.any(velocity_r[rows] >= 0):
            return {}
        log_r = np.log(self.grid.r[rows])
        slopes = np.polyfit(log_r, np.log(-velocity_r[rows]), 1)[0]
        ratio = float(np.abs(velocity_theta[rows]).sum() / np.abs(velocity_r[rows]).sum())
        return {"ray_exponent_min": float(slopes.min()), "ray_exponent_max": float(slopes.max()),
                "angle_ratio": ratio}

    # --- figures ----------------------------------------------------------------------

    def figure(self, result, path) -> list[str]:
        """Left: the grain speed over the hopper in (x, z) with the drift d̂ as arrows;
        right: r u_r against θ at several radii (Monte Carlo ± 1 s.e., continuum, and the
        uniform radial flow −Q / 2θ_w)."""
        grid = result.grid
        ur, ut = result.fields["velocity_r"].mean, result.fields["velocity_theta"].mean
        speed = np.hypot(ur, ut)
        r_e, t_e = np.meshgrid(grid.r_edges, grid.theta_edges, indexing="ij")
        xe, ze = r_e * np.sin(t_e), self.apex_z + r_e * np.cos(t_e)
        fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(12, 5.4),
                                       gridspec_kw={"width_ratios": [1, 1.2]})
        image = ax0.pcolormesh(xe, ze, speed, shading="flat", cmap="viridis")
        fig.colorbar(image, ax=ax0, label="|u| (d per step, unit discharge)")
        field, r0, t0, hr, ht = self.drift_nodes()
        rr = np.linspace(self.r_in, self.r_out, 14)[1:-1]
        tt = np.linspace(-self.half_angle, self.half_angle, 9)
        R, T = np.meshgrid(rr, tt, indexing="ij")
        D = np.array([[drift_direction(field, r0, t0, hr, ht, a, b) for b in tt] for a in rr])
        ax0.quiver(R * np.sin(T), self.apex_z + R * np.cos(T), D[..., 0], D[..., 1],
                   color="white", scale=25, width=0.004, label="spot drift d")
        for side in (-1, 1):
            ax0.plot([side * self.orifice_width / 2, side * self.r_out * math.sin(self.half_angle)],
                     [0, self.apex_z + self.r_out * math.cos(self.half_angle)], "k-", lw=1.5)
        ax0.set(xlabel="x (d)", ylabel="z (d)", aspect="equal",
                title=f"grain speed (Monte Carlo), {self.stress} MCP field, {self.state}")
        ax0.legend(loc="upper right", fontsize=8)
        theta = np.degrees(grid.theta)
        colours = plt.cm.plasma(np.linspace(0.05, 0.8, 4))
        keep = np.flatnonzero(self.comparison_mask(result.config.compare)[:, 0])
        rows = keep[np.linspace(0, len(keep) - 1, 4).astype(int)] if len(keep) else []
        sem = result.fields["velocity_r"].sem
        for colour, i in zip(colours, rows):
            r = grid.r[i]
            ax1.errorbar(theta, -r * ur[i], yerr=r * sem[i], fmt="o", ms=3, color=colour,
                         label=f"r = {r:.0f} d")
            if "velocity_r" in result.continuum:
                ax1.plot(theta, -r * result.continuum["velocity_r"][i], "-", color=colour)
        ax1.axhline(self.discharge / (2 * self.half_angle), color="k", ls="--", lw=1,
                    label="uniform radial flow Q / 2θ_w")
        ax1.plot([], [], "k-", label="continuum (Fokker-Planck)")
        ax1.set(xlabel="θ from the axis (degrees)", ylabel="−r u_r (d² per step)",
                title=f"{int(result.attrs['realizations'])} realizations, L = "
                      f"{self.step:g} d, ±1 s.e.")
        ax1.legend(fontsize=8)
        return [save(fig, path)]

    def bench_walks(self) -> list:
        field = "Jenike's radial MCP field"
        return [BenchWalk("seed", (), 1.0, _numpy_walk, kernels_bench.draw_like_box_walk,
                          field),
                BenchWalk("slipline", ("walk.substeps=16",), 0.1, _numpy_walk,
                          _draws_slipline, field + ", 16 parts per step")]


# --- pieces the walk, the continuum and the checks share ----------------------------------

def coarsen_by_area(fine: Grid, values: np.ndarray, factor: int) -> np.ndarray:
    """Area-weighted mean of a field on ``fine`` (a polar grid refined by ``factor``) over
    each coarse bin (the fine cells' areas grow with r)."""
    area = fine.bin_areas
    nr, nt = values.shape[0] // factor, values.shape[1] // factor
    total = (values * area).reshape(nr, factor, nt, factor).sum(axis=(1, 3))
    return total / area.reshape(nr, factor, nt, factor).sum(axis=(1, 3))


def table_moments_polar(table, rule: int, step: float, backward: float, substeps: int, r,
                        theta) -> np.ndarray:
    """Step moments of ``rule`` from a polar node table (``walk_hopper``'s) at points
    (r, θ), turned into the local frame (r̂, θ̂) = ((sin θ, cos θ), (cos θ, −sin θ)):
    (..., 5) = m_r, m_θ, C_rr, C_rθ, C_θθ."""
    shape = np.shape(r)
    r, theta = np.ravel(r), np.ravel(theta)
    m = table_moment_field(*table, rule, step, backward, substeps, r, theta)
    s, c = np.sin(theta), np.cos(theta)
    out = np.empty_like(m)
    out[:, 0] = m[:, 0] * s + m[:, 1] * c
    out[:, 1] = m[:, 0] * c - m[:, 1] * s
    out[:, 2] = m[:, 2] * s * s + 2 * m[:, 3] * s * c + m[:, 4] * c * c
    out[:, 3] = (m[:, 2] - m[:, 4]) * s * c + m[:, 3] * (c * c - s * s)
    out[:, 4] = m[:, 2] * c * c - 2 * m[:, 3] * s * c + m[:, 4] * s * s
    return out.reshape(*shape, 5)


def _wedge_face_stencils(grid: Grid, moments_at):
    """The interior faces' flux densities of J = m ρ − ∇·(D ρ), D = C/2, in polar
    components, each as (before, after, cells, coefficients, area) over flat cell indices:

        J_r = m_r ρ̄ − ∂_r T_rr − (1/r) ∂_θ T_rθ − (T_rr − T_θθ)/r
        J_θ = m_θ ρ̄ − ∂_r T_rθ − (1/r) ∂_θ T_θθ − 2 T_rθ / r,    T = D ρ,

    m at the face's midpoint, D at the cell centres; the derivative along a face by the
    difference of the two cells, across it by the two cells' central differences
    (``continuum.cross_diffusion_stencil``: mirror images beyond the walls θ = ±θ_w and
    the orifice arc carry −T_rθ, the absorbing top arc's odd image −T, ρ = 0 there)."""
    nr, nt = grid.shape
    hr, ht = grid.hx, grid.hz
    r_f, t_f = grid.x_edges, grid.z_edges
    r_c, t_c = grid.x, grid.z
    index = np.arange(nr * nt).reshape(nr, nt)
    R, T = np.meshgrid(r_c, t_c, indexing="ij")
    d = 0.5 * moments_at(R, T)[..., 2:]             # D_rr, D_rθ, D_θθ at the cells
    d_rr, d_rt, d_tt = d[..., 0], d[..., 1], d[..., 2]

    out = []
    # r faces between (i, j) and (i + 1, j)
    i, j = (a.ravel() for a in np.meshgrid(np.arange(nr - 1), np.arange(nt), indexing="ij"))
    rf = r_f[1:-1][i]
    m_r = moments_at(rf, t_c[j])[..., 0]
    cells = [index[i, j], index[i + 1, j]]
    coefs = [0.5 * m_r + d_rr[i, j] / hr - 0.5 * (d_rr[i, j] - d_tt[i, j]) / rf,
             0.5 * m_r - d_rr[i + 1, j] / hr - 0.5 * (d_rr[i + 1, j] - d_tt[i + 1, j]) / rf]
    _, _, cross_cells, cross = cross_diffusion_stencil(d_rt, 0, ht)    # −∂_θ T_rθ, same order
    out.append((index[i, j], index[i + 1, j], np.hstack([np.stack(cells, 1), cross_cells]),
                np.hstack([np.stack(coefs, 1), cross / rf[:, None]]), rf * ht))
    # θ faces between (i, j) and (i, j + 1)
    i, j = (a.ravel() for a in np.meshgrid(np.arange(nr), np.arange(nt - 1), indexing="ij"))
    rc, tf = r_c[i], t_f[1:-1][j]
    m_t = moments_at(rc, tf)[..., 1]
    cells = [index[i, j], index[i, j + 1]]
    coefs = [0.5 * m_t + d_tt[i, j] / (rc * ht) - d_rt[i, j] / rc,
             0.5 * m_t - d_tt[i, j + 1] / (rc * ht) - d_rt[i, j + 1] / rc]
    before, _, cross_cells, cross = cross_diffusion_stencil(d_rt, 1, hr)   # −∂_r T_rθ
    order = np.argsort(before)          # into the order of the faces above (C order of i, j)
    out.append((index[i, j], index[i, j + 1], np.hstack([np.stack(cells, 1), cross_cells[order]]),
                np.hstack([np.stack(coefs, 1), cross[order]]), hr))
    return out, d_rr


def solve_wedge_fokker_planck(grid: Grid, moments_at, discharge: float):
    """Steady Fokker-Planck equation 0 = −∇·J of a walk with step moments
    ``moments_at(r, θ)`` (local frame: m_r, m_θ, C_rr, C_rθ, C_θθ) by finite volumes on
    the polar ``grid`` (r, θ) (``_wedge_face_stencils``): no flux through the walls
    θ = ±θ_w; the source ``discharge`` spread uniformly in θ over the orifice arc r = r_lo;
    ρ = 0 on the top arc (its outflow 2 D_rr ρ / Δr). Returns (ρ, J·r̂, J·θ̂) at the cell
    centres, each the mean of the two faces' flux densities."""
    nr, nt = grid.shape
    hr, ht = grid.hx, grid.hz
    r_f = grid.x_edges
    stencils, d_rr = _wedge_face_stencils(grid, moments_at)
    rows, cols, vals = [], [], []
    for before, after, cells, coefs, area in stencils:
        add_stencil_flux(rows, cols, vals, before, after, cells, coefs, area)
    top = np.arange(nr * nt).reshape(nr, nt)[-1, :]
    rows.append(top)
    cols.append(top)
    vals.append(2.0 * d_rr[-1, :] / hr * r_f[-1] * ht)
    a = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(nr * nt, nr * nt))
    b = np.zeros(nr * nt)
    width = grid.z_hi - grid.z_lo
    b[top - (nr - 1) * nt] = discharge * ht / width
    rho = spla.spsolve(a, b)

    (_, _, cells, coefs, _), (_, _, cells_t, coefs_t, _) = stencils
    jr = np.zeros((nr + 1, nt))
    jr[1:-1] = (coefs * rho[cells]).sum(axis=1).reshape(nr - 1, nt)
    jr[0] = discharge / (width * r_f[0])
    jr[-1] = 2.0 * d_rr[-1] * rho.reshape(nr, nt)[-1] / hr
    jt = np.zeros((nr, nt + 1))
    jt[:, 1:-1] = (coefs_t * rho[cells_t]).sum(axis=1).reshape(nr, nt - 1)
    return rho.reshape(nr, nt), 0.5 * (jr[:-1] + jr[1:]), 0.5 * (jt[:, :-1] + jt[:, 1:])


_CACHE: dict = {}


def _march(half_angle, height, apex_z, r_in, phi, phi_w, state) -> chars.CharacteristicField:
    """The hopper's Mohr-Coulomb field marched from the flat free surface to the orifice
    arc (docs/physics.md §9.3)."""
    key = ("march", half_angle, height, apex_z, r_in, phi, phi_w, state)
    if key not in _CACHE:
        domain = chars.WedgeDomain(half_angle, height, apex_z, r_min=r_in)
        _CACHE[key] = chars.march(domain, chars.Material(phi, phi_w, state), n=MCP_NODES)
    return _CACHE[key]


def _table_cached(stress, half_angle, height, orifice_width, phi, phi_w, state, rule,
                  sampler):
    key = ("table", stress, half_angle, height, orifice_width, phi, phi_w, state, rule)
    if key not in _CACHE:
        b_o = orifice_width / 2
        apex = -b_o / math.tan(half_angle)
        _CACHE[key] = mcp_step_table(sampler(), half_angle, b_o / math.sin(half_angle),
                                     height - apex, apex, phi, rule)
    return _CACHE[key]


def mcp_step_table(sampler, half_angle: float, r_in: float, r_out: float, apex_z: float,
                   friction_angle: float, rule: str, n: int = MCP_NODES):
    """A walk rule's step parameters in a Mohr-Coulomb field ``sampler(x, z) -> (P, ψ)``,
    on polar nodes about the apex: 2n + 1 across (the march's spacing θ_w / n), and in r at
    the march's arc spacing at the orifice, r_in θ_w / n. The bias b = ∇P − ρ_g g =
    ∇P + γ ẑ (docs/physics.md §9.7), ∇P = ∂_r P r̂ + (1/r) ∂_θ P θ̂ by central differences
    along the nodes (one-sided at the arcs and the walls). Rows (``steps.row_of``, vectors
    in (x, z)): the seed rule's unit d̂ ∝ (σ/P) b, (d_x, d_z, 0, 0, 0), or the slip-line
    rule's (α̂, β̂, p_α) (``kernels.slipline_choice``). Returns (values, r0, θ0, hr, hθ)."""
    ht = half_angle / n
    nr = max(3, math.ceil((r_out - r_in) / (r_in * ht)) + 1)
    r = np.linspace(r_in, r_out, nr)
    t = np.linspace(-half_angle, half_angle, 2 * n + 1)
    R, T = np.meshgrid(r, t, indexing="ij")
    pressure, psi = sampler(R * np.sin(T), apex_z + R * np.cos(T))
    if not (np.all(np.isfinite(pressure)) and np.all(np.isfinite(psi))):
        raise ValueError("the stress field does not cover the hopper's nodes")
    dp_dr = np.gradient(pressure, r, axis=0)
    dp_dt = np.gradient(pressure, t, axis=1) / R
    bx = dp_dr * np.sin(T) + dp_dt * np.cos(T)
    bz = dp_dr * np.cos(T) - dp_dt * np.sin(T) + 1.0
    out = np.zeros((nr, 2 * n + 1, 5))
    sin_phi, eps = math.sin(friction_angle), slip_angle(friction_angle)
    for i in range(nr):
        for j in range(2 * n + 1):
            if rule == "seed":
                out[i, j, :2] = mcp_drift_direction(psi[i, j], sin_phi, bx[i, j], bz[i, j])
            else:
                out[i, j] = slipline_choice(psi[i, j], eps, bx[i, j], bz[i, j])
    return out, r_in, -half_angle, r[1] - r[0], t[1] - t[0]


def _numpy_walk(geometry: Hopper, rng, spots) -> int:
    """The plain-NumPy hopper walk (all spots at once; the same rule, parts, first
    fraction, folds and credits as ``kernels.walk_hopper``): its walk parts."""
    values, r0, t0, hr, ht = geometry.step_table()
    tw, r_in, r_out = geometry.half_angle, geometry.r_in, geometry.r_out
    n = geometry.substeps
    part = geometry.step / math.sqrt(n)
    back = 0.5 * (1.0 - (1.0 - 2.0 * geometry.backward) / math.sqrt(n))
    g = geometry.grid
    occupancy = np.zeros(g.shape)

    def fold(x, q):
        e = np.array([math.sin(tw), math.cos(tw)])
        for _ in range(100):
            theta = np.arctan2(x, q)
            out = np.abs(theta) > tw
            if not out.any():
                break
            wx = np.where(theta > 0, e[0], -e[0])
            s = 2 * (x * wx + q * e[1])
            x, q = np.where(out, s * wx - x, x), np.where(out, s * e[1] - q, q)
        r = np.hypot(x, q)
        scale = np.where(r < r_in, (2 * r_in - r) / np.maximum(r, 1e-300), 1.0)
        return x * scale, q * scale

    theta = tw * (2 * rng.random(spots) - 1)
    x, q = r_in * np.sin(theta), r_in * np.cos(theta)
    fraction = rng.random(spots)
    parts = 0
    for _ in range(geometry.max_steps * n):
        if x.size == 0:
            break
        row = reference.bilinear_rows(values, r0, t0, hr, ht, np.hypot(x, q), np.arctan2(x, q))
        sx, sz = reference.table_parts(rng, row, geometry.rule == "seed", n, part, back)
        sx, sz, weight = sx * fraction, sz * fraction, fraction / n
        fraction = np.ones_like(fraction)
        parts += x.size
        mx, mq = fold(x + 0.5 * sx, q + 0.5 * sz)
        rm = np.hypot(mx, mq)
        ok = rm < r_out
        ir = np.clip(((rm - g.x_lo) / g.hx).astype(int), 0, g.nx - 1)
        it = np.clip(((np.arctan2(mx, mq) - g.z_lo) / g.hz).astype(int), 0, g.nz - 1)
        np.add.at(occupancy, (ir[ok], it[ok]), weight[ok])
        x, q = fold(x + sx, q + sz)
        alive = np.hypot(x, q) < r_out
        x, q, fraction = x[alive], q[alive], fraction[alive]
    return parts


def _draws_slipline(rng, spots, parts) -> None:
    """What the slip-line hopper walk draws: two uniforms per spot and per part."""
    kernels_bench.draw_like_box_walk(rng, 2 * spots, 0)
    kernels_bench.draw_like_annulus_walk(rng, parts, False)
