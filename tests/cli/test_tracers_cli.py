"""Grain tracers on the command line: bad settings exit 2 with one line, a run prints b_p and
draws the trajectories, random starts say b_p is not measured."""
import json

import numpy as np
import pytest

from mcspot.io.results import read_result
from helpers import SILO_TRACERS as SILO

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("setting, words", [
    ("spot.radius=0.3", "[spot] radius = 0.3: must be a spot radius R_s >= 0.5"),
    ("spot.free_volume=1.0", "[spot] free_volume = 1.0: must be a free area V_s in (0, 0.7854]"),
    ("tracers.count=100000", "[tracers] count = 100000: 100000 tracer grains do not fit"),
    ("tracers.packing_fraction=0.95", "[tracers] packing_fraction = 0.95:"),
    ("spot.influence=cone", "[spot] influence = 'cone': must be one of 'uniform', 'gaussian'"),
    ("tracers.initial=hex", "[tracers] initial = 'hex': must be one of 'lattice', 'random'"),
    ("tracers.count=5000 tracers.sample_interval=1", "[tracers] sample_interval = 1: 1000002 "
     "samples of 5000 tracers take 74.5 GiB, more than 2 GiB; sample less often"),
    ("tracers.count=5 tracers.packing_fraction=0.5", "give one of them, the other 0"),
])
def test_bad_tracer_settings_exit_2(run_cli, tmp_path, setting, words):
    sets = [a for s in setting.split() for a in ("--set", s)]
    proc = run_cli("run", *sets, "-o", str(tmp_path / "x.h5"))
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr


def test_cli_run_with_tracers_prints_diffusion_and_draws(run_cli, tmp_path):
    proc = run_cli("run", *[a for s in SILO for a in ("--set", s)], "--set", "run.spots=1500",
                   "--set", "tracers.packing_fraction=0.7", "--set", "tracers.sample_interval=30",
                   "--realizations", "2", "-q", "-o", "t.h5", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    line = next(s for s in proc.stdout.splitlines() if s.startswith("tracers, all realizations"))
    b_p = float(line.split("b_p = ")[1].split()[0])
    assert 0 < b_p < 1 and "Peclet number d/b_p" in line
    for name in ("t.png", "t-layers.png", "t-trajectories.png"):
        assert (tmp_path / name).stat().st_size > 10_000
    info = run_cli("info", "t.h5", cwd=tmp_path)
    assert info.returncode == 0 and "Peclet number" in info.stdout
    info = json.loads(run_cli("info", "t.h5", "--json", cwd=tmp_path).stdout)["tracers"]
    assert info["b_p"] == b_p or abs(info["b_p"] / b_p - 1) < 1e-3
    assert info["tracers"] == round(0.7 * 30 * 36 / (np.pi / 4)) and info["samples"] == 51
    # b_p and its error come from the spread of the realizations' own fits
    assert "mean and s.e. over 2 realizations" in line and info["b_p_realizations"] == 2
    each = read_result(tmp_path / "t.h5").run["b_p_by_realization"]
    assert len(each) == 2 and np.isclose(info["b_p"], each.mean(), rtol=1e-12)
    assert np.isclose(info["b_p_sem"], each.std(ddof=1) / np.sqrt(2), rtol=1e-12)
    assert np.isclose(info["peclet_number_sem"], info["b_p_sem"] / info["b_p"] ** 2)


def test_random_starts_say_b_p_is_not_measured(run_cli, tmp_path):
    proc = run_cli("run", *[a for s in SILO for a in ("--set", s)], "--set", "run.spots=300",
                   "--set", "tracers.count=400", "--set", "tracers.initial=random",
                   "--realizations", "2", "-q", "--no-figure", "-o", "t.h5", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "b_p not measured (it needs lattice starts" in proc.stdout
