"""Old module names keep working, with a warning: ``import mcspot.torque_minimization``
(as the README showed before the package was layered) gives
``mcspot.physics.torque_minimization`` and a ``DeprecationWarning`` naming the new place.
``mcspot.run`` is the API's function now; the old module is ``mcspot.engine.runner``."""
from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
import warnings

RENAMED = {
    "adaptive": "engine.adaptive", "cells": "geometries.base", "compare": "analysis.compare",
    "continuum": "physics.continuum", "couette": "geometries.couette",
    "ensemble": "engine.ensemble", "executors": "engine.executors", "geometry": "geometries",
    "grid": "physics.grid", "linear_cell": "geometries.linear_split_bottom",
    "merge": "engine.merge", "plot": "analysis.figures", "reference": "physics.reference",
    "shear_zone": "physics.shear_zone", "silo": "geometries.silo",
    "split_bottom": "geometries.split_bottom", "stats": "physics.stats",
    "stress": "physics.stress", "sweep": "engine.sweep",
    "torque_minimization": "physics.torque_minimization", "tracers": "physics.tracers",
}


class _Loader(importlib.abc.Loader):
    def __init__(self, new: str):
        self.new = new

    def create_module(self, spec):
        return importlib.import_module(self.new)

    def exec_module(self, module):
        pass


class RenamedFinder(importlib.abc.MetaPathFinder):
    """Finds ``mcspot.OLD`` as the module it was renamed to."""

    def find_spec(self, fullname, path=None, target=None):
        package, _, name = fullname.partition(".")
        if package != "mcspot" or name not in RENAMED:
            return None
        new = f"mcspot.{RENAMED[name]}"
        warnings.warn(f"{fullname} is now {new}; the old name will go", DeprecationWarning,
                      stacklevel=2)
        return importlib.util.spec_from_loader(fullname, _Loader(new))


def install() -> None:
    if not any(isinstance(f, RenamedFinder) for f in sys.meta_path):
        sys.meta_path.append(RenamedFinder())
