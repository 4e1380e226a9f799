"""Ensembles of independent realizations, run in one process or a pool of processes.

Realization k draws from ``SeedSequence(seed, spawn_key=(k,))`` (what
``SeedSequence(seed).spawn(n)[k]`` gives), so its numbers do not depend on which process
ran it. Results are reduced in realization order, which makes the statistics bitwise
identical for any number of workers.
"""
from __future__ import annotations

import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from .config import Config
from .geometry import make_geometry
from .stats import RunningStats


class RunInterrupted(Exception):
    """Raised with the ensemble finished so far when a run is interrupted."""

    def __init__(self, result: "EnsembleResult"):
        super().__init__(f"interrupted after {result.realizations} realizations")
        self.result = result


def realization_seed(seed: int, index: int) -> np.random.SeedSequence:
    return np.random.SeedSequence(seed, spawn_key=(index,))


@dataclass
class Realization:
    index: int
    fields: dict[str, np.ndarray]
    visits: np.ndarray
    counters: dict[str, int]
    seconds: float


def run_realization(cfg: Config, index: int) -> Realization:
    """One realization: ``cfg.run.spots`` spots walked with the realization's own stream."""
    start = time.perf_counter()
    geometry = make_geometry(cfg)
    rng = np.random.default_rng(realization_seed(cfg.run.seed, index))
    sums = geometry.walk(rng, cfg.run.spots)
    return Realization(index, geometry.fields(sums), sums.occupancy, geometry.counters(sums),
                       time.perf_counter() - start)


@dataclass
class EnsembleResult:
    """Statistics over realizations 0 .. realizations-1, reduced in that order."""
    stats: dict[str, RunningStats]
    visits: np.ndarray
    counters: dict[str, int] = field(default_factory=dict)
    compute_seconds: float = 0.0
    wall_seconds: float = 0.0
    requested: int = 0
    complete: bool = False
    per_realization_steps: list[int] = field(default_factory=list)

    @property
    def realizations(self) -> int:
        return next(iter(self.stats.values())).count

    @property
    def steps(self) -> int:
        return self.counters.get("spot_steps", 0)

    def add(self, r: Realization) -> None:
        for name, value in r.fields.items():
            self.stats[name].add(value)
        self.visits = self.visits + r.visits
        for key, value in r.counters.items():
            self.counters[key] = self.counters.get(key, 0) + int(value)
        self.compute_seconds += r.seconds
        self.per_realization_steps.append(int(r.counters["spot_steps"]))


def resolve_workers(workers: int) -> int:
    return workers if workers > 0 else (os.cpu_count() or 1)


def warm_up(cfg: Config) -> None:
    """Compile the kernels once in this process (so forked workers inherit them)."""
    run_realization(cfg.replace(run={"spots": 1}), 0)


def run_ensemble(cfg: Config, workers: int | None = None, progress=None) -> EnsembleResult:
    """Run ``cfg.run.realizations`` realizations. ``progress(result)`` is called after each
    one is reduced. On KeyboardInterrupt the finished realizations come back inside
    ``RunInterrupted``."""
    n = cfg.run.realizations
    workers = min(resolve_workers(cfg.run.workers if workers is None else workers), n)
    geometry = make_geometry(cfg)
    result = EnsembleResult({name: RunningStats.empty(geometry.grid.shape)
                             for name in geometry.FIELDS},
                            np.zeros(geometry.grid.shape), requested=n)
    start = time.perf_counter()
    warm_up(cfg)
    pool = None
    try:
        if workers == 1:
            stream = (run_realization(cfg, k) for k in range(n))
        else:
            method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
            pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context(method),
                                       initializer=_ignore_sigint)
            stream = _in_order(pool, cfg, n, window=2 * workers)
        for realization in stream:
            result.add(realization)
            result.wall_seconds = time.perf_counter() - start
            if progress is not None:
                progress(result)
    except KeyboardInterrupt:
        result.wall_seconds = time.perf_counter() - start
        raise RunInterrupted(result) from None
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
    result.complete = True
    result.wall_seconds = time.perf_counter() - start
    return result


def _in_order(pool, cfg: Config, n: int, window: int):
    """Realizations 0 .. n-1 from ``pool`` in order, at most ``window`` in flight."""
    pending = {}
    submitted = 0
    for k in range(n):
        while submitted < n and len(pending) < window:
            pending[submitted] = pool.submit(run_realization, cfg, submitted)
            submitted += 1
        yield pending.pop(k).result()


def _ignore_sigint() -> None:
    # Ctrl-C reaches the whole process group: only the parent handles it, then stops the pool.
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)
