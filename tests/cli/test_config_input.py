"""Bad settings on the command line: exit 2 with one line and nothing written. One case runs
in the fast tier; the others are marked slow (a subprocess each)."""
import pytest


@pytest.mark.parametrize("args", [
    pytest.param(["run", "--set", "spot.step=-1"], marks=pytest.mark.slow),
    pytest.param(["run", "--set", "geometry.orifice_width=80"], marks=pytest.mark.slow),
    pytest.param(["run", "--realizations", "0"], marks=pytest.mark.slow),
    ["run", "--set", "bogus.key=1"],
    pytest.param(["run", "no_such_run_file.toml"], marks=pytest.mark.slow),
])
def test_cli_bad_config_exits_2_with_one_line(args, tmp_path, run_cli):
    proc = run_cli(*args, cwd=tmp_path)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("mcspot: error:")
    assert not list(tmp_path.iterdir())  # nothing written
