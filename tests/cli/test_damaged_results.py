"""Damaged result files (a field group deleted, a dataset reshaped, the grid inconsistent
with the fields, per-realization records cut): every command that reads results (info,
compare, plot, merge, run --resume) says so in one line and exits 2, before doing anything.
"""
from __future__ import annotations

import shutil

import h5py
import numpy as np
import pytest

from mcspot import cli

SMALL = ["--set", "geometry.width=30", "--set", "geometry.height=36", "--set",
         "geometry.orifice_width=4", "--set", "spot.step=2", "--set", "grid.spacing=3",
         "--set", "run.spots=300", "--set", "run.workers=1", "--realizations", "3", "-q",
         "--no-figure"]


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """A small silo result, a second one of another seed, and a small Couette result."""
    folder = tmp_path_factory.mktemp("results")
    runs = {"silo.h5": ["--seed", "1"], "other.h5": ["--seed", "2"]}
    for name, extra in runs.items():
        assert cli.main(["run", *SMALL, *extra, "-o", str(folder / name)]) == 0
    assert cli.main(["run", "--set", "geometry.kind=couette", "--set", "run.spots=100",
                     "--set", "couette.burn_in=2", "--set", "couette.steps=5", "--set",
                     "run.workers=1", "--realizations", "2", "-q", "--no-figure",
                     "-o", str(folder / "couette.h5")]) == 0
    return folder


def _replace(f, name, data):
    del f[name]
    f[name] = data


DAMAGES = {
    "field group deleted": lambda f: f.__delitem__("fields/velocity_x"),
    "field part deleted": lambda f: f.__delitem__("fields/spot_density/m2"),
    "field mean reshaped": lambda f: _replace(f, "fields/velocity_z/mean",
                                              f["fields/velocity_z/mean"][()][:-1]),
    "field count transposed": lambda f: _replace(f, "fields/velocity_x/count",
                                                 f["fields/velocity_x/count"][()].T),
    "visits reshaped": lambda f: _replace(f, "counts/visits", f["counts/visits"][()].ravel()),
    "continuum deleted": lambda f: f.__delitem__("continuum/velocity_z"),
    "continuum reshaped": lambda f: _replace(f, "continuum/spot_density",
                                             f["continuum/spot_density"][()][:, :-2]),
    "grid inconsistent": lambda f: (_replace(f, "grid/x_edges", f["grid/x_edges"][()][:-1])),
    "run records cut": lambda f: _replace(f, "run/steps_per_realization",
                                          f["run/steps_per_realization"][()][:1]),
    "spawn keys deleted": lambda f: f.__delitem__("run/spawn_keys"),
}


def _command(name, damaged, good, tmp_path):
    return {"info": ["info", str(damaged)],
            "info --json": ["info", "--json", str(damaged)],
            "compare": ["compare", str(damaged)],
            "plot": ["plot", str(damaged), "-o", str(tmp_path / "p.png")],
            "merge": ["merge", str(good), str(damaged), "-o", str(tmp_path / "m.h5")],
            "resume": ["run", "--resume", str(damaged), "--realizations", "4", "-q"],
            "resume --check": ["run", "--resume", str(damaged), "--check"]}[name]


COMMANDS = ["info", "info --json", "compare", "plot", "merge", "resume", "resume --check"]


@pytest.mark.parametrize("damage", DAMAGES)
@pytest.mark.parametrize("command", COMMANDS)
def test_damaged_file_is_one_line_and_exit_2(results, tmp_path, capsys, damage, command):
    damaged = tmp_path / "damaged.h5"
    shutil.copy(results / "silo.h5", damaged)
    with h5py.File(damaged, "r+") as f:
        DAMAGES[damage](f)
    capsys.readouterr()
    code = cli.main(_command(command, damaged, results / "other.h5", tmp_path))
    out, err = capsys.readouterr()
    assert code == 2, (out, err)
    assert out == ""                   # nothing before the error ("resuming ..." included)
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("mcspot: error: "), err
    assert "damaged or incomplete mcspot result file" in lines[0], lines[0]
    assert not (tmp_path / "m.h5").exists() and not (tmp_path / "p.png").exists()


def test_the_undamaged_files_read(results, tmp_path, capsys):
    """The power of the family: the same commands on the intact file do not say 'damaged'."""
    good = results / "silo.h5"
    copy = tmp_path / "copy.h5"
    shutil.copy(good, copy)
    for command in ("info", "resume --check"):
        assert cli.main(_command(command, copy, results / "other.h5", tmp_path)) == 0
        assert "damaged" not in capsys.readouterr().err


def test_a_tampered_value_of_the_right_shape_is_not_damage(results, tmp_path, capsys):
    copy = tmp_path / "tampered.h5"
    shutil.copy(results / "silo.h5", copy)
    with h5py.File(copy, "r+") as f:
        f["fields/velocity_z/mean"][...] = np.full(f["fields/velocity_z/mean"].shape, 7.0)
    assert cli.main(["info", str(copy)]) == 0


def test_merge_of_two_geometry_kinds(results, tmp_path, capsys):
    code = cli.main(["merge", str(results / "silo.h5"), str(results / "couette.h5"),
                     "-o", str(tmp_path / "m.h5")])
    err = capsys.readouterr().err.splitlines()
    assert code == 2 and len(err) == 1
    assert "'silo' run" in err[0] and "'couette' run" in err[0], err[0]


def test_plot_into_a_missing_folder(results, tmp_path, capsys):
    code = cli.main(["plot", str(results / "silo.h5"), "-o",
                     str(tmp_path / "missing" / "folder" / "p.png")])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and len(err.splitlines()) == 1
    assert "does not exist" in err


def test_resume_check_of_a_good_file(results, tmp_path, capsys):
    copy = tmp_path / "copy.h5"
    shutil.copy(results / "silo.h5", copy)
    assert cli.main(["run", "--resume", str(copy), "--realizations", "2", "--check"]) == 2
    assert "already holds 3 realizations" in capsys.readouterr().err
    assert cli.main(["run", "--resume", str(copy), "--realizations", "4", "--check"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("valid: ") and "resuming" in out
