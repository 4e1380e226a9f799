"""The split-bottom cell's bad input on the command line: exit 2 naming the setting, and the
warning of a tight step budget."""
import pytest

from helpers import SPLIT_BOTTOM_SMALL as SMALL

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("assignment, fragment", [
    ("geometry.split_radius=50", "[geometry] split_radius = 50.0: the split must lie between"),
    ("geometry.inner_radius=35", "[geometry] split_radius = 30.0: the split must lie between"),
    ("geometry.height=0", "[geometry] height = 0"),
    ("geometry.height=-5", "[geometry] height = -5"),
    ("geometry.vertical_drift=0", "[geometry] vertical_drift = 0"),
    ("walk.max_steps=20", "spots need 27 steps on average"),
    ("geometry.ring_boundary=sideways", "[geometry] ring_boundary = 'sideways'"),
    ("walk.backward_fraction=0.1", "applies to the slip-line rule only"),
    ("compare.exclude_top=6", "leave nothing of height = 24.0 d to compare"),
])
def test_bad_input_is_named(run_cli, assignment, fragment):
    args = ["run", "--no-figure", "--quiet"]
    for a in SMALL + [assignment]:
        args += ["--set", a]
    out = run_cli(*args)
    assert out.returncode == 2, out.stderr
    assert fragment in out.stderr and "Traceback" not in out.stderr, out.stderr


def test_torque_boundary_into_the_inner_cylinder_is_refused(run_cli):
    args = ["run", "--no-figure", "--quiet"]
    for a in SMALL + ["geometry.ring_boundary=torque", "geometry.height=18",
                      "geometry.inner_radius=25", "compare.exclude_top=1.5"]:
        args += ["--set", a]
    out = run_cli(*args)
    assert out.returncode == 2 and "within a step of inner_radius = 25.0" in out.stderr, \
        out.stderr


def test_torque_boundary_beyond_the_open_band_is_refused(run_cli):
    args = ["run", "--no-figure", "--quiet"]
    for a in SMALL + ["geometry.ring_boundary=torque", "geometry.height=22.5"]:
        args += ["--set", a]
    out = run_cli(*args)
    assert out.returncode == 2 and "no open torque-minimisation band" in out.stderr, out.stderr


def test_tight_step_budget_warns_with_the_numbers(run_cli, tmp_path):
    args = ["run", "--no-figure", "--quiet", "--output", str(tmp_path / "w.h5")]
    for a in SMALL + ["walk.max_steps=40", "run.realizations=2", "run.spots=200",
                      "walk.substeps=4"]:
        args += ["--set", a]
    out = run_cli(*args)
    assert out.returncode == 0, out.stderr
    assert "warning: [walk] max_steps = 40: spots need 27 ± 17 steps" in out.stderr, out.stderr
