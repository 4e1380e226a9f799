"""The geometries a run can use, by ``[geometry] kind``.

A geometry is built from a ``Config`` (``from_config``) and offers:

- ``FIELDS``: field name → (units, description) of what it estimates;
- ``grid``: the bins (``mcspot.grid.Grid``);
- ``walk(rng, n_spots)``: one realization's kernel sums, with ``occupancy`` (credits per bin);
- ``counters(sums)``: whole-number tallies (``spot_steps`` among them), summed over realizations;
- ``fields(sums)``: that realization's estimate of each of ``FIELDS``;
- ``continuum(refine)``: (continuum fields on ``grid``, refinement used);
- ``source_offset_response(refine)``: field → ∂field/∂δ, or {} where there is no source;
- ``comparison_mask(exclude_bottom, exclude_top)``: bins that ``compare`` uses.
"""
from __future__ import annotations

from .config import Config
from .silo import Silo

GEOMETRIES = {"silo": Silo}


def make_geometry(cfg: Config):
    return GEOMETRIES[cfg.geometry.kind].from_config(cfg)
