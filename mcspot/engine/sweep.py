"""Parameter sweeps: a list of values for a key (in the run file, or ``--sweep
section.key=v1,v2,...``) makes one run per value; several lists make all combinations.

Each point is an ordinary result file, ``FOLDER/point-NNN.h5``, and ``FOLDER/index.json``
lists the points: their file, the swept values, the full configuration, and their status
(pending, complete, incomplete, failed). The points run one after another on one executor;
``mcspot run --resume FOLDER`` continues the points that are not complete.
"""
from __future__ import annotations

import copy
import itertools
import json
import os

from ..config import Config, ConfigError, defaults_for, from_dict, merge, parse_assignment
from ..io.results import ResultFileError, remove_quietly

INDEX = "index.json"


def expand(raw: dict, sweeps: list[str] = ()) -> list[tuple[dict, Config]]:
    """The points of the layered settings ``raw`` (lists are sweep axes) and ``sweeps``:
    (swept values by ``section.key``, validated configuration) each."""
    axes = {f"{section}.{key}": value for section, values in raw.items()
            for key, value in values.items() if isinstance(value, list)}
    for text in sweeps:
        name, _, values = text.partition("=")
        section, key, _ = parse_assignment(f"{name}=0")
        merge({}, {section: {key: 0}})                  # rejects unknown keys
        axes[f"{section}.{key}"] = [parse_assignment(f"{name}={v}")[2] for v in values.split(",")]
    for name, values in axes.items():
        if not values:
            raise ConfigError(f"{name} = []: a sweep needs at least one value")
    points = []
    for combination in itertools.product(*axes.values()):
        point = copy.deepcopy(raw)
        values = dict(zip(axes, combination))
        for name, value in values.items():
            section, key = name.split(".", 1)
            point[section][key] = value
        try:
            points.append((values, from_dict(point)))
        except ConfigError as exc:
            if not values:          # no sweep: the one run's own message
                raise
            raise ConfigError(f"sweep point {_label(values)}: {exc}") from None
    return points


def _label(values: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in values.items())


def point_file(i: int) -> str:
    return f"point-{i:03d}.h5"


def is_sweep_folder(path) -> bool:
    return os.path.isfile(os.path.join(path, INDEX))


def new_index(points: list[tuple[dict, Config]]) -> dict:
    return {"program": "mcspot", "axes": list(points[0][0]) if points else [],
            "points": [{"file": point_file(i), "values": values, "status": "pending",
                        "realizations": 0, "config": cfg.to_dict()}
                       for i, (values, cfg) in enumerate(points)]}


def read_index(folder) -> dict:
    path = os.path.join(folder, INDEX)
    try:
        with open(path) as fh:
            index = json.load(fh)
        for entry in index["points"]:
            entry["config_obj"] = from_dict(merge(defaults_for(entry["config"]["geometry"]["kind"]),
                                                   entry["config"]))
        return index
    except OSError as exc:
        raise ResultFileError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except (ValueError, KeyError, TypeError, ConfigError) as exc:
        raise ResultFileError(f"{path}: not an mcspot sweep index ({type(exc).__name__}: "
                              f"{exc})") from None


def write_index(folder, index: dict) -> None:
    """Write the index atomically (temporary name, then rename)."""
    path = os.path.join(folder, INDEX)
    tmp = f"{path}.tmp-{os.getpid()}"
    data = {**index, "points": [{k: v for k, v in e.items() if k != "config_obj"}
                                for e in index["points"]]}
    try:
        with open(tmp, "w") as fh:
            json.dump(data, fh, indent=2)
        os.replace(tmp, path)
    except OSError as exc:
        remove_quietly(tmp)
        raise ResultFileError(f"{path}: cannot write: {exc.strerror or exc}") from None
