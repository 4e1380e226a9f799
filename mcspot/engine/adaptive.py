"""Adaptive stopping: add realizations until a field is known well enough.

The precision of a field is the median, over the bins that ``compare`` uses (away from the
boundary layers, with at least ``[compare] min_visits`` credits, and a nonzero mean), of the
relative standard error sem/|mean|. The run stops after the first realization that brings it
below ``[run] target_rel_sem``, but not before ``MIN_REALIZATIONS``: the standard error of
a few realizations is itself too uncertain (by 1/sqrt(2(n-1)), 24 % at n = 10) to stop on.
An adaptive run that stopped after n realizations holds the same bits as a fixed run of n. The figure of merit 1/(rel_err² · time) is the
precision bought per second: it does not depend on how long the run was.
"""
from __future__ import annotations

import numpy as np

from ..config import Config, ConfigError
from ..physics.stats import RunningStats

MIN_REALIZATIONS = 10


def median_relative_sem(stats: RunningStats, region: np.ndarray) -> float:
    """Median of sem/|mean| over ``region`` where the mean is nonzero (inf if none)."""
    if stats.count < 2:
        return np.inf
    keep = region & (stats.mean != 0)
    if not keep.any():
        return np.inf
    return float(np.median(stats.sem[keep] / np.abs(stats.mean[keep])))


def figure_of_merit(rel_err: float, seconds: float) -> float:
    return 1.0 / (rel_err ** 2 * seconds)


class Target:
    """``[run] target_field`` below ``[run] target_rel_sem``, measured on ``geometry``."""

    def __init__(self, cfg: Config, geometry):
        self.field, self.rel_sem = cfg.run.target_field, cfg.run.target_rel_sem
        if self.field not in geometry.FIELDS:
            raise ConfigError(f"[run] target_field = {self.field!r}: must be a field of the "
                              f"{cfg.geometry.kind} geometry: {', '.join(geometry.FIELDS)}")
        self.mask = geometry.comparison_mask(cfg.compare)
        self.min_visits = cfg.compare.min_visits

    def precision(self, result) -> float:
        region = self.mask & (result.visits >= self.min_visits)
        return median_relative_sem(result.stats[self.field], region)

    def __call__(self, result) -> bool:
        return result.realizations >= MIN_REALIZATIONS and self.precision(result) < self.rel_sem
