import os
import subprocess
import sys

import numpy as np
import pytest

from mcspot import config
from mcspot.ensemble import warm_up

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
