import os
import subprocess
import sys

import numpy as np
import pytest

from mcspot import config
from mcspot.engine.ensemble import warm_up

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="session")
def small_cfg():
    """A small silo that runs in well under a second per realization."""
    cfg = config.load(assignments=["geometry.width=30", "geometry.height=36",
                                   "geometry.orifice_width=4", "spot.step=2",
                                   "grid.spacing=2", "run.realizations=8", "run.spots=2000",
                                   "run.workers=1", "run.seed=11"])
    warm_up(cfg)
    return cfg


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def _run_cli(*args, cwd=None, timeout=300, env=None):
    return subprocess.run([sys.executable, "-m", "mcspot", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=timeout, env=env)


@pytest.fixture(scope="session")
def run_cli():
    """Run the installed command line as a user would, in a separate process."""
    return _run_cli


@pytest.fixture(scope="session")
def repo():
    return REPO


@pytest.fixture(scope="session")
def small_args():
    """Command-line settings of a small silo (a few ms per realization), with a progress
    bar and no figure; add the counts."""
    return ["--set", "geometry.width=30", "--set", "geometry.height=36", "--set",
            "geometry.orifice_width=4", "--set", "spot.step=2", "--set", "grid.spacing=2",
            "--set", "run.spots=3000", "--seed", "3", "--no-figure"]


def assert_same_ensemble(a, b, rounding=False):
    """Two result files hold the same ensemble: bit for bit, or (``rounding``) the exact
    tallies bit for bit and the means and M2 to floating-point rounding."""
    assert a.attrs["realizations"] == b.attrs["realizations"]
    assert np.array_equal(a.visits, b.visits)
    for key in ("spawn_keys", "realization_seeds", "steps_per_realization"):
        assert np.array_equal(a.run[key], b.run[key]), key
    for name in a.run["counters"]:
        assert a.run[name] == b.run[name], name
    assert set(a.fields) == set(b.fields)
    for name, f in a.fields.items():
        g = b.fields[name]
        assert np.array_equal(f.count, g.count)
        for key in ("mean", "m2", "sem"):
            x, y = getattr(f, key), getattr(g, key)
            if rounding:
                # a few roundings of eps = 2.2e-16 relative to the field's scale
                scale = np.max(np.abs(x))
                assert np.max(np.abs(x - y)) <= 1e-13 * scale, (name, key)
            else:
                assert np.array_equal(x, y), (name, key)


@pytest.fixture(scope="session")
def same_ensemble():
    return assert_same_ensemble
