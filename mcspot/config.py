"""Run configuration: built-in defaults, then a TOML run file, then ``--set`` overrides,
validated into frozen dataclasses.

Every problem is reported as a ``ConfigError`` whose message names the key, the value and
what is allowed; the CLI turns it into one line and exit status 2.
"""
from __future__ import annotations

import copy
import dataclasses
import json
import math
import os
import tomllib
from dataclasses import dataclass
from typing import Any


class ConfigError(ValueError):
    """A run configuration that cannot be used; the message names key, value and rule."""


GEOMETRY_KINDS = ("silo", "couette", "linear_split_bottom", "split_bottom")
RING_BOUNDARIES = ("band", "split", "torque")
INFLUENCES = ("uniform", "gaussian")
TRACER_STARTS = ("lattice", "random")
GRAIN_AREA = math.pi / 4         # one grain of diameter d, in d^2
GRAIN_VOLUME = math.pi / 6       # one grain of diameter d, in d^3 (the 3D cells)
MAX_TRAJECTORY_BYTES = 2 ** 31   # trajectory samples kept in memory, per realization
WALK_RULES = ("seed", "slipline")


def _positive(v):
    return v > 0


def _non_negative(v):
    return v >= 0


# Sections every run has, then the sections of each geometry kind. The embedded default run
# is the 2D flat-bottom silo: DEFAULTS; runs/silo.toml holds the same settings (a test keeps
# the two equal).
COMMON_DEFAULTS: dict[str, dict[str, Any]] = {
    "spot": {"step": 3.0},
    "walk": {"rule": "seed", "max_steps": 100_000, "backward_fraction": 0.0, "substeps": 1},
    "grid": {"spacing": 2.0},
    "run": {"realizations": 64, "spots": 1_000_000, "seed": 2026, "workers": 0,
            "first_realization": 0, "target_field": "", "target_rel_sem": 0.0},
    "continuum": {"refine": 0},
    "compare": {"significance": 1e-3, "min_visits": 1000},
    "output": {"path": "", "figure": True, "checkpoint_seconds": 5.0},
}
# the cells with grain tracers (silo, couette): the spot's influence and the tracers
_TRACER_DEFAULTS: dict[str, dict[str, Any]] = {
    "spot": {"radius": 2.5, "free_volume": 0.15, "influence": "uniform",
             "packing_fraction": 0.8},
    "tracers": {"count": 0, "packing_fraction": 0.0, "initial": "lattice",
                "sample_interval": 100},
}
# the 3D cell (linear_split_bottom): V_s is a volume (d^3), and grains pack less densely
_TRACER_DEFAULTS_3D: dict[str, dict[str, Any]] = {
    "spot": {"radius": 2.5, "free_volume": 0.1, "influence": "uniform",
             "packing_fraction": 0.6},
    "tracers": copy.deepcopy(_TRACER_DEFAULTS["tracers"]),
}
KIND_DEFAULTS: dict[str, dict[str, dict[str, Any]]] = {
    "silo": {
        "geometry": {"kind": "silo", "width": 60.0, "height": 90.0,
                     "orifice_width": 6.0, "orifice_center": 0.0},
        "flow": {"discharge": 1.0},
        "compare": {"exclude_bottom": 5.0, "exclude_top": 4.0},
        **copy.deepcopy(_TRACER_DEFAULTS),
    },
    "couette": {
        "geometry": {"kind": "couette", "inner_radius": 30.0, "outer_radius": 60.0,
                     "rotation": 1},
        "material": {"friction_angle": 30.0},
        "couette": {"start": "stationary", "burn_in": 50, "steps": 200, "theta_bins": 1},
        "compare": {"exclude_walls": 1.0},
        **copy.deepcopy(_TRACER_DEFAULTS),
    },
    "linear_split_bottom": {
        "geometry": {"kind": "linear_split_bottom", "width": 40.0, "height": 30.0,
                     "alpha": 0.05, "shear_drift": 0.5, "shear_width": 5.0},
        "linear": {"start": "stationary", "burn_in": 20, "steps": 200, "tracer_length": 20.0},
        "compare": {"exclude_walls": 1.0},
        **copy.deepcopy(_TRACER_DEFAULTS_3D),
    },
    # the Fenistein-van Hecke cell in grain diameters (R_s = 85 mm, R_o = 105 mm, 0.3 mm
    # grains), no inner cylinder, filled to H = 0.3 R_s
    "split_bottom": {
        "geometry": {"kind": "split_bottom", "inner_radius": 0.0, "split_radius": 283.0,
                     "outer_radius": 350.0, "height": 85.0, "vertical_drift": 0.2,
                     "ring_boundary": "band"},
        "material": {"friction_angle": 30.0},
        "walk": {"substeps": 64, "max_steps": 2000},
        "grid": {"spacing": 0.75},
        "run": {"realizations": 8, "spots": 4000},
        "compare": {"exclude_bottom": 3.0, "exclude_top": 3.0, "exclude_boundary": 3.0},
    },
}


def defaults_for(kind: str) -> dict[str, dict[str, Any]]:
    out = copy.deepcopy(COMMON_DEFAULTS)
    for section, values in KIND_DEFAULTS[kind].items():
        out.setdefault(section, {}).update(copy.deepcopy(values))
    return out


DEFAULTS = defaults_for("silo")

_KIND_RULE = (str, lambda v: v in GEOMETRY_KINDS, "one of " + ", ".join(map(repr, GEOMETRY_KINDS)))

# (section, key) -> (type, rule, rule text). Types: float accepts integers, int does not
# accept floats or booleans.
COMMON_SCHEMA: dict[str, dict[str, tuple[type, Any, str]]] = {
    "spot": {"step": (float, _positive, "a spot step L > 0 (grain diameters)")},
    "walk": {
        "rule": (str, lambda v: v in WALK_RULES, "one of " + ", ".join(map(repr, WALK_RULES))),
        "max_steps": (int, _positive, "an integer >= 1"),
        "backward_fraction": (float, lambda v: 0 <= v < 0.5,
                              "a fraction in [0, 0.5) of slip-line steps taken against the bias"),
        "substeps": (int, _positive, "an integer >= 1 (sub-steps per spot step)"),
    },
    "grid": {"spacing": (float, _positive, "a bin spacing > 0 (grain diameters)")},
    "run": {
        "realizations": (int, lambda v: v >= 2, "an integer >= 2 (standard errors need two)"),
        "spots": (int, _positive, "an integer >= 1 (spots per realization)"),
        "seed": (int, _non_negative, "an integer >= 0"),
        "workers": (int, _non_negative, "an integer >= 0 (0: one per core)"),
        "first_realization": (int, _non_negative, "an integer >= 0 (spawn key of the first "
                              "realization)"),
        "target_field": (str, lambda v: True, "a field name, or \"\" for no target"),
        "target_rel_sem": (float, lambda v: 0 <= v < 1, "a relative standard error in [0, 1) "
                           "(0: no target)"),
    },
    "continuum": {"refine": (int, _non_negative, "an integer >= 0 (0: automatic)")},
    "compare": {
        "significance": (float, lambda v: 0 < v < 1, "a probability in (0, 1)"),
        "min_visits": (int, _non_negative, "an integer >= 0"),
    },
    "output": {
        "path": (str, lambda v: True, "a file path"),
        "figure": (bool, lambda v: True, "true or false"),
        "checkpoint_seconds": (float, _non_negative, "seconds >= 0 between checkpoint writes "
                               "(0: after every realization)"),
    },
}
# the closed cells (couette, linear_split_bottom): how spots start and how long they walk
_CLOSED_CELL = {
    "start": (str, lambda v: v in ("stationary", "uniform"),
              "'stationary' (from the continuum density) or 'uniform'"),
    "burn_in": (int, _non_negative, "an integer >= 0 (spot steps before recording)"),
    "steps": (int, _positive, "an integer >= 1 (recorded spot steps per spot)"),
}
_CLOSED_CELL_COMPARE = {"exclude_walls": (float, _non_negative,
                                          "a distance >= 0 (in units of L)")}
_SPOT_RADIUS = (float, lambda v: v >= 0.5, "a spot radius R_s >= 0.5 (grain diameters; "
                "a spot is at least a grain)")
_TRACER_SCHEMA = {
    "spot": {
        "radius": _SPOT_RADIUS,
        "free_volume": (float, lambda v: 0 < v <= GRAIN_AREA, f"a free area V_s in (0, "
                        f"{GRAIN_AREA:.4f}] d^2 (at most one grain, pi d^2/4)"),
        "influence": (str, lambda v: v in INFLUENCES, "one of "
                      + ", ".join(map(repr, INFLUENCES))),
        "packing_fraction": (float, lambda v: 0 < v < 1, "a packing fraction phi_p in (0, 1)"),
    },
    "tracers": {
        "count": (int, _non_negative, "an integer >= 0 (0: none, or set by packing_fraction)"),
        "packing_fraction": (float, lambda v: 0 <= v < 1, "an area fraction in [0, 1) "
                             "covered by tracer grains (0: use count)"),
        "initial": (str, lambda v: v in TRACER_STARTS, "one of "
                    + ", ".join(map(repr, TRACER_STARTS))),
        "sample_interval": (int, _positive, "an integer >= 1 (spots injected or walked "
                            "between trajectory samples)"),
    },
}
_TRACER_SCHEMA_3D = {
    "spot": {**_TRACER_SCHEMA["spot"],
             "free_volume": (float, lambda v: 0 < v <= GRAIN_VOLUME, f"a free volume V_s in "
                             f"(0, {GRAIN_VOLUME:.4f}] d^3 (at most one grain, pi d^3/6)")},
    "tracers": {**_TRACER_SCHEMA["tracers"],
                "packing_fraction": (float, lambda v: 0 <= v < 1, "a volume fraction in "
                                     "[0, 1) filled by tracer grains (0: use count)")},
}
KIND_SCHEMA: dict[str, dict[str, dict[str, tuple[type, Any, str]]]] = {
    "silo": {
        "geometry": {
            "kind": _KIND_RULE,
            "width": (float, _positive, "a width > 0 (grain diameters)"),
            "height": (float, _positive, "a height > 0 (grain diameters)"),
            "orifice_width": (float, _positive, "an orifice width > 0 (grain diameters)"),
            "orifice_center": (float, lambda v: math.isfinite(v), "a finite position"),
        },
        "flow": {"discharge": (float, _positive, "a grain discharge > 0 (grain areas per step)")},
        **_TRACER_SCHEMA,
        "compare": {
            "exclude_bottom": (float, _non_negative, "a distance >= 0 (in units of L)"),
            "exclude_top": (float, _non_negative, "a distance >= 0 (in units of L)"),
        },
    },
    "couette": {
        "geometry": {
            "kind": _KIND_RULE,
            "inner_radius": (float, _positive, "a radius > 0 (grain diameters)"),
            "outer_radius": (float, _positive, "a radius > inner_radius (grain diameters)"),
            "rotation": (int, lambda v: v in (1, -1), "+1 (inner wall turns counter-clockwise) "
                         "or -1"),
        },
        "material": {"friction_angle": (float, lambda v: 0 < v < 90,
                                        "an angle in (0, 90) degrees")},
        "couette": {**_CLOSED_CELL,
                    "theta_bins": (int, _positive, "an integer >= 1 (azimuthal bins)")},
        "compare": _CLOSED_CELL_COMPARE,
        **_TRACER_SCHEMA,
    },
    "linear_split_bottom": {
        "geometry": {
            "kind": _KIND_RULE,
            "width": (float, _positive, "a width > 0 (grain diameters)"),
            "height": (float, _positive, "a filling height > 0 (grain diameters)"),
            "alpha": (float, _positive, "alpha > 0 (lateral drift -alpha x toward the centre)"),
            "shear_drift": (float, _non_negative, "a drift >= 0 along y far from the centre"),
            "shear_width": (float, _positive, "a width > 0 of the tanh shear profile (d)"),
        },
        "linear": {**_CLOSED_CELL,
                   "tracer_length": (float, _positive, "a length > 0 (grain diameters) of the "
                                     "periodic tracer box along y, above 2 [spot] radius")},
        "compare": _CLOSED_CELL_COMPARE,
        **_TRACER_SCHEMA_3D,
    },
    "split_bottom": {
        "geometry": {
            "kind": _KIND_RULE,
            "inner_radius": (float, _non_negative, "a radius >= 0 (grain diameters; 0: no "
                             "inner cylinder)"),
            "split_radius": (float, _positive, "a radius between inner_radius and "
                             "outer_radius (grain diameters)"),
            "outer_radius": (float, _positive, "a radius > split_radius (grain diameters)"),
            "height": (float, _positive, "a filling height > 0 (grain diameters)"),
            "vertical_drift": (float, lambda v: 0 < v <= 1, "a vertical drift d_perp in "
                               "(0, 1] (spots rise L d_perp per step)"),
            "ring_boundary": (str, lambda v: v in RING_BOUNDARIES, "one of "
                              + ", ".join(map(repr, RING_BOUNDARIES))),
        },
        "material": {"friction_angle": (float, lambda v: 0 < v < 90,
                                        "an angle in (0, 90) degrees")},
        "compare": {
            "exclude_bottom": (float, _non_negative, "a distance >= 0 (in units of L)"),
            "exclude_top": (float, _non_negative, "a distance >= 0 (in units of L)"),
            "exclude_boundary": (float, _non_negative, "a distance >= 0 from the ring "
                                 "boundary (in part lengths L/sqrt(substeps))"),
        },
    },
}


def schema_for(kind: str) -> dict[str, dict[str, tuple[type, Any, str]]]:
    out = {section: dict(keys) for section, keys in COMMON_SCHEMA.items()}
    for section, keys in KIND_SCHEMA[kind].items():
        out.setdefault(section, {}).update(keys)
    return out


@dataclass(frozen=True)
class SiloGeometry:
    kind: str
    width: float
    height: float
    orifice_width: float
    orifice_center: float


@dataclass(frozen=True)
class CouetteGeometry:
    kind: str
    inner_radius: float
    outer_radius: float
    rotation: int


@dataclass(frozen=True)
class LinearGeometry:
    kind: str
    width: float
    height: float
    alpha: float
    shear_drift: float
    shear_width: float


@dataclass(frozen=True)
class SplitBottomGeometry:
    kind: str
    inner_radius: float
    split_radius: float
    outer_radius: float
    height: float
    vertical_drift: float
    ring_boundary: str


@dataclass(frozen=True)
class LinearConfig:
    start: str
    burn_in: int
    steps: int
    tracer_length: float


@dataclass(frozen=True)
class SpotConfig:
    step: float
    radius: float | None = None             # silo, couette, linear_split_bottom
    free_volume: float | None = None        # d^2 (silo, couette) or d^3 (linear_split_bottom)
    influence: str | None = None            # silo, couette, linear_split_bottom
    packing_fraction: float | None = None   # silo, couette, linear_split_bottom


@dataclass(frozen=True)
class TracersConfig:
    count: int
    packing_fraction: float
    initial: str
    sample_interval: int

    def number(self, size: float, grain: float = GRAIN_AREA) -> int:
        """Tracers in a cell of ``size`` (an area, or a volume with ``grain`` =
        ``GRAIN_VOLUME``): ``count``, or as many grains as fill its ``packing_fraction``."""
        if self.packing_fraction > 0:
            return int(round(self.packing_fraction * size / grain))
        return self.count


@dataclass(frozen=True)
class WalkConfig:
    rule: str
    max_steps: int
    backward_fraction: float
    substeps: int


@dataclass(frozen=True)
class FlowConfig:
    discharge: float


@dataclass(frozen=True)
class MaterialConfig:
    friction_angle: float           # degrees


@dataclass(frozen=True)
class CouetteConfig:
    start: str
    burn_in: int
    steps: int
    theta_bins: int


@dataclass(frozen=True)
class GridConfig:
    spacing: float


@dataclass(frozen=True)
class RunConfig:
    realizations: int
    spots: int
    seed: int
    workers: int
    first_realization: int
    target_field: str
    target_rel_sem: float


@dataclass(frozen=True)
class ContinuumConfig:
    refine: int


@dataclass(frozen=True)
class CompareConfig:
    significance: float
    min_visits: int
    exclude_bottom: float | None = None     # silo, split_bottom
    exclude_top: float | None = None        # silo, split_bottom
    exclude_walls: float | None = None      # couette, linear_split_bottom
    exclude_boundary: float | None = None   # split_bottom


@dataclass(frozen=True)
class OutputConfig:
    path: str
    figure: bool
    checkpoint_seconds: float


@dataclass(frozen=True)
class Config:
    geometry: SiloGeometry | CouetteGeometry | LinearGeometry | SplitBottomGeometry
    spot: SpotConfig
    walk: WalkConfig
    grid: GridConfig
    run: RunConfig
    continuum: ContinuumConfig
    compare: CompareConfig
    output: OutputConfig
    flow: FlowConfig | None = None              # silo
    material: MaterialConfig | None = None      # couette, split_bottom
    couette: CouetteConfig | None = None        # couette
    linear: LinearConfig | None = None          # linear_split_bottom
    tracers: TracersConfig | None = None        # silo, couette, linear_split_bottom

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """The configuration as nested dicts, without the sections and keys its geometry
        kind does not have."""
        return {name: {k: v for k, v in dataclasses.asdict(section).items() if v is not None}
                for name, section in ((f.name, getattr(self, f.name))
                                      for f in dataclasses.fields(self)) if section is not None}

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    def replace(self, **sections) -> "Config":
        """A copy with some keys changed, e.g. ``cfg.replace(run={"realizations": 4})``;
        validated like any other configuration."""
        raw = self.to_dict()
        for section, values in sections.items():
            raw.setdefault(section, {}).update(values)
        return from_dict(raw)


_SECTION_CLASSES = {"spot": SpotConfig, "walk": WalkConfig, "grid": GridConfig,
                    "run": RunConfig, "continuum": ContinuumConfig, "compare": CompareConfig,
                    "output": OutputConfig, "flow": FlowConfig, "material": MaterialConfig,
                    "couette": CouetteConfig, "linear": LinearConfig,
                    "tracers": TracersConfig}
_GEOMETRY_CLASSES = {"silo": SiloGeometry, "couette": CouetteGeometry,
                     "linear_split_bottom": LinearGeometry, "split_bottom": SplitBottomGeometry}


def _fmt(value) -> str:
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def _coerce(schema: dict, section: str, key: str, value):
    kind, rule, allowed = schema[section][key]
    where = f"[{section}] {key} = {_fmt(value)}"
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}: wrong type, must be a number: {allowed}")
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(f"{where}: must be finite: {allowed}")
    elif kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: wrong type, must be an integer: {allowed}")
    elif not isinstance(value, kind):
        raise ConfigError(f"{where}: wrong type, must be {allowed}")
    if not rule(value):
        raise ConfigError(f"{where}: must be {allowed}")
    return value


def _kind_of(raw: dict, default: str = "silo") -> str:
    geometry = raw.get("geometry", {}) if isinstance(raw, dict) else {}
    kind = geometry.get("kind", default) if isinstance(geometry, dict) else default
    _coerce({"geometry": {"kind": _KIND_RULE}}, "geometry", "kind", kind)
    return kind


def _check_keys(raw: dict, kind: str) -> None:
    if not isinstance(raw, dict):
        raise ConfigError("run file: must be a TOML table of sections")
    schema = schema_for(kind)
    for section, values in raw.items():
        if section not in schema:
            other = [k for k in GEOMETRY_KINDS if section in KIND_SCHEMA[k]]
            if other:
                raise ConfigError(f"[{section}]: belongs to geometry kind {other[0]!r}, not "
                                  f"{kind!r}; sections for {kind!r}: " + ", ".join(schema))
            raise ConfigError(f"[{section}]: unknown section; allowed sections: "
                              + ", ".join(schema))
        if not isinstance(values, dict):
            raise ConfigError(f"{section} = {_fmt(values)}: must be a [{section}] table")
        for key in values:
            if key not in schema[section]:
                raise ConfigError(f"[{section}] {key}: unknown key for geometry kind {kind!r}; "
                                  f"allowed keys in [{section}]: " + ", ".join(schema[section]))


def merge(base: dict, override: dict) -> dict:
    """``override`` layered over ``base`` (a new dict; unknown keys are rejected)."""
    _check_keys(override, _kind_of(override, _kind_of(base)))
    out = copy.deepcopy(base)
    for section, values in override.items():
        out.setdefault(section, {}).update(values)
    return out


def _check_silo(c: Config) -> None:
    g = c.geometry
    half = g.width / 2.0
    if g.orifice_width > g.width:
        raise ConfigError(f"[geometry] orifice_width = {_fmt(g.orifice_width)}: must not exceed "
                          f"[geometry] width = {_fmt(g.width)}")
    lo, hi = g.orifice_center - g.orifice_width / 2, g.orifice_center + g.orifice_width / 2
    if lo < -half - 1e-12 or hi > half + 1e-12:
        raise ConfigError(f"[geometry] orifice_center = {_fmt(g.orifice_center)}: the orifice "
                          f"[{lo:g}, {hi:g}] must lie between the walls at x = ±{half:g}")
    _check_box(c)
    if c.walk.rule != "seed":
        raise ConfigError(f"[walk] rule = {_fmt(c.walk.rule)}: the silo has no stress field "
                          f"for the slip-line rule yet; allowed for kind 'silo': 'seed'")
    if c.walk.substeps != 1:
        raise ConfigError(f"[walk] substeps = {c.walk.substeps}: the silo walk takes whole "
                          f"steps; allowed for kind 'silo': 1")
    _check_tracers(c, g.width * g.height, f"{g.width:g} x {g.height:g} d silo",
                   "half the smaller of width and height", min(g.width, g.height) / 2)


def _check_tracers(c: Config, area: float, cell: str, limit_words: str, limit: float,
                   grain: float = GRAIN_AREA, components: int = 2) -> None:
    """[tracers] and the spot's influence in a cell of ``area`` (``cell`` in words; a
    volume with ``grain`` = ``GRAIN_VOLUME``): the tracers fit at the packing fraction,
    R_s < ``limit``, the samples (``components`` per tracer) fit in memory."""
    t, s = c.tracers, c.spot
    if t.count and t.packing_fraction:
        raise ConfigError(f"[tracers] count = {t.count}, packing_fraction = "
                          f"{_fmt(t.packing_fraction)}: give one of them, the other 0")
    n = t.number(area, grain)
    fit = int(s.packing_fraction * area / grain)
    if n > fit:
        key = "packing_fraction" if t.packing_fraction else "count"
        raise ConfigError(f"[tracers] {key} = {_fmt(getattr(t, key))}: {n} tracer grains do "
                          f"not fit; at most {fit} fit in the {cell} at [spot] "
                          f"packing_fraction = {_fmt(s.packing_fraction)}")
    if s.radius >= limit:
        raise ConfigError(f"[spot] radius = {_fmt(s.radius)}: must be below {limit_words} "
                          f"({limit:g})")
    samples = c.run.spots // t.sample_interval + 2
    size = 8 * components * n * samples
    if n and size > MAX_TRAJECTORY_BYTES:
        raise ConfigError(f"[tracers] sample_interval = {t.sample_interval}: {samples} samples "
                          f"of {n} tracers take {size / 2**30:.1f} GiB, more than "
                          f"{MAX_TRAJECTORY_BYTES / 2**30:g} GiB; sample less often")


def _check_couette(c: Config) -> None:
    g, L = c.geometry, c.spot.step
    if g.outer_radius <= g.inner_radius:
        raise ConfigError(f"[geometry] outer_radius = {_fmt(g.outer_radius)}: must exceed "
                          f"[geometry] inner_radius = {_fmt(g.inner_radius)}")
    gap = g.outer_radius - g.inner_radius
    if L >= gap:
        raise ConfigError(f"[spot] step = {_fmt(L)}: must be smaller than the gap "
                          f"outer_radius - inner_radius = {gap:g}")
    if c.grid.spacing > gap:
        raise ConfigError(f"[grid] spacing = {_fmt(c.grid.spacing)}: must not exceed the gap "
                          f"outer_radius - inner_radius = {gap:g}")
    if c.walk.backward_fraction and c.walk.rule != "slipline":
        raise ConfigError(f"[walk] backward_fraction = {_fmt(c.walk.backward_fraction)}: "
                          f"applies to the slip-line rule only; with rule 'seed' it must be 0")
    _check_tracers(c, math.pi * (g.outer_radius ** 2 - g.inner_radius ** 2),
                   f"annulus {g.inner_radius:g} < r < {g.outer_radius:g} d",
                   "half the gap outer_radius - inner_radius", gap / 2)


def _check_box(c: Config) -> None:
    """A box cell (silo, linear split-bottom): a step and a bin fit inside it."""
    g, L = c.geometry, c.spot.step
    if L >= min(g.width, g.height) / 2:
        raise ConfigError(f"[spot] step = {_fmt(L)}: must be below half the smaller of "
                          f"width and height ({min(g.width, g.height) / 2:g}), or spots "
                          f"cross the cell in one step")
    for name, extent in (("width", g.width), ("height", g.height)):
        if c.grid.spacing > extent:
            raise ConfigError(f"[grid] spacing = {_fmt(c.grid.spacing)}: must not exceed "
                              f"[geometry] {name} = {_fmt(extent)}")


def _check_linear(c: Config) -> None:
    _check_box(c)
    if c.walk.rule != "seed":
        raise ConfigError(f"[walk] rule = {_fmt(c.walk.rule)}: the linear cell has a "
                          f"prescribed drift, not a stress field; allowed: 'seed'")
    g, length = c.geometry, c.linear.tracer_length
    if c.tracers.number(g.width * g.height * length, GRAIN_VOLUME) and \
            c.spot.radius >= length / 2:
        raise ConfigError(f"[linear] tracer_length = {_fmt(length)}: must exceed twice "
                          f"[spot] radius = {_fmt(c.spot.radius)} (the tracer box is periodic "
                          f"in y, and a spot must not reach a tracer twice)")
    _check_tracers(c, g.width * g.height * length,
                   f"{g.width:g} x {length:g} x {g.height:g} d tracer box",
                   "half the smaller of width and height", min(g.width, g.height) / 2,
                   GRAIN_VOLUME, 3)


def _check_split_bottom(c: Config) -> None:
    g, L = c.geometry, c.spot.step
    if not g.inner_radius < g.split_radius < g.outer_radius:
        raise ConfigError(f"[geometry] split_radius = {_fmt(g.split_radius)}: the split must "
                          f"lie between the walls, inner_radius = {_fmt(g.inner_radius)} < "
                          f"split_radius < outer_radius = {_fmt(g.outer_radius)}")
    gap = min(g.split_radius - g.inner_radius, g.outer_radius - g.split_radius)
    if L >= gap or L >= g.height / 2:
        raise ConfigError(f"[spot] step = {_fmt(L)}: must be below the distance from the split "
                          f"to the nearer wall ({gap:g}) and half the filling height "
                          f"({g.height / 2:g})")
    if c.grid.spacing > min(gap, g.height):
        raise ConfigError(f"[grid] spacing = {_fmt(c.grid.spacing)}: must not exceed the "
                          f"distance from the split to the nearer wall or the height "
                          f"({min(gap, g.height):g})")
    if c.walk.backward_fraction and c.walk.rule != "slipline":
        raise ConfigError(f"[walk] backward_fraction = {_fmt(c.walk.backward_fraction)}: "
                          f"applies to the slip-line rule only; with rule 'seed' it must be 0")
    from .split_bottom import crossing_steps
    mean, _ = crossing_steps(g.height, L, g.vertical_drift)
    if c.walk.max_steps < mean:
        raise ConfigError(f"[geometry] vertical_drift = {_fmt(g.vertical_drift)}: spots need "
                          f"{mean:.0f} steps on average to rise through height = "
                          f"{_fmt(g.height)} d, more than [walk] max_steps = "
                          f"{c.walk.max_steps}; raise vertical_drift or max_steps")
    cmp = c.compare
    if (cmp.exclude_bottom + cmp.exclude_top) * L >= g.height:
        raise ConfigError(f"[compare] exclude_bottom = {_fmt(cmp.exclude_bottom)}, exclude_top "
                          f"= {_fmt(cmp.exclude_top)}: together {cmp.exclude_bottom + cmp.exclude_top:g} "
                          f"L = {(cmp.exclude_bottom + cmp.exclude_top) * L:g} d leave nothing of "
                          f"height = {_fmt(g.height)} d to compare")
    if g.ring_boundary == "torque":
        from .torque_minimization import band, max_open_height
        h_max = max_open_height(g.split_radius)
        if g.height >= h_max:
            raise ConfigError(f"[geometry] ring_boundary = 'torque': height = {_fmt(g.height)} "
                              f"d has no open torque-minimisation band (it exists up to "
                              f"{h_max:.4g} d = {h_max / g.split_radius:.4f} split_radius)")
        lowest = float(band(g.split_radius, g.height).r.min())
        if lowest <= g.inner_radius + L:
            raise ConfigError(f"[geometry] ring_boundary = 'torque': the torque band (computed "
                              f"without an inner cylinder) reaches r = {lowest:.4g} d, within a "
                              f"step of inner_radius = {_fmt(g.inner_radius)}; use 'band' or "
                              f"'split', or a smaller inner_radius")


_CONSISTENCY = {"silo": _check_silo, "couette": _check_couette,
                "linear_split_bottom": _check_linear, "split_bottom": _check_split_bottom}


def from_dict(raw: dict) -> Config:
    """Validate a complete nested dict (defaults already applied) into a ``Config``."""
    kind = _kind_of(raw)
    _check_keys(raw, kind)
    schema = schema_for(kind)
    sections = {}
    for section, keys in schema.items():
        values = raw.get(section, {})
        missing = [k for k in keys if k not in values]
        if missing:
            raise ConfigError(f"[{section}] {missing[0]}: missing")
        cls = _GEOMETRY_CLASSES[kind] if section == "geometry" else _SECTION_CLASSES[section]
        sections[section] = cls(**{k: _coerce(schema, section, k, values[k]) for k in keys})
    cfg = Config(**sections)
    _CONSISTENCY[kind](cfg)
    r = cfg.run
    if bool(r.target_field) != (r.target_rel_sem > 0):
        raise ConfigError(f"[run] target_field = {_fmt(r.target_field)}, target_rel_sem = "
                          f"{_fmt(r.target_rel_sem)}: give both (a field and a relative "
                          f"standard error > 0) or neither")
    return cfg


def parse_assignment(text: str) -> tuple[str, str, Any]:
    """Parse ``section.key=value`` (value in TOML syntax; a bare word is a string)."""
    if "=" not in text or "." not in text.split("=", 1)[0]:
        raise ConfigError(f"--set {text!r}: must look like section.key=value, "
                          f"e.g. spot.step=4")
    name, value_text = text.split("=", 1)
    section, key = (part.strip() for part in name.split(".", 1))
    try:
        value = tomllib.loads(f"v = {value_text.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = value_text.strip()
    return section, key, value


def read_run_file(path: str | os.PathLike) -> dict:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(f"run file {os.fspath(path)!r}: no such file") from None
    except IsADirectoryError:
        raise ConfigError(f"run file {os.fspath(path)!r}: is a directory") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"run file {os.fspath(path)!r}: not valid TOML: {exc}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"run file {os.fspath(path)!r}: not a text file") from None


def load(run_file: str | os.PathLike | None = None, assignments: list[str] = ()) -> Config:
    """Defaults of the geometry kind, then the run file (if any), then ``section.key=value``
    assignments. The kind comes from the last of these that names it (default: silo)."""
    return from_dict(load_raw(run_file, assignments))


def load_raw(run_file: str | os.PathLike | None = None, assignments: list[str] = ()) -> dict:
    """What ``load`` validates: the layered settings as a nested dict (keys checked)."""
    layers = [read_run_file(run_file)] if run_file is not None else []
    for text in assignments:
        section, key, value = parse_assignment(text)
        layers.append({section: {key: value}})
    kind = "silo"
    for layer in layers:
        kind = _kind_of(layer, kind)
    raw = defaults_for(kind)
    for layer in layers:
        raw = merge(raw, layer)
    return raw


def differences(a: Config, b: Config, ignore: dict[str, tuple[str, ...]] = {}) -> list[str]:
    """The ``section.key`` names whose values differ between ``a`` and ``b``, without the
    ``ignore``d keys of each section (an empty tuple ignores the whole section)."""
    da, db = a.to_dict(), b.to_dict()
    out = []
    for section in list(da) + [s for s in db if s not in da]:
        skip = ignore.get(section)
        if skip == ():
            continue
        sa, sb = da.get(section, {}), db.get(section, {})
        out += [f"{section}.{key}" for key in list(sa) + [k for k in sb if k not in sa]
                if key not in (skip or ()) and sa.get(key) != sb.get(key)]
    return out
