"""Bad Couette tracer settings on the command line: exit 2 with one line."""
import pytest

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("setting, words", [
    ("tracers.count=100000", "[tracers] count = 100000: 100000 tracer grains do not fit; at "
     "most 8640 fit in the annulus 30 < r < 60 d"),
    ("spot.radius=16", "[spot] radius = 16.0: must be below half the gap"),
])
def test_bad_couette_tracer_settings_exit_2(run_cli, tmp_path, setting, words):
    proc = run_cli("run", "--set", "geometry.kind=couette", "--set", setting,
                   "-o", str(tmp_path / "x.h5"))
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], proc.stderr
