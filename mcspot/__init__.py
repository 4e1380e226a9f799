"""mcspot: Monte Carlo simulation of the spot model of dense granular flow.

Scripts use ``mcspot.run``, ``mcspot.load`` and ``mcspot.open_sweep`` (see ``mcspot.api``)."""
from ._version import SCHEMA_VERSION, __version__
from . import _renamed
from . import geometries  # noqa: F401  (registers every geometry)
from .api import Result, load, open_sweep, run

_renamed.install()     # the module names before the package was layered, with a warning

__all__ = ["__version__", "SCHEMA_VERSION", "Result", "load", "open_sweep", "run"]
