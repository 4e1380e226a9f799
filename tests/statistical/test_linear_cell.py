"""The linear split-bottom cell: seed Eq. 5 (ρ ∝ exp(2z/L) in the centre plane) from the
Monte Carlo, for two spot sizes, with a power check, and the fields against the continuum."""
import pytest

from mcspot import config
from mcspot.analysis.compare import compare
from mcspot.io.results import read_result
from helpers import LINEAR_CELL_BASE as BASE
from helpers import pooled_run

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("step, height", [(3.0, 24.0), (5.0, 30.0)])
def test_centre_plane_slope_is_two_over_L(tmp_path, step, height):
    cfg = config.load(assignments=BASE + [f"spot.step={step}", f"geometry.height={height}"])
    path = tmp_path / "linear.h5"
    pooled_run(cfg, path)
    c = compare(read_result(path))
    a = c.analysis
    assert len(a["slope_range"]) == 2 and a["slope_range"][1] - a["slope_range"][0] >= 2 * step
    assert abs(a["slope"] - 2 / step) < 4 * a["slope_sem"], a
    assert a["slope_sem"] < 0.02 * (2 / step)                 # the test has power
    assert c.agree, c
