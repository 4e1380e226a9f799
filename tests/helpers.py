"""Test helpers: the engine takes an executor, and these give it one of ``workers``
processes (default ``[run] workers``, at most one per realization), closed afterwards."""
from mcspot.engine.ensemble import run_ensemble
from mcspot.engine.executors import make_executor, resolve_workers
from mcspot.engine.runner import run


def executor_for(cfg, workers=None):
    count = resolve_workers(cfg.run.workers if workers is None else workers)
    return make_executor("processes", max(1, min(count, cfg.run.realizations)))


def pooled_run(cfg, path, workers=None, **options):
    with executor_for(cfg, workers) as executor:
        return run(cfg, path, executor, **options)


def pooled_ensemble(cfg, workers=None, **options):
    with executor_for(cfg, workers) as executor:
        return run_ensemble(cfg, executor, **options)
