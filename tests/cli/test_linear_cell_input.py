"""The linear cell on the command line: a run too short to fit the slope."""
import pytest

from helpers import LINEAR_CELL_BASE as BASE

pytestmark = pytest.mark.slow


def test_compare_reports_an_unfitted_slope(run_cli, tmp_path):
    """A run too short to measure the centre-plane profile: compare says the slope was not
    fitted, instead of failing."""
    out = tmp_path / "tiny.h5"
    args = ["run", "--no-figure", "--quiet", "-o", str(out)]
    for a in BASE[:-3] + ["spot.step=3", "geometry.height=24", "run.spots=3",
                          "run.realizations=2", "linear.steps=5"]:
        args += ["--set", a]
    run = run_cli(*args)
    assert run.returncode == 0, run.stderr
    proc = run_cli("compare", str(out))
    assert proc.returncode in (0, 1) and "Traceback" not in proc.stderr, proc.stderr
    assert "not fitted" in proc.stdout, proc.stdout
