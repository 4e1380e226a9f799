"""Mergeable ensemble statistics: count, mean and M2 per bin (Welford, Chan et al.).

Realizations are independent, so the standard error of a bin's mean is the sample
standard deviation over realizations divided by sqrt(count). Merging is exact: adding
realizations one by one in a fixed order gives the same bits whatever process computed them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass
class RunningStats:
    count: int
    mean: np.ndarray
    m2: np.ndarray

    @classmethod
    def empty(cls, shape) -> "RunningStats":
        return cls(0, np.zeros(shape), np.zeros(shape))

    def add(self, sample: np.ndarray) -> None:
        """Add one realization's values (Welford's update)."""
        self.count += 1
        delta = sample - self.mean
        self.mean = self.mean + delta / self.count
        self.m2 = self.m2 + delta * (sample - self.mean)

    def merge(self, other: "RunningStats") -> "RunningStats":
        """The statistics of both sets of realizations together (Chan's parallel update)."""
        n = self.count + other.count
        if other.count == 0:
            return RunningStats(self.count, self.mean.copy(), self.m2.copy())
        if self.count == 0:
            return RunningStats(other.count, other.mean.copy(), other.m2.copy())
        delta = other.mean - self.mean
        mean = self.mean + delta * (other.count / n)
        m2 = self.m2 + other.m2 + delta * delta * (self.count * other.count / n)
        return RunningStats(n, mean, m2)

    @property
    def variance(self) -> np.ndarray:
        if self.count < 2:
            return np.full_like(self.mean, np.nan)
        return self.m2 / (self.count - 1)

    @property
    def sem(self) -> np.ndarray:
        return np.sqrt(self.variance / self.count)


def weighted_line_slope(x, y, sigma):
    """Slope of the weighted least-squares line through (x, y ± sigma), with its s.e."""
    w = 1.0 / np.asarray(sigma) ** 2
    xm = np.sum(w * x) / np.sum(w)
    sxx = np.sum(w * (x - xm) ** 2)
    slope = np.sum(w * (x - xm) * y) / sxx
    return float(slope), float(1.0 / math.sqrt(sxx))
