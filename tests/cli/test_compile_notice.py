"""The first run after an install waits for numba to compile the kernels: it says so, once,
and a run that loads them from numba's cache does not."""
from __future__ import annotations

import os

import pytest

NOTICE = "mcspot: compiling kernels (first run after install only"


@pytest.mark.slow
def test_compilation_is_announced_only_when_numba_compiles(run_cli, tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba-cache"))
    first = run_cli("run", "--quick", "-o", str(tmp_path / "a.h5"), "--no-figure",
                    "--workers", "1", cwd=tmp_path, env=env)
    assert first.returncode == 0, first.stderr
    assert first.stderr.count(NOTICE) == 1, first.stderr
    assert os.listdir(tmp_path / "numba-cache")          # the kernels went to this cache
    second = run_cli("run", "--quick", "-o", str(tmp_path / "b.h5"), "--no-figure",
                     "--workers", "1", cwd=tmp_path, env=env)
    assert second.returncode == 0, second.stderr
    assert NOTICE not in second.stderr, second.stderr
