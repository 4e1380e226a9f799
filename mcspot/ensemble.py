"""Ensembles of independent realizations, run by an executor (``mcspot.executors``).

Realization k draws from ``SeedSequence(seed, spawn_key=(k,))`` (what
``SeedSequence(seed).spawn(n)[k]`` gives), so its numbers do not depend on which process
ran it. Results are reduced in realization order, which makes the statistics bitwise
identical for any number of workers and any executor, and lets a run continue from its
saved statistics (resume) to the same bits as a run that was never stopped.
"""
from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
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


class RunFailed(RunInterrupted):
    """Raised with the ensemble finished so far when a realization failed (``failure``,
    a ``mcspot.executors.RealizationFailed``, says which)."""

    def __init__(self, result: "EnsembleResult", failure: Exception):
        super().__init__(result)
        self.args = (str(failure),)
        self.failure = failure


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
    scalars = getattr(geometry, "realization_scalars", lambda _: {})(sums)
    return Realization(index, geometry.fields(sums), sums.occupancy, sums.counters(),
                       time.perf_counter() - start, cfg.run.seed, tracers, scalars)


@contextlib.contextmanager
def signals_held():
    """Hold SIGINT and SIGTERM until the block ends (main thread, POSIX): an interrupt
    raised halfway through would leave the statistics of a realization added and its
    visits not, and a checkpoint that resumes to other bits."""
    if threading.current_thread() is not threading.main_thread() or \
            not hasattr(signal, "pthread_sigmask"):
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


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
    keys: list[tuple[int, int]] = field(default_factory=list)   # (seed, spawn key) each
    tracers: object = None      # trajectories of the first realization (silo.TracerRun)
    scalars: dict[str, list[float]] = field(default_factory=dict)   # per realization, in order

    @property
    def realizations(self) -> int:
        return next(iter(self.stats.values())).count

    @property
    def steps(self) -> int:
        return self.counters.get("spot_steps", 0)

    def add(self, r: Realization) -> None:
        with signals_held():
            for name, value in r.fields.items():
                self.stats[name].add(value)
            self.visits = self.visits + r.visits
            for key, value in r.counters.items():
                self.counters[key] = self.counters.get(key, 0) + int(value)
            self.compute_seconds += r.seconds
            self.per_realization_steps.append(int(r.counters["spot_steps"]))
            self.keys.append((r.seed, r.index))
            if r.tracers is not None:
                self.tracers = r.tracers
            for name, value in r.scalars.items():
                self.scalars.setdefault(name, []).append(float(value))

    @classmethod
    def empty(cls, geometry) -> "EnsembleResult":
        return cls({name: RunningStats.empty(geometry.grid.shape) for name in geometry.FIELDS},
                   np.zeros(geometry.grid.shape))


def resolve_workers(workers: int) -> int:
    return workers if workers > 0 else (os.cpu_count() or 1)


def warm_up(cfg: Config) -> None:
    """Compile the kernels once in this process (so forked workers inherit them)."""
    run_realization(cfg.replace(run={"spots": 1}), 0)


def run_ensemble(cfg: Config, workers: int | None = None, progress=None, *, executor=None,
                 previous: EnsembleResult | None = None, stop=None) -> EnsembleResult:
    """Run realizations ``first_realization`` .. ``first_realization + realizations - 1``
    on ``executor`` (default: a process pool of ``workers``, else ``[run] workers``).

    ``previous``: the statistics of the first realizations of this same run (a resumed
    run); the run continues after them. ``progress(result)`` is called after each
    realization is reduced; ``stop(result)`` true ends the run early (adaptive stopping).
    On KeyboardInterrupt the finished realizations come back inside ``RunInterrupted``; a
    realization that fails ends the run with ``RunFailed``, holding the ones before it.
    """
    from .executors import RealizationFailed, make_executor
    n = cfg.run.realizations
    result = previous if previous is not None else EnsembleResult.empty(make_geometry(cfg))
    result.requested = n
    done = result.realizations
    owned = executor is None
    if owned:
        count = resolve_workers(cfg.run.workers if workers is None else workers)
        executor = make_executor("processes", max(1, min(count, n - done)))
    start, before = time.perf_counter(), result.wall_seconds
    first = cfg.run.first_realization
    stream = None
    try:
        if done < n and not (stop is not None and stop(result)):
            warm_up(cfg)
            stream = executor.results(cfg, range(first + done, first + n))
            for realization in stream:
                result.add(realization)
                result.wall_seconds = before + time.perf_counter() - start
                if progress is not None:
                    progress(result)
                if stop is not None and stop(result):
                    break
    except KeyboardInterrupt:
        result.wall_seconds = before + time.perf_counter() - start
        raise RunInterrupted(result) from None
    except RealizationFailed as failure:
        result.wall_seconds = before + time.perf_counter() - start
        raise RunFailed(result, failure) from None
    finally:
        if stream is not None:
            stream.close()          # cancels the tasks still queued
        if owned:
            executor.close()
    result.complete = True
    result.wall_seconds = before + time.perf_counter() - start
    return result
