"""mcspot: Monte Carlo simulation of the spot model of dense granular flow."""
from ._version import SCHEMA_VERSION, __version__
from . import geometries  # noqa: F401  (registers every geometry)

__all__ = ["__version__", "SCHEMA_VERSION"]
