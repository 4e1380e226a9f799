"""Run a configuration to an HDF5 result file: ensemble, continuum, write."""
from __future__ import annotations

import os

import numpy as np

from .config import Config
from .ensemble import EnsembleResult, RunInterrupted, run_ensemble
from .geometry import make_geometry
from .io import write_result


def default_output_path(cfg: Config, run_file: str | os.PathLike | None) -> str:
    if cfg.output.path:
        return cfg.output.path
    stem = os.path.splitext(os.path.basename(run_file))[0] if run_file else cfg.geometry.kind
    return f"{stem}.h5"


def save(cfg: Config, path, result: EnsembleResult, continuum, response, refine: int) -> None:
    geometry = make_geometry(cfg)
    n = result.realizations
    write_result(
        path, cfg, geometry.grid, result.stats, geometry.FIELDS, result.visits, continuum,
        {"method": "finite volumes, central fluxes, Richardson-extrapolated from two grids",
         "refine": refine}, geometry.NUISANCE, response,
        {**result.counters, "compute_seconds": result.compute_seconds,
         "wall_seconds": result.wall_seconds},
        np.arange(n, dtype=np.int64)[:, None], result.per_realization_steps,
        complete=result.complete)


def run(cfg: Config, path, workers: int | None = None, progress=None) -> EnsembleResult:
    """Run ``cfg`` and write ``path``. If interrupted, the finished realizations are written
    (marked incomplete) before ``RunInterrupted`` propagates."""
    geometry = make_geometry(cfg)
    continuum, refine = geometry.continuum(cfg.continuum.refine)
    response = geometry.nuisance_response(refine)
    try:
        result = run_ensemble(cfg, workers, progress)
    except RunInterrupted as stop:
        if stop.result.realizations >= 1:
            save(cfg, path, stop.result, continuum, response, refine)
        raise
    save(cfg, path, result, continuum, response, refine)
    return result
