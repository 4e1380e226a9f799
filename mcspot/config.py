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


# The embedded default run: the 2D flat-bottom silo. runs/silo.toml holds the same settings
# (a test keeps the two equal).
DEFAULTS: dict[str, dict[str, Any]] = {
    "geometry": {"kind": "silo", "width": 60.0, "height": 90.0,
                 "orifice_width": 6.0, "orifice_center": 0.0},
    "spot": {"step": 3.0},
    "walk": {"rule": "seed", "max_steps": 100_000},
    "flow": {"discharge": 1.0},
    "grid": {"spacing": 2.0},
    "run": {"realizations": 64, "spots": 1_000_000, "seed": 2026, "workers": 0,
            "first_realization": 0, "target_field": "", "target_rel_sem": 0.0},
    "continuum": {"refine": 0},
    "compare": {"significance": 1e-3, "exclude_bottom": 5.0, "exclude_top": 4.0,
                "min_visits": 1000},
    "output": {"path": "", "figure": True, "checkpoint_seconds": 5.0},
}

GEOMETRY_KINDS = ("silo",)
WALK_RULES = ("seed",)


def _positive(v):
    return v > 0


def _non_negative(v):
    return v >= 0


# (section, key) -> (type, rule, rule text). Types: float accepts integers, int does not
# accept floats or booleans.
SCHEMA: dict[str, dict[str, tuple[type, Any, str]]] = {
    "geometry": {
        "kind": (str, lambda v: v in GEOMETRY_KINDS, "one of " + ", ".join(map(repr, GEOMETRY_KINDS))),
        "width": (float, _positive, "a width > 0 (grain diameters)"),
        "height": (float, _positive, "a height > 0 (grain diameters)"),
        "orifice_width": (float, _positive, "an orifice width > 0 (grain diameters)"),
        "orifice_center": (float, lambda v: math.isfinite(v), "a finite position"),
    },
    "spot": {"step": (float, _positive, "a spot step L > 0 (grain diameters)")},
    "walk": {
        "rule": (str, lambda v: v in WALK_RULES, "one of " + ", ".join(map(repr, WALK_RULES))),
        "max_steps": (int, _positive, "an integer >= 1"),
    },
    "flow": {"discharge": (float, _positive, "a grain discharge > 0 (grain areas per step)")},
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
        "exclude_bottom": (float, _non_negative, "a distance >= 0 (in units of L)"),
        "exclude_top": (float, _non_negative, "a distance >= 0 (in units of L)"),
        "min_visits": (int, _non_negative, "an integer >= 0"),
    },
    "output": {
        "path": (str, lambda v: True, "a file path"),
        "figure": (bool, lambda v: True, "true or false"),
        "checkpoint_seconds": (float, _non_negative, "seconds >= 0 between checkpoint writes "
                               "(0: after every realization)"),
    },
}


@dataclass(frozen=True)
class GeometryConfig:
    kind: str
    width: float
    height: float
    orifice_width: float
    orifice_center: float


@dataclass(frozen=True)
class SpotConfig:
    step: float


@dataclass(frozen=True)
class WalkConfig:
    rule: str
    max_steps: int


@dataclass(frozen=True)
class FlowConfig:
    discharge: float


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
    exclude_bottom: float
    exclude_top: float
    min_visits: int


@dataclass(frozen=True)
class OutputConfig:
    path: str
    figure: bool
    checkpoint_seconds: float


@dataclass(frozen=True)
class Config:
    geometry: GeometryConfig
    spot: SpotConfig
    walk: WalkConfig
    flow: FlowConfig
    grid: GridConfig
    run: RunConfig
    continuum: ContinuumConfig
    compare: CompareConfig
    output: OutputConfig

    def to_dict(self) -> dict[str, dict[str, Any]]:
        return dataclasses.asdict(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    def replace(self, **sections) -> "Config":
        """A copy with some keys changed, e.g. ``cfg.replace(run={"realizations": 4})``;
        validated like any other configuration."""
        raw = self.to_dict()
        for section, values in sections.items():
            raw.setdefault(section, {}).update(values)
        return from_dict(raw)


_SECTION_CLASSES = {"geometry": GeometryConfig, "spot": SpotConfig, "walk": WalkConfig,
                    "flow": FlowConfig, "grid": GridConfig, "run": RunConfig,
                    "continuum": ContinuumConfig, "compare": CompareConfig,
                    "output": OutputConfig}


def _fmt(value) -> str:
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def _coerce(section: str, key: str, value):
    kind, rule, allowed = SCHEMA[section][key]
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


def _check_keys(raw: dict) -> None:
    if not isinstance(raw, dict):
        raise ConfigError("run file: must be a TOML table of sections")
    for section, values in raw.items():
        if section not in SCHEMA:
            raise ConfigError(f"[{section}]: unknown section; allowed sections: "
                              + ", ".join(SCHEMA))
        if not isinstance(values, dict):
            raise ConfigError(f"{section} = {_fmt(values)}: must be a [{section}] table")
        for key in values:
            if key not in SCHEMA[section]:
                raise ConfigError(f"[{section}] {key}: unknown key; allowed keys in [{section}]: "
                                  + ", ".join(SCHEMA[section]))


def merge(base: dict, override: dict) -> dict:
    """``override`` layered over ``base`` (a new dict; unknown keys are rejected)."""
    _check_keys(override)
    out = copy.deepcopy(base)
    for section, values in override.items():
        out.setdefault(section, {}).update(values)
    return out


def _check_consistency(c: Config) -> None:
    g, L = c.geometry, c.spot.step
    half = g.width / 2.0
    if g.orifice_width > g.width:
        raise ConfigError(f"[geometry] orifice_width = {_fmt(g.orifice_width)}: must not exceed "
                          f"[geometry] width = {_fmt(g.width)}")
    lo, hi = g.orifice_center - g.orifice_width / 2, g.orifice_center + g.orifice_width / 2
    if lo < -half - 1e-12 or hi > half + 1e-12:
        raise ConfigError(f"[geometry] orifice_center = {_fmt(g.orifice_center)}: the orifice "
                          f"[{lo:g}, {hi:g}] must lie between the walls at x = ±{half:g}")
    if L >= min(g.width, g.height) / 2:
        raise ConfigError(f"[spot] step = {_fmt(L)}: must be below half the smaller of "
                          f"width and height ({min(g.width, g.height) / 2:g}), or spots "
                          f"cross the cell in one step")
    for name, extent in (("width", g.width), ("height", g.height)):
        if c.grid.spacing > extent:
            raise ConfigError(f"[grid] spacing = {_fmt(c.grid.spacing)}: must not exceed "
                              f"[geometry] {name} = {_fmt(extent)}")
    r = c.run
    if bool(r.target_field) != (r.target_rel_sem > 0):
        raise ConfigError(f"[run] target_field = {_fmt(r.target_field)}, target_rel_sem = "
                          f"{_fmt(r.target_rel_sem)}: give both (a field and a relative "
                          f"standard error > 0) or neither")


def from_dict(raw: dict) -> Config:
    """Validate a complete nested dict (defaults already applied) into a ``Config``."""
    _check_keys(raw)
    sections = {}
    for section, cls in _SECTION_CLASSES.items():
        values = raw.get(section, {})
        missing = [k for k in SCHEMA[section] if k not in values]
        if missing:
            raise ConfigError(f"[{section}] {missing[0]}: missing")
        sections[section] = cls(**{k: _coerce(section, k, values[k]) for k in SCHEMA[section]})
    cfg = Config(**sections)
    _check_consistency(cfg)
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
    """Defaults, then the run file (if any), then ``section.key=value`` assignments."""
    return from_dict(load_raw(run_file, assignments))


def load_raw(run_file: str | os.PathLike | None = None, assignments: list[str] = ()) -> dict:
    """What ``load`` validates: the layered settings as a nested dict (keys checked)."""
    raw = copy.deepcopy(DEFAULTS)
    if run_file is not None:
        raw = merge(raw, read_run_file(run_file))
    for text in assignments:
        section, key, value = parse_assignment(text)
        raw = merge(raw, {section: {key: value}})
    return raw


def differences(a: Config, b: Config, ignore: dict[str, tuple[str, ...]] = {}) -> list[str]:
    """The ``section.key`` names whose values differ between ``a`` and ``b``, without the
    ``ignore``d keys of each section (an empty tuple ignores the whole section)."""
    da, db = a.to_dict(), b.to_dict()
    out = []
    for section in SCHEMA:
        skip = ignore.get(section)
        if skip == ():
            continue
        out += [f"{section}.{key}" for key in SCHEMA[section]
                if key not in (skip or ()) and da[section][key] != db[section][key]]
    return out
