"""The geometries a run can use, by ``[geometry] kind``.

A geometry is built from a ``Config`` (``from_config``) and offers:

- ``FIELDS``: field name → (units, description) of what it estimates;
- ``describe()``: one line for the run banner;
- ``grid``: the bins (``mcspot.grid.Grid``);
- ``walk(rng, n_spots)``: one realization's kernel sums, with ``occupancy`` (credits per bin)
  and ``counters()``: whole-number tallies (``spot_steps`` among them), summed over
  realizations;
- optionally ``realization_scalars(sums)``: numbers kept per realization (name → float,
  e.g. b_p; none without it);
- ``fields(sums)``: that realization's estimate of each of ``FIELDS``;
- ``continuum(refine)``: (continuum fields on ``grid``, refinement used);
- ``NUISANCE`` and ``nuisance_response(refine)``: the name of the one constant the continuum
  limit leaves open (docs/physics.md §5) and field → ∂field/∂(that constant);
- ``comparison_mask(compare, field)``: bins that ``compare`` uses for ``field`` ("": any),
  given the [compare] config,
  and ``comparison_region(compare)``: those bins in words;
- ``analysis(fields, continuum)``: geometry-specific numbers for ``compare`` and ``info``
  (e.g. the Couette decay length), a JSON-ready dict, also stored as ``/analysis``;
- optionally ``warnings()``: lines the run prints before it starts (settings that still
  give a meaningful run, with the numbers).
"""
from __future__ import annotations

from functools import lru_cache

from .config import Config
from .couette import Couette
from .linear_cell import LinearSplitBottom
from .silo import Silo
from .split_bottom import SplitBottom

GEOMETRIES = {"silo": Silo, "couette": Couette, "linear_split_bottom": LinearSplitBottom,
              "split_bottom": SplitBottom}


@lru_cache(maxsize=4)
def make_geometry(cfg: Config):
    """The geometry of ``cfg``, cached per process: a worker running many realizations
    builds the drift tables and the continuum solution (split-bottom R_b iteration) once."""
    return GEOMETRIES[cfg.geometry.kind].from_config(cfg)
