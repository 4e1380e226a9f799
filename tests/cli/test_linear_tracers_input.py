"""A bad linear-cell tracer setting on the command line: exit 2 with one line."""
import pytest

pytestmark = pytest.mark.slow


def test_bad_linear_tracer_setting_exits_2(run_cli, tmp_path):
    proc = run_cli("run", "--set", "geometry.kind=linear_split_bottom", "--set",
                   "spot.free_volume=0.7", "-o", str(tmp_path / "x.h5"))
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "[spot] free_volume = 0.7: must be a free volume" in lines[0]
