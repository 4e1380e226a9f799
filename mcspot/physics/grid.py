"""Regular 2D bin grids shared by the Monte Carlo estimators and the continuum solver."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def axis_units(axis: str) -> str:
    """The units of a grid coordinate: rad for θ, grain diameters d for the others."""
    return "rad" if axis == "theta" else "d"


@dataclass(frozen=True)
class Grid:
    """Regular bins on [x_lo, x_hi] × [z_lo, z_hi]; fields are indexed [first, second].

    ``axes`` names the two coordinates: ("x", "z") for a Cartesian cross-section,
    ("r", "theta") for a polar one, whose bins are annular sectors, or ("r", "z") for an
    axisymmetric (cylinder) cross-section. The stored fields are named for the Cartesian
    case (x_* the first axis, z_* the second); every one of them can also be read by its
    axis's name: ``r``, ``r_edges``, ``r_lo``, ``r_hi``, ``nr``, ``hr`` on an (r, θ) grid,
    ``theta``, ``theta_edges``, ``ntheta``, ``htheta``, ...
    """
    x_lo: float
    x_hi: float
    z_lo: float
    z_hi: float
    nx: int
    nz: int
    axes: tuple[str, str] = ("x", "z")

    def __getattr__(self, name):
        axes = self.__dict__.get("axes")
        if axes is None or name.startswith("_"):
            raise AttributeError(name)
        for axis, stored in zip(axes, ("x", "z")):
            for pattern in ("{}", "{}_edges", "{}_lo", "{}_hi", "n{}", "h{}"):
                if name == pattern.format(axis):
                    return getattr(self, pattern.format(stored))
        raise AttributeError(f"a grid with axes {axes} has no {name!r}")

    @classmethod
    def covering(cls, x_lo, x_hi, z_lo, z_hi, spacing) -> "Grid":
        """Bins no wider than ``spacing`` that tile the box exactly."""
        nx = max(1, math.ceil((x_hi - x_lo) / spacing - 1e-9))
        nz = max(1, math.ceil((z_hi - z_lo) / spacing - 1e-9))
        return cls(float(x_lo), float(x_hi), float(z_lo), float(z_hi), nx, nz)

    @property
    def polar(self) -> bool:
        return self.axes == ("r", "theta")

    @property
    def hx(self) -> float:
        return (self.x_hi - self.x_lo) / self.nx

    @property
    def hz(self) -> float:
        return (self.z_hi - self.z_lo) / self.nz

    @property
    def shape(self) -> tuple[int, int]:
        return (self.nx, self.nz)

    @property
    def x_edges(self) -> np.ndarray:
        return np.linspace(self.x_lo, self.x_hi, self.nx + 1)

    @property
    def z_edges(self) -> np.ndarray:
        return np.linspace(self.z_lo, self.z_hi, self.nz + 1)

    @property
    def x(self) -> np.ndarray:
        e = self.x_edges
        return 0.5 * (e[1:] + e[:-1])

    @property
    def z(self) -> np.ndarray:
        e = self.z_edges
        return 0.5 * (e[1:] + e[:-1])

    @property
    def bin_areas(self) -> np.ndarray:
        """Area of every bin, shape ``self.shape`` (annular sectors on a polar grid)."""
        if self.polar:
            e = self.x_edges
            ring = 0.5 * (e[1:] ** 2 - e[:-1] ** 2) * self.hz
            return np.repeat(ring[:, None], self.nz, axis=1)
        return np.full(self.shape, self.hx * self.hz)

    def refined(self, factor: int) -> "Grid":
        return Grid(self.x_lo, self.x_hi, self.z_lo, self.z_hi, self.nx * factor,
                    self.nz * factor, self.axes)

    def coarsen(self, fine: np.ndarray, factor: int) -> np.ndarray:
        """Average a field on ``self.refined(factor)`` over each of this grid's bins."""
        return fine.reshape(self.nx, factor, self.nz, factor).mean(axis=(1, 3))
