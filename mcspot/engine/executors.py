"""Where realizations run: in this process, in a pool of processes, or on dask.distributed.

An executor turns (configuration, realization index) into a ``Realization``, the per-bin
values that the ensemble reduces. ``results(cfg, indices)`` yields them **in index order**
while up to two per worker are in flight, so the reduction streams as tasks complete and its
bits do not depend on the executor or the number of workers. One executor can serve many
configurations (the points of a sweep) one after another.

Every worker runs one task at a time with numba pinned to one thread.

A realization that fails raises ``RealizationFailed`` with its index and seed; the results
before it have been yielded. A Python exception inside a task is reported at once. A worker
process that dies (killed, out of memory, crashed) cannot say which task it was running: the
process pool then re-runs the realizations that were in flight one at a time in a fresh
process, and the one whose process dies again is the one reported; if none does, the run goes
on with a fresh pool. On dask the scheduler re-runs the tasks of a dead worker once on
another worker, and gives up on a task after a second death; since it blames every task that
was queued on the dead workers, that realization is then run once more alone (again with one
re-run), and only a death there is reported as its failure.
"""
from __future__ import annotations

import logging
import multiprocessing
import os
import signal
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

from ..config import Config, ConfigError
from .realization import RealizationFailed, run_realization

EXECUTORS = ("processes", "dask")
PINNED_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
              "OPENBLAS_NUM_THREADS": "1"}


def _describe(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


def _init_worker() -> None:
    # Ctrl-C reaches the whole process group: only the parent handles it, then stops the pool.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    os.environ.update(PINNED_ENV)
    import numba
    numba.set_num_threads(1)


class SerialExecutor:
    """Realizations one after another in this process."""
    name = "serial"
    workers = 1

    def results(self, cfg: Config, indices):
        for k in indices:
            try:
                realization = run_realization(cfg, k)
            except Exception as exc:
                raise RealizationFailed(k, cfg.run.seed, _describe(exc)) from exc
            yield realization

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class ProcessExecutor(SerialExecutor):
    """A pool of ``workers`` processes (fork where available, so compiled kernels carry over)."""
    name = "processes"

    def __init__(self, workers: int):
        self.workers = workers
        self._pool = None

    def _new_pool(self, workers: int) -> ProcessPoolExecutor:
        method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
        return ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context(method),
                                   initializer=_init_worker)

    def results(self, cfg: Config, indices):
        indices = list(indices)
        window = 2 * self.workers
        pending: dict[int, object] = {}
        position = 0
        try:
            while position < len(indices):
                try:
                    for k in indices[position + len(pending):position + window]:
                        if self._pool is None:
                            self._pool = self._new_pool(self.workers)
                        pending[k] = self._pool.submit(run_realization, cfg, k)
                    k = indices[position]
                    realization = pending.pop(k).result()
                except BrokenProcessPool:
                    suspects = indices[position:position + window]
                    pending.clear()
                    self._discard_pool()
                    for realization in self._isolate(cfg, suspects):
                        position += 1
                        yield realization
                    continue
                except Exception as exc:
                    raise RealizationFailed(k, cfg.run.seed, _describe(exc)) from exc
                position += 1
                yield realization
        finally:
            for future in pending.values():
                future.cancel()

    def _isolate(self, cfg: Config, suspects):
        """Re-run the realizations that were in flight when a worker died, one at a time."""
        pool = self._new_pool(1)
        try:
            for k in suspects:
                try:
                    realization = pool.submit(run_realization, cfg, k).result()
                except BrokenProcessPool:
                    raise RealizationFailed(
                        k, cfg.run.seed, "its worker process died (killed by a signal, out of "
                        "memory or crashed), in the pool and again when re-run alone") from None
                except Exception as exc:
                    raise RealizationFailed(k, cfg.run.seed, _describe(exc)) from exc
                yield realization
        finally:
            pool.shutdown(wait=True, cancel_futures=True)

    def _discard_pool(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def close(self) -> None:
        self._discard_pool()


class DaskExecutor(SerialExecutor):
    """dask.distributed: the cluster at ``scheduler``, or a local cluster of ``workers``
    processes with one thread each."""
    name = "dask"

    def __init__(self, workers: int, scheduler: str | None = None):
        try:
            import dask
            from distributed import Client, LocalCluster
        except ImportError:
            raise ConfigError("--executor dask: dask.distributed is not installed; install "
                              "it with pip install 'mcspot[dask]'") from None
        self.cluster = None
        # a task whose worker dies is re-run once elsewhere, like the process pool does;
        # workers may hold queued tasks, so none waits for the scheduler between two tasks
        with dask.config.set({"distributed.scheduler.allowed-failures": 1,
                              "distributed.scheduler.worker-saturation": "inf"}):
            if scheduler:
                check_scheduler_address(scheduler)
                try:
                    # connect timeout: dask's distributed.comm.timeouts.connect (30 s)
                    self.client = Client(scheduler)
                    self.client.wait_for_workers(1, timeout=60)
                except (OSError, TimeoutError, ValueError) as exc:
                    raise ConfigError(f"--scheduler {scheduler!r}: cannot use this dask "
                                      f"scheduler ({_describe(exc)})") from None
            else:
                # any free port for the dashboard: two clusters on one machine do not clash
                self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                            processes=True, dashboard_address=":0",
                                            silence_logs=logging.ERROR, env=dict(PINNED_ENV))
                self.client = Client(self.cluster)
                logging.getLogger("distributed").setLevel(logging.ERROR)
        self.workers = sum(self.client.nthreads().values())

    def results(self, cfg: Config, indices):
        from distributed import KilledWorker
        indices = list(indices)
        window = 2 * self.workers
        pending: dict[int, object] = {}
        try:
            for position, k in enumerate(indices):
                for j in indices[position + len(pending):position + window]:
                    pending[j] = self.client.submit(run_realization, cfg, j, pure=False)
                try:
                    realization = pending.pop(k).result()
                except KilledWorker:
                    # dask blames every task that sat on the dying workers, so k may be
                    # innocent: run it alone (the scheduler still re-runs it once)
                    for future in pending.values():
                        future.cancel()
                    pending.clear()
                    try:
                        realization = self.client.submit(run_realization, cfg, k,
                                                         pure=False).result()
                    except KilledWorker:
                        raise RealizationFailed(k, cfg.run.seed, "its dask worker died when it "
                                                "ran alone, and again on another worker") from None
                    except Exception as exc:
                        raise RealizationFailed(k, cfg.run.seed, _describe(exc)) from exc
                except Exception as exc:
                    raise RealizationFailed(k, cfg.run.seed, _describe(exc)) from exc
                yield realization
        finally:
            for future in pending.values():
                future.cancel()

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def resolve_workers(workers: int) -> int:
    """``[run] workers``: 0 is one per core."""
    return workers if workers > 0 else (os.cpu_count() or 1)


def check_scheduler_address(scheduler: str) -> None:
    """A dask scheduler address that dask can parse (``tcp://host:8786``, ``host:8786``);
    whether anything listens there shows only on connecting."""
    try:
        from distributed.comm.addressing import get_address_host_port, parse_address
        parse_address(scheduler)
        get_address_host_port(scheduler)
    except ImportError:
        raise ConfigError("--executor dask: dask.distributed is not installed; install "
                          "it with pip install 'mcspot[dask]'") from None
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"--scheduler {scheduler!r}: not a dask scheduler address, e.g. "
                          f"tcp://host:8786 ({exc})") from None


def check_executor(kind: str, scheduler: str | None) -> None:
    """The executor options, checked without starting anything."""
    if kind not in EXECUTORS:
        raise ConfigError(f"--executor {kind!r}: must be one of {', '.join(EXECUTORS)}")
    if scheduler and kind != "dask":
        raise ConfigError(f"--scheduler {scheduler!r}: only with --executor dask")
    if scheduler:
        check_scheduler_address(scheduler)


def make_executor(kind: str = "processes", workers: int = 1, scheduler: str | None = None):
    """The executor named ``kind`` with ``workers`` workers (a pool of one runs in-process)."""
    if kind not in EXECUTORS:
        raise ConfigError(f"--executor {kind!r}: must be one of {', '.join(EXECUTORS)}")
    if scheduler and kind != "dask":
        raise ConfigError(f"--scheduler {scheduler!r}: only with --executor dask")
    if kind == "dask":
        return DaskExecutor(workers, scheduler)
    return SerialExecutor() if workers == 1 else ProcessExecutor(workers)
