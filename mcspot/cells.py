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
    tracers: object = None      # a tracers.TracerRun, where there are tracers

    @classmethod
    def from_kernel(cls, sums: np.ndarray, spots: int, steps: int, substeps: int,
                    tracers=None):
        """From the kernels' (..., 1 + components) array: occupancy first."""
        return cls(sums[..., 0], sums[..., 1:], spots, steps, substeps, tracers)

    def counters(self) -> dict[str, int]:
        out = {"spots": self.spots, "spot_steps": self.steps,
               "walk_parts": self.steps * self.substeps}
        if self.tracers is not None:
            out.update(tracers=len(self.tracers.exit_step), tracer_updates=self.tracers.updates)
        return out
