"""What the closed cells (Couette, linear split-bottom) share: spots that start inside and
walk a fixed number of spot steps, each in ``substeps`` parts."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ClosedCellSums:
    """One realization's kernel sums: occupancy per bin and the credited displacement per
    bin and component (last axis), over ``steps`` recorded spot steps of ``spots`` spots."""
    occupancy: np.ndarray
    flux: np.ndarray
    spots: int
    steps: int
    substeps: int

    @classmethod
    def from_kernel(cls, sums: np.ndarray, spots: int, steps: int, substeps: int):
        """From the kernels' (..., 1 + components) array: occupancy first."""
        return cls(sums[..., 0], sums[..., 1:], spots, steps, substeps)

    def counters(self) -> dict[str, int]:
        return {"spots": self.spots, "spot_steps": self.steps,
                "walk_parts": self.steps * self.substeps}
