"""What every geometry provides, and what several share.

A geometry is a class registered by ``@registry.register``; ``mcspot.geometries.make_geometry``
builds it from a ``Config`` (``from_config``). Beside ``kind`` it declares its settings:

- ``SETTINGS``: section → key → ``config.Setting`` (default, type, allowed, rule) of the
  sections and keys it adds to ``config.COMMON``; ``DEFAULTS``: section → key → value of the
  common defaults it changes; ``check(cfg)``: consistency checks across keys
  (``ConfigError``); ``SMOKE``: the settings of a few-second run (tests, ``--quick``);

and offers, as an instance:

- ``FIELDS``: field name → (units, description) of what it estimates;
- ``describe()``: one line for the run banner; ``warnings()``: lines printed before a run;
- ``grid``: the bins (``mcspot.physics.grid.Grid``);
- ``walk(rng, n_spots)``: one realization's kernel sums, with ``occupancy`` (credits per bin)
  and ``counters()``: whole-number tallies (``spot_steps`` among them), summed over
  realizations;
- ``realization_scalars(sums)``: numbers kept per realization (name → float, e.g. b_p);
- ``fields(sums)``: that realization's estimate of each of ``FIELDS`` and of each of
  ``FACE_FIELDS``;
- ``FACE_FIELDS``: field name → (units, description, axis) of the face-centred fields: the
  grain velocity normal to the bin faces across ``axis`` (one of ``grid.axes``), from the
  signed crossings of those faces (docs/physics.md §3); ``face_shape(name)`` their shape
  (the grid's, one more along ``axis`` unless that axis is periodic);
- ``continuum(refine)``: (continuum fields on ``grid``, refinement used);
- ``NUISANCE`` and ``nuisance_response(refine)``: the name of the one constant the continuum
  limit leaves open (docs/physics.md §5) and field → ∂field/∂(that constant);
- ``nuisance_bound()``: a ``NuisanceBound``, the largest |nuisance| the unresolved layer
  accounts for and why (docs/physics.md §5), or None where none is known; ``compare``
  finds a run whose fitted nuisance exceeds it in disagreement;
- ``comparison_mask(compare, field)``: bins that ``compare`` uses for ``field`` ("": any),
  given the [compare] settings, and ``comparison_region(compare)``: those bins in words;
- ``analysis(fields, continuum)``: geometry-specific numbers for ``compare`` and ``info``
  (e.g. the Couette decay length), a JSON-ready dict, also stored as ``/analysis``, and
  ``analysis_lines(analysis)``: what ``compare`` prints of them;
- ``tracer_summary(run, b_p_values)``: what the result file keeps of the tracers;
- ``figure(result, path)``: draw the figures of a result, return the paths written;
  optionally ``sweep_figure(results, path)`` for a sweep folder of this kind;
- ``memory_estimate(cfg)``, from ``continuum_cells(cfg, geometry)`` and
  ``steps_per_spot(cfg)`` (classmethods): what a run would hold and do, estimated from the
  settings before anything is allocated (``mcspot run --check``, the limits in ``config``);
- ``bench_walks()``: the walks ``mcspot bench`` measures, each with its plain-NumPy
  reference and its RNG-only loop (``BenchWalk``); ``bench_tracers()``: its tracer bench
  (``BenchTracers``), if any.

docs/adding-a-geometry.md walks through a new one.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..config import ConfigError, Setting, fmt, non_negative, one_of, positive
from .. import kernels
from ..physics import birth_death, reference
from ..physics.birth_death import cell_volumes
from ..physics.fluidity import Material, subdivide_faces
from ..physics.tracers import GRAIN_AREA, GRAIN_VOLUME, tracer_number

MAX_TRAJECTORY_BYTES = 2 ** 31   # trajectory samples kept in memory, per realization


class Geometry:
    """Defaults of the optional parts of the geometry protocol (see the module notes)."""
    SETTINGS: dict[str, dict[str, Setting]] = {}
    DEFAULTS: dict[str, dict] = {}
    SMOKE: dict[str, dict] = {}
    # a geometry with tracers: the bare fields, and the tracer fields added when it has them
    BARE_FIELDS: dict[str, tuple[str, str]] = {}
    TRACER_FIELDS: dict[str, tuple[str, str]] = {}
    # face-centred (staggered) fields: name -> (units, description, axis of the face normal)
    FACE_FIELDS: dict[str, tuple[str, str, str]] = {}
    # grid axes that are periodic (their faces wrap: as many faces as bins)
    PERIODIC_AXES: tuple[str, ...] = ()
    # the unit of time of the fields, stored in the result file
    TIME_UNIT = "spot step"

    @property
    def FIELDS(self) -> dict[str, tuple[str, str]]:
        """Field name → (units, description) of this run's fields."""
        if getattr(self, "tracers", None):
            return {**self.BARE_FIELDS, **self.TRACER_FIELDS}
        return self.BARE_FIELDS

    def face_shape(self, name: str) -> tuple[int, int]:
        """Shape of the face field ``name``: the grid's, with one more face than bins along
        its axis unless that axis is periodic."""
        axis = self.FACE_FIELDS[name][2]
        shape = list(self.grid.shape)
        if axis not in self.PERIODIC_AXES:
            shape[list(self.grid.axes).index(axis)] += 1
        return tuple(shape)

    def field_shape(self, name: str) -> tuple[int, int]:
        """Shape of any of ``FIELDS`` or ``FACE_FIELDS``."""
        return self.face_shape(name) if name in self.FACE_FIELDS else tuple(self.grid.shape)

    @classmethod
    def check(cls, cfg) -> None:
        """Consistency of the settings across keys; raise ``ConfigError``."""

    def warnings(self) -> list[str]:
        return []

    def nuisance_bound(self) -> "NuisanceBound | None":
        return None

    def realization_scalars(self, sums) -> dict[str, float]:
        return {}

    def analysis(self, fields: dict, continuum: dict) -> dict:
        return {}

    @staticmethod
    def analysis_lines(analysis: dict) -> list[str]:
        return []

    def bench_walks(self) -> list["BenchWalk"]:
        return []

    def bench_tracers(self) -> "BenchTracers | None":
        return None

    sweep_figure = None

    # --- what a run of these settings costs, before anything is allocated ---------------

    @classmethod
    def memory_estimate(cls, cfg) -> dict[str, int]:
        """Bytes the largest process of a run of ``cfg`` holds at once, by what holds them
        (``config.check_resources`` adds them up and refuses too much). Computed from the
        settings and the geometry's grid, allocating nothing. The default: every field's
        bin arrays (``BIN_ARRAYS_PER_FIELD``, plus ``BIN_ARRAYS`` more: visits, walk sums)
        and the tracers; a geometry adds its continuum solver (``continuum_cells``)."""
        geometry = cls.from_config(cfg)
        bins = math.prod(geometry.grid.shape)
        fields = len(geometry.FIELDS) + len(geometry.FACE_FIELDS)   # a face field: ~ bins
        out = {"grid bins": 8 * bins * (BIN_ARRAYS_PER_FIELD * fields + BIN_ARRAYS)}
        cells = cls.continuum_cells(cfg, geometry)
        if cells:
            out["continuum solver cells"] = SOLVER_CELL_BYTES * cells
        tracers = getattr(geometry, "tracers", None)
        if tracers:
            dimension = tracers.influence.dimension
            samples = cfg.run.spots // tracers.sample_interval + 2
            # the samples in the walk and again in the result file, and each tracer's state
            out["tracer trajectories"] = 8 * tracers.count * (2 * dimension * samples + 32)
        return out

    @classmethod
    def continuum_cells(cls, cfg, geometry) -> int:
        """Cells of the continuum solver's finest grid (0: no solver beyond the bins)."""
        return 0

    @classmethod
    def steps_per_spot(cls, cfg) -> float:
        """Spot steps (each of ``[walk] substeps`` parts) one spot walks, at most or on
        average; the default, ``[walk] max_steps``, bounds a walk that ends on leaving."""
        return cfg.walk.max_steps

    @classmethod
    def work_estimate(cls, cfg) -> float:
        """Walk parts (spot steps × sub-steps) of the whole run."""
        return (float(cfg.run.realizations) * cfg.run.spots * cls.steps_per_spot(cfg)
                * cfg.walk.substeps)


# what ``memory_estimate`` counts per bin: for each field its ensemble statistics, the
# merged and stored copies (mean, s.e., count, M2), the continuum and its nuisance response
# and the result file's in-memory image of them; and beside the fields, the visits, the
# walk's sums (occupancy and up to three components) and the coordinates
BIN_ARRAYS_PER_FIELD = 16
BIN_ARRAYS = 8
# a cell of a continuum solver: the sparse matrix, its factorisation's fill-in and the
# fields on it (an upper estimate for the 2D solvers)
SOLVER_CELL_BYTES = 1024


@dataclass(frozen=True)
class NuisanceBound:
    """The largest |nuisance| that the layer the continuum limit leaves unresolved accounts
    for (``value``), and where that number comes from, in words (``reason``)."""
    value: float
    reason: str


@dataclass(frozen=True)
class BenchWalk:
    """One walk that ``mcspot bench`` times: the settings that make it (over the kind's
    defaults), spots as a fraction of the bench's spot count (so that walks take similar
    times), the plain-NumPy reference ``(geometry, rng, spots) -> work units`` (steps, or
    parts where steps are taken in parts; None: none), and the loop that draws the same
    random numbers ``(rng, spots, work units) -> None``; ``variant`` names what the
    settings make of the geometry, for a geometry with several walks of one rule."""
    rule: str
    settings: tuple[str, ...]
    share: float
    reference: Callable | None
    rng_bound: Callable
    variant: str = ""               # what the settings change, in words ("" : the default)


@dataclass(frozen=True)
class BenchTracers:
    """The tracer bench of a geometry: the settings of a cell full of tracers, and the
    plain-NumPy walk with tracers ``(geometry, rng, spots) -> tracer updates``."""
    settings: tuple[str, ...]
    reference: Callable


# --- settings several geometries share ------------------------------------------------------

FRICTION_ANGLE = {"friction_angle": Setting(30.0, float, "an angle in (0, 90) degrees",
                                            lambda v: 0 < v < 90)}
_start_rule, _ = one_of("stationary", "uniform")
# the closed cells: how spots start and how long they walk
CLOSED_CELL = {
    "start": Setting("stationary", str, "'stationary' (from the continuum density) or "
                     "'uniform'", _start_rule),
    "burn_in": Setting(50, int, "an integer >= 0 (spot steps before recording)", non_negative),
    "steps": Setting(200, int, "an integer >= 1 (recorded spot steps per spot)", positive),
}
EXCLUDE_WALLS = {"exclude_walls": Setting(1.0, float, "a distance >= 0 (in units of L)",
                                          non_negative)}
_influence_rule, _influence_text = one_of("uniform", "gaussian")
_start_tracer_rule, _start_tracer_text = one_of("lattice", "random")
# the cells with grain tracers: the spot's influence ([spot]) and the tracers ([tracers])
TRACER_SETTINGS = {
    "spot": {
        "radius": Setting(2.5, float, "a spot radius R_s >= 0.5 (grain diameters; a spot is "
                          "at least a grain)", lambda v: v >= 0.5),
        "free_volume": Setting(0.15, float, f"a free area V_s in (0, {GRAIN_AREA:.4f}] d^2 "
                               f"(at most one grain, pi d^2/4)",
                               lambda v: 0 < v <= GRAIN_AREA),
        "influence": Setting("uniform", str, _influence_text, _influence_rule),
        "packing_fraction": Setting(0.8, float, "a packing fraction phi_p in (0, 1)",
                                    lambda v: 0 < v < 1),
    },
    "tracers": {
        "count": Setting(0, int, "an integer >= 0 (0: none, or set by packing_fraction)",
                         non_negative),
        "packing_fraction": Setting(0.0, float, "an area fraction in [0, 1) covered by "
                                    "tracer grains (0: use count)", lambda v: 0 <= v < 1),
        "initial": Setting("lattice", str, _start_tracer_text, _start_tracer_rule),
        "sample_interval": Setting(100, int, "an integer >= 1 (spots injected or walked "
                                   "between trajectory samples)", positive),
    },
}
# the 3D cells: V_s is a volume (d^3), and grains pack less densely
TRACER_SETTINGS_3D = {
    "spot": {**TRACER_SETTINGS["spot"],
             "free_volume": Setting(0.1, float, f"a free volume V_s in (0, {GRAIN_VOLUME:.4f}] "
                                    f"d^3 (at most one grain, pi d^3/6)",
                                    lambda v: 0 < v <= GRAIN_VOLUME),
             "packing_fraction": TRACER_SETTINGS["spot"]["packing_fraction"]._replace(
                 default=0.6)},
    "tracers": {**TRACER_SETTINGS["tracers"],
                "packing_fraction": TRACER_SETTINGS["tracers"]["packing_fraction"]._replace(
                    allowed="a volume fraction in [0, 1) filled by tracer grains (0: use "
                    "count)")},
}


# --- checks several geometries share --------------------------------------------------------

def check_box(c) -> None:
    """A box cell (silo, linear split-bottom): a step and a bin fit inside it."""
    g, L = c.geometry, c.spot.step
    if L >= min(g.width, g.height) / 2:
        raise ConfigError(f"[spot] step = {fmt(L)}: must be below half the smaller of "
                          f"width and height ({min(g.width, g.height) / 2:g}), or spots "
                          f"cross the cell in one step")
    for name, extent in (("width", g.width), ("height", g.height)):
        if c.grid.spacing > extent:
            raise ConfigError(f"[grid] spacing = {fmt(c.grid.spacing)}: must not exceed "
                              f"[geometry] {name} = {fmt(extent)}")


def check_backward_fraction(c) -> None:
    if c.walk.backward_fraction and c.walk.rule != "slipline":
        raise ConfigError(f"[walk] backward_fraction = {fmt(c.walk.backward_fraction)}: "
                          f"applies to the slip-line rule only; with rule 'seed' it must be 0")


def check_seed_rule_only(c, why: str) -> None:
    if c.walk.rule != "seed":
        raise ConfigError(f"[walk] rule = {fmt(c.walk.rule)}: {why}; allowed for kind "
                          f"{c.kind!r}: 'seed'")


def check_tracers(c, area: float, cell: str, limit_words: str, limit: float,
                  grain: float = GRAIN_AREA, components: int = 2) -> None:
    """[tracers] and the spot's influence in a cell of ``area`` (``cell`` in words; a
    volume with ``grain`` = ``GRAIN_VOLUME``): the tracers fit at the packing fraction,
    R_s < ``limit``, the samples (``components`` per tracer) fit in memory."""
    t, s = c.tracers, c.spot
    if t.count and t.packing_fraction:
        raise ConfigError(f"[tracers] count = {t.count}, packing_fraction = "
                          f"{fmt(t.packing_fraction)}: give one of them, the other 0")
    n = tracer_number(t, area, grain)
    fit = int(s.packing_fraction * area / grain)
    if n > fit:
        key = "packing_fraction" if t.packing_fraction else "count"
        raise ConfigError(f"[tracers] {key} = {fmt(getattr(t, key))}: {n} tracer grains do "
                          f"not fit; at most {fit} fit in the {cell} at [spot] "
                          f"packing_fraction = {fmt(s.packing_fraction)}")
    if s.radius >= limit:
        raise ConfigError(f"[spot] radius = {fmt(s.radius)}: must be below {limit_words} "
                          f"({limit:g})")
    samples = c.run.spots // t.sample_interval + 2
    size = 8 * components * n * samples
    if n and size > MAX_TRAJECTORY_BYTES:
        raise ConfigError(f"[tracers] sample_interval = {t.sample_interval}: {samples} samples "
                          f"of {n} tracers take {size / 2**30:.1f} GiB, more than "
                          f"{MAX_TRAJECTORY_BYTES / 2**30:g} GiB; sample less often")


def box_face_sums(faces, tally: bool):
    """(crossings, content change) of a box kernel's face arrays (cross_x, cross_z,
    content: ``kernels.faces_box``), or (None, None) for a walk without the tally (the
    silo's default, and the bench's midpoint-only baseline)."""
    return ({"x": faces[0], "z": faces[1]}, faces[2]) if tally else (None, None)


# --- what the closed cells (Couette, linear split-bottom) share --------------------------------

@dataclass(frozen=True)
class ClosedCellSums:
    """One realization's kernel sums in a closed cell, where spots start inside and walk a
    fixed number of spot steps, each in ``substeps`` parts: occupancy per bin and the
    credited displacement per bin and component (last axis), over ``steps`` recorded spot
    steps of ``spots`` spots."""
    occupancy: np.ndarray
    flux: np.ndarray
    spots: int
    steps: int
    substeps: int
    tracers: object = None      # a physics.tracers.TracerRun, where there are tracers
    # signed face crossings (axis name -> face array, ``Geometry.face_shape``) and each
    # bin's content at the end of the recorded steps minus at their start
    crossings: dict | None = None
    content_change: np.ndarray | None = None

    @classmethod
    def from_kernel(cls, sums: np.ndarray, spots: int, steps: int, substeps: int,
                    tracers=None, crossings=None, content_change=None):
        """From the kernels' (..., 1 + components) array: occupancy first."""
        return cls(sums[..., 0], sums[..., 1:], spots, steps, substeps, tracers, crossings,
                   content_change)

    def counters(self) -> dict[str, int]:
        out = {"spots": self.spots, "spot_steps": self.steps,
               "walk_parts": self.steps * self.substeps}
        if self.tracers is not None:
            out.update(tracers=len(self.tracers.exit_step), tracer_updates=self.tracers.updates)
        return out


def run_analysis(geometry, fields: dict, continuum: dict, scalars: dict | None = None) -> dict:
    """``geometry.analysis(fields, continuum)``; a geometry whose ``ANALYSIS_SCALARS`` is
    true also gets the per-realization numbers (name → values), for errors that the bins'
    standard errors cannot give."""
    if getattr(geometry, "ANALYSIS_SCALARS", False):
        return geometry.analysis(fields, continuum, scalars or {})
    return geometry.analysis(fields, continuum)


def file_scalars(run: dict) -> dict:
    """The per-realization numbers of a result file's /run attributes."""
    return {str(name): np.asarray(run[f"{name}_by_realization"], dtype=float)
            for name in run.get("scalars", []) if f"{name}_by_realization" in run}


# --- the fluidity rule ([walk] rule = "fluidity"): birth-death spots (docs/physics.md §8e) ---

_variant_rule, _variant_text = one_of(*birth_death.VARIANTS)
FLUIDITY_TIME_UNIT = "sqrt(d/g) (d the grain diameter, g the acceleration of gravity)"
# the [fluidity] keys the Couette and the split-bottom cell share; each adds its drive and
# its pressure. The glass-bead values of Henann and Kamrin (2013).
FLUIDITY = {
    "mu_s": Setting(0.3819, float, "a static friction coefficient mu_s > 0 (the fluidity "
                    "rule's yield; it takes the place of [material] friction_angle)", positive),
    "b": Setting(0.9377, float, "a rheology coefficient b > 0 (mu = mu_s + b I)", positive),
    "nonlocal_amplitude": Setting(0.48, float, "a nonlocal amplitude A > 0 (xi = A / "
                                  "sqrt|mu - mu_s|, grain diameters)", positive),
    "solid_fraction": Setting(0.62, float, "a solid fraction phi in (0, 1)",
                              lambda v: 0 < v < 1),
    "t0": Setting(1.0, float, "a relaxation time t0 > 0 (sqrt(d/g)); only sets the time "
                  "scale of the walk", positive),
    "time_step": Setting(0.125, float, "a time step > 0 (sqrt(d/g)), at most t0/2",
                         positive),
    "variant": Setting("mean_field", str, _variant_text + " (the spot density the deaths "
                       "see: the continuum's, Newton-linearised, or the realization's own)",
                       _variant_rule),
    "burn_in": Setting(800, int, "an integer >= 0 (time steps before recording)",
                       non_negative),
    "steps": Setting(1600, int, "an integer >= 1 (recorded time steps)", positive),
    "population_cap": Setting(4_000_000, int, "an integer >= 1 (spots a realization may "
                              "hold)", positive),
    "bin_cells": Setting(2, int, "an integer >= 1 (rate cells per bin along each axis: the "
                         "stress is constant over a rate cell)", positive),
    "stress": Setting("frozen", str, "'frozen' (the NGF continuum's stress) or "
                      "'self_consistent' (each realization iterates its stress with its own "
                      "fluidity: [fluidity] generations; the split-bottom cell, mean field)",
                      one_of("frozen", "self_consistent")[0]),
    "generations": Setting(5, int, "an integer >= 1 (walks per realization in the "
                           "self-consistent iteration)", positive),
}


def check_fluidity(c) -> None:
    f = c.fluidity
    if f.time_step > 0.5 * f.t0:
        raise ConfigError(f"[fluidity] time_step = {fmt(f.time_step)}: must be at most t0/2 = "
                          f"{f.t0 / 2:g} (the reactions' exponents per step are rates "
                          f"times time_step/t0)")
    if c.run.spots > f.population_cap:
        raise ConfigError(f"[run] spots = {c.run.spots}: the mean population must be below "
                          f"[fluidity] population_cap = {f.population_cap}")


def fluidity_material(c):
    """The NGF material of the [fluidity] settings."""
    f = c.fluidity
    return Material(mu_s=f.mu_s, b=f.b, A=f.nonlocal_amplitude, solid_fraction=f.solid_fraction)


def block_average(values: np.ndarray, weights: np.ndarray, k: int) -> np.ndarray:
    """The weighted mean of ``values`` over blocks of k × k cells (the bins of a grid whose
    cells are cut k × k)."""
    nr, nz = values.shape[0] // k, values.shape[1] // k
    num = (values * weights).reshape(nr, k, nz, k).sum(axis=(1, 3))
    return num / weights.reshape(nr, k, nz, k).sum(axis=(1, 3))


def block_sum(values: np.ndarray, k: int) -> np.ndarray:
    """Sums over blocks of k × k cells."""
    nr, nz = values.shape[0] // k, values.shape[1] // k
    return values.reshape(nr, k, nz, k).sum(axis=(1, 3))


@dataclass(frozen=True)
class FluiditySums:
    """One realization of birth-death spots: spots counted per bin over the recorded
    steps, the quantum, the population's counters (of the last walk), and, for the
    self-consistent iteration, the change of the reference per generation."""
    occupancy: np.ndarray
    quantum: float
    walk: object                # physics.birth_death.BirthDeathSums
    changes: list = dataclasses.field(default_factory=list)

    def counters(self) -> dict[str, int]:
        w = self.walk
        return {"spots": w.start_spots, "spot_steps": w.spot_steps, "time_steps": w.steps,
                "births": w.births, "deaths": w.deaths, "immigrants": w.immigrants}


@dataclass(frozen=True, eq=False)
class FluidityWalk:
    """What the birth-death walk of a cell needs: the cell (r_in, r_out, height), the bins,
    the stress (μ, p) on the rate cells (each bin cut ``bin_cells`` × ``bin_cells``), the
    walk's own continuum on them (``reference``: the mean-field variant's ḡ and the start)
    and the [fluidity] settings."""
    cell: tuple
    grid: object
    bin_cells: int
    mu: np.ndarray
    pressure: np.ndarray
    reference: np.ndarray
    material: object
    t0: float
    time_step: float
    variant: str
    burn_in: int
    steps: int
    population_cap: int

    @property
    def rate_faces(self):
        return (subdivide_faces(self.grid.x_edges, self.bin_cells),
                subdivide_faces(self.grid.z_edges, self.bin_cells))

    def rate_volumes(self):
        return cell_volumes(*self.rate_faces)

    def total_fluidity(self) -> float:
        """∫ g dV of the walk's continuum."""
        return float(np.sum(self.reference * self.rate_volumes()))

    def quantum(self, spots: int) -> float:
        """g₀ for a mean population of ``spots`` in the walk's continuum."""
        return self.total_fluidity() / spots

    def rates(self, quantum: float, mu=None, reference=None, safeguard=False):
        """The walk's exponents per step in the stress μ (default: its own), about
        ``reference`` (default: its continuum)."""
        rf, zf = self.rate_faces
        return birth_death.birth_death_rates(
            rf, zf, self.mu if mu is None else mu, self.pressure, quantum=quantum, t0=self.t0,
            time_step=self.time_step, variant=self.variant,
            reference=self.reference if reference is None else reference,
            safeguard=safeguard, material=self.material)

    def walk(self, rng: np.random.Generator, spots: int) -> FluiditySums:
        quantum = self.quantum(spots)
        sums = self.generation(rng, quantum, self.mu, self.reference, self.grid)
        return FluiditySums(sums.occupancy, quantum, sums)

    @property
    def rate_grid(self):
        """The rate cells as a tally grid."""
        g, k = self.grid, self.bin_cells
        return type(g)(g.x_lo, g.x_hi, g.z_lo, g.z_hi, g.nx * k, g.nz * k, g.axes)

    def generation(self, rng, quantum: float, mu, reference, tally, safeguard=False):
        """One walk of burn_in + steps time steps in the stress μ (p fixed), mean-field
        about ``reference`` (or interacting), from spots placed by ``reference``, tallied
        on the grid ``tally``."""
        rates = self.rates(quantum, mu, reference, safeguard)
        start = birth_death.start_spots(rng, *self.rate_faces, reference, quantum)
        return birth_death.run(rng, rates, start, tally, self.cell, self.burn_in, self.steps,
                               self.population_cap)

    def compile_kernels(self) -> None:
        """Compile the walk with a few spots for one step (the engine's warm-up)."""
        rng = np.random.default_rng(0)
        quantum = self.quantum(10)
        walk = dataclasses.replace(self, burn_in=0, steps=1)
        walk.generation(rng, quantum, self.mu, self.reference, self.grid)

    def fluidity_on(self, sums, quantum: float, tally) -> np.ndarray:
        """g₀ × spots per volume, time-averaged, on the grid ``tally``."""
        volume = cell_volumes(tally.x_edges, tally.z_edges)
        return quantum * sums.occupancy / (sums.recorded_steps * volume)

    def fluidity(self, sums: FluiditySums) -> np.ndarray:
        """The realization's fluidity per bin: g₀ × spots per volume, time-averaged."""
        return self.fluidity_on(sums.walk, sums.quantum, self.grid)

    def on_rate_cells(self, per_bin: np.ndarray) -> np.ndarray:
        k = self.bin_cells
        return np.repeat(np.repeat(per_bin, k, axis=0), k, axis=1)

    def binned(self, on_rate_cells: np.ndarray) -> np.ndarray:
        """Volume averages over the bins of a field on the rate cells."""
        return block_average(on_rate_cells, self.rate_volumes(), self.bin_cells)



class FluidityGeometry(Geometry):
    """What the fluidity rule's geometries (``CouetteFluidity``, ``SplitBottomFluidity``)
    share: a ``walk_setup`` (``FluidityWalk``) and an ``angular_velocity(fluidity)``
    give the walk, the fields, the continuum's common fields and the scalars."""
    NUISANCE = ""
    TIME_UNIT = FLUIDITY_TIME_UNIT

    @classmethod
    def steps_per_spot(cls, cfg) -> float:
        return cfg.fluidity.burn_in + cfg.fluidity.steps

    def material_text(self) -> str:
        """The run banner's tail: the material and the time step."""
        f = self.walk_settings
        return (f"mu_s = {self.material.mu_s:g}, b = {self.material.b:g}, "
                f"A = {self.material.A:g}, t0 = {f.t0:g}, time step {f.time_step:g} sqrt(d/g)")

    def compile_kernels(self) -> None:
        self.walk_setup.compile_kernels()

    def walk(self, rng: np.random.Generator, n_spots: int) -> FluiditySums:
        return self.walk_setup.walk(rng, n_spots)

    def realization_scalars(self, sums: FluiditySums) -> dict[str, float]:
        w = sums.walk
        return {"quantum": sums.quantum, "end_spots": float(w.end_spots),
                "largest_population": float(w.largest)}

    def fields(self, sums: FluiditySums) -> dict[str, np.ndarray]:
        g = self.walk_setup.fluidity(sums)
        return {"fluidity": g, "angular_velocity": self.angular_velocity(g)}

    def continuum_fields(self) -> dict[str, np.ndarray]:
        """The walk's continuum on the bins: fluidity, the ω it implies, μ and p."""
        w = self.walk_setup
        g = w.binned(w.reference)
        return {"fluidity": g, "angular_velocity": self.angular_velocity(g),
                "stress_ratio": w.binned(w.mu), "pressure": w.binned(w.pressure)}

    def nuisance_response(self, refine: int = 0) -> dict[str, np.ndarray]:
        return {}


def numpy_fluidity_walk(geometry, rng, spots) -> int:
    """The plain-NumPy birth-death walk (``physics.reference``) of a geometry with a
    ``walk_setup`` (``FluidityWalk``): its spot moves."""
    w = geometry.walk_setup
    rates = w.rates(w.quantum(spots))
    start = birth_death.start_spots(rng, *w.rate_faces, w.reference, rates.quantum)
    return reference.walk_fluidity(rng, rates, start, w.grid, w.cell, w.burn_in, w.steps)[1]


def draws_fluidity(rng, spots, work) -> None:
    """Three normals and one uniform a spot move."""
    kernels.bench.draw_like_fluidity_walk(rng, work)
