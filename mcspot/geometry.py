"""The geometries a run can use, by ``[geometry] kind``."""
from __future__ import annotations

from .config import Config
from .silo import Silo

GEOMETRIES = {"silo": Silo}


def make_geometry(cfg: Config):
    return GEOMETRIES[cfg.geometry.kind].from_config(cfg)
