"""The geometries, one module each; importing this package imports every module in it,
and each registers its geometry (``mcspot.registry``): a new geometry is a new file here.
``make_geometry(cfg)`` builds the geometry of a configuration."""
from __future__ import annotations

import importlib
import pkgutil
from functools import lru_cache

from .. import registry

for _module in sorted(m.name for m in pkgutil.iter_modules(__path__)):
    if _module != "base":
        importlib.import_module(f"{__name__}.{_module}")


@lru_cache(maxsize=4)
def make_geometry(cfg):
    """The geometry of ``cfg``, cached per process: a worker running many realizations
    builds the drift tables and the continuum solution (split-bottom R_b iteration) once."""
    return registry.geometry_class(cfg.kind).from_config(cfg)
