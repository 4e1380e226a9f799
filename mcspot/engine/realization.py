"""One realization: ``cfg.run.spots`` spots walked with the realization's own random stream.

Realization k draws from ``SeedSequence(seed, spawn_key=(k,))`` (what
``SeedSequence(seed).spawn(n)[k]`` gives), so its numbers do not depend on which process
ran it.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

import numpy as np

from ..config import Config
from ..geometries import make_geometry


class RealizationFailed(Exception):
    """A realization that could not be computed; the ones before it were delivered."""

    def __init__(self, index: int, seed: int, reason: str):
        super().__init__(f"realization {index} (seed {seed}, spawn key ({index},)) failed: "
                         f"{reason}")
        self.index, self.seed, self.reason = index, seed, reason


def realization_seed(seed: int, index: int) -> np.random.SeedSequence:
    return np.random.SeedSequence(seed, spawn_key=(index,))


@dataclass
class Realization:
    index: int
    fields: dict[str, np.ndarray]
    visits: np.ndarray
    counters: dict[str, int]
    seconds: float
    seed: int = 0
    tracers: object = None      # the first realization's TracerRun, where there are tracers
    scalars: dict = field(default_factory=dict)     # name -> this realization's value


FAULT_ENV = "MCSPOT_FAULT"


def _injected_fault(index: int) -> None:
    """``MCSPOT_FAULT=K:exit`` makes the process running realization K die, ``K:raise``
    makes it raise: how the tests exercise the crash handling of the executors."""
    fault = os.environ.get(FAULT_ENV, "")
    if fault.partition(":")[0] == str(index):
        if fault.endswith(":exit"):
            os._exit(70)
        raise RuntimeError(f"fault injected by {FAULT_ENV}={fault}")


def run_realization(cfg: Config, index: int) -> Realization:
    """One realization: ``cfg.run.spots`` spots walked with the realization's own stream."""
    _injected_fault(index)
    start = time.perf_counter()
    geometry = make_geometry(cfg)
    rng = np.random.default_rng(realization_seed(cfg.run.seed, index))
    sums = geometry.walk(rng, cfg.run.spots)
    tracers = getattr(sums, "tracers", None) if index == cfg.run.first_realization else None
    scalars = geometry.realization_scalars(sums)
    return Realization(index, geometry.fields(sums), sums.occupancy, sums.counters(),
                       time.perf_counter() - start, cfg.run.seed, tracers, scalars)
