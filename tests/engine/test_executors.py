"""Executors: the same bits from one process, a process pool and a real dask LocalCluster,
and what happens when a realization fails or a worker process dies."""
import os
import signal

import numpy as np
import pytest
from helpers import pooled_ensemble

from mcspot.engine.ensemble import RunFailed, run_ensemble
from mcspot.engine.executors import DaskExecutor, ProcessExecutor, SerialExecutor, make_executor


@pytest.fixture(scope="module")
def dask_executor():
    executor = DaskExecutor(2)
    yield executor
    executor.close()


def assert_same(a, b):
    assert a.realizations == b.realizations and a.keys == b.keys
    for name in a.stats:
        assert np.array_equal(a.stats[name].mean, b.stats[name].mean), name
        assert np.array_equal(a.stats[name].m2, b.stats[name].m2), name
    assert np.array_equal(a.visits, b.visits) and a.counters == b.counters
    assert a.per_realization_steps == b.per_realization_steps


@pytest.mark.slow
def test_dask_local_cluster_gives_the_process_pool_bits(small_cfg, dask_executor):
    assert dask_executor.workers == 2 and dask_executor.cluster is not None
    serial = run_ensemble(small_cfg, SerialExecutor())
    with ProcessExecutor(2) as pool:
        pooled = run_ensemble(small_cfg, pool)
    on_dask = run_ensemble(small_cfg, dask_executor)
    assert_same(serial, pooled)
    assert_same(serial, on_dask)
    assert on_dask.keys == [(11, k) for k in range(8)]


@pytest.mark.slow
def test_one_executor_serves_several_configurations(small_cfg, dask_executor):
    """A sweep runs its points one after another on the same executor."""
    other = small_cfg.replace(spot={"step": 3.0}, run={"realizations": 4})
    for cfg in (other, small_cfg):
        assert_same(run_ensemble(cfg, dask_executor),
                    run_ensemble(cfg, SerialExecutor()))


@pytest.mark.slow
def test_dask_workers_are_pinned_to_one_thread(dask_executor):
    assert set(dask_executor.client.nthreads().values()) == {1}
    env = dask_executor.client.run(lambda: os.environ.get("NUMBA_NUM_THREADS"))
    assert set(env.values()) == {"1"}


@pytest.mark.parametrize("fault", ["raise", "exit"])
@pytest.mark.parametrize("kind", ["processes", pytest.param("dask", marks=pytest.mark.slow)])
def test_failed_realization_is_reported_and_the_rest_kept(small_cfg, monkeypatch, kind, fault):
    """Realization 5 fails every time (an exception, or its process dies): the run ends with
    its index and seed, holding realizations 0-4, bit for bit those of a 5-realization run."""
    cfg = small_cfg.replace(run={"realizations": 12})
    monkeypatch.setenv("MCSPOT_FAULT", f"5:{fault}")
    executor = make_executor(kind, 2)      # a dask cluster started now inherits the fault
    try:
        with pytest.raises(RunFailed) as info:
            run_ensemble(cfg, executor)
    finally:
        executor.close()
    failure = info.value.failure
    assert (failure.index, failure.seed) == (5, 11)
    assert "realization 5 (seed 11, spawn key (5,)) failed" in str(failure)
    assert ("RuntimeError: fault injected" if fault == "raise" else "died") in str(failure)
    monkeypatch.delenv("MCSPOT_FAULT")
    assert_same(info.value.result, pooled_ensemble(cfg.replace(run={"realizations": 5}), workers=1))


def _children() -> set[int]:
    pids = set()
    for task in os.listdir("/proc/self/task"):
        with open(f"/proc/self/task/{task}/children") as fh:
            pids.update(int(p) for p in fh.read().split())
    return pids


def test_killed_pool_worker_is_replaced_and_the_run_unchanged(small_cfg):
    """SIGKILL to a real pool worker mid-run: the realizations in flight are re-run, the pool
    is rebuilt, and the result is bit for bit that of an undisturbed run."""
    cfg = small_cfg.replace(run={"realizations": 24, "spots": 20000})
    before = _children()
    killed = []

    def kill_one_worker(result):
        if result.realizations == 2:
            workers = sorted(_children() - before)
            assert len(workers) == 2
            os.kill(workers[0], signal.SIGKILL)
            killed.append(workers[0])

    with ProcessExecutor(2) as pool:
        disturbed = run_ensemble(cfg, pool, kill_one_worker)
        replacements = _children() - before - set(killed)
    assert killed and replacements, "the pool was not rebuilt"
    assert disturbed.complete
    assert_same(disturbed, pooled_ensemble(cfg, workers=1))


@pytest.mark.slow
def test_command_line_on_an_existing_dask_scheduler(dask_executor, run_cli, small_args,
                                                    tmp_path, same_ensemble):
    from mcspot.io.results import read_result
    address = dask_executor.cluster.scheduler_address
    base = [*small_args, "-q", "--realizations", "6"]
    on_dask = run_cli("run", *base, "--executor", "dask", "--scheduler", address,
                      "-o", "dask.h5", cwd=tmp_path)
    assert on_dask.returncode == 0, on_dask.stderr
    assert "2 dask workers" in on_dask.stdout
    assert run_cli("run", *base, "--workers", "2", "-o", "pool.h5", cwd=tmp_path).returncode == 0
    same_ensemble(read_result(tmp_path / "dask.h5"), read_result(tmp_path / "pool.h5"))


@pytest.mark.slow
def test_unreachable_scheduler_is_a_clear_error(run_cli, small_args, tmp_path):
    env = {**os.environ, "DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "2s"}
    proc = run_cli("run", *small_args, "-q", "--realizations", "2", "--executor", "dask",
                   "--scheduler", "tcp://127.0.0.1:9", "-o", "x.h5", cwd=tmp_path, env=env)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "--scheduler 'tcp://127.0.0.1:9': cannot use this dask scheduler" in proc.stderr
    assert "after 2 s" in proc.stderr and not (tmp_path / "x.h5").exists()


@pytest.mark.slow
def test_killed_dask_worker_is_restarted_and_the_run_unchanged(small_cfg):
    cfg = small_cfg.replace(run={"realizations": 24, "spots": 20000})
    killed = []
    with DaskExecutor(2) as executor:
        def kill_one_worker(result):
            if result.realizations == 2:
                pid = sorted(executor.client.run(os.getpid).values())[0]
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)

        disturbed = run_ensemble(cfg, executor, kill_one_worker)
        executor.client.wait_for_workers(2, timeout=60)
        now = set(executor.client.run(os.getpid).values())
    assert killed and killed[0] not in now, "the worker was not replaced"
    assert disturbed.complete
    assert_same(disturbed, pooled_ensemble(cfg, workers=1))
