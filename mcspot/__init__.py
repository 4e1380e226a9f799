"""mcspot: Monte Carlo simulation of the spot model of dense granular flow."""
from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("mcspot")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

SCHEMA_VERSION = 1
