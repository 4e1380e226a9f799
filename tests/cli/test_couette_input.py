"""The Couette cell's bad input on the command line: exit 2, no traceback."""
import pytest

pytestmark = pytest.mark.slow


def test_cli_bad_couette_input_exits_2(run_cli, tmp_path):
    proc = run_cli("run", "--set", "geometry.kind=couette", "--set", "material.friction_angle=90",
                   cwd=tmp_path)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "friction_angle" in proc.stderr
