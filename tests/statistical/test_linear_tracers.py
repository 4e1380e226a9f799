"""Grain tracers in the 3D linear split-bottom cell: the tracer velocity field against the
smoothed continuum, with a power check."""
import numpy as np
import pytest

from mcspot.engine.realization import run_realization
from mcspot.geometries import make_geometry
from helpers import linear_tracer_cfg as _cfg

pytestmark = pytest.mark.slow


def _signed_mean(fields, name, rows, sign):
    return float((fields[name] * sign)[rows].mean())


def test_tracer_velocity_is_the_smoothed_bare_velocity():
    """Per realization, over the bins at least L + R_s below the surface
    (``comparison_mask``): u_y odd in x, so averaged with sign(x). The tracer u_y over the
    bare u_y (same realization: it cancels the amplitude that the continuum leaves open and
    most of the noise) agrees with the ratio of the smoothed to the bare continuum to 4
    standard errors over 16 realizations (z = −0.76), and is more than 4 of them from the
    ratio without smoothing (power; z = 6.4). Tracer u_x (with sign(x)) and u_z are zero to
    4 standard errors (z = −1.3, +1.1), each 4 standard errors below 15 % of the tracer u_y
    (power)."""
    cfg = _cfg("tracers.packing_fraction=0.3", "run.spots=120", "compare.min_visits=0")
    g = make_geometry(cfg)
    n = 16
    reals = [run_realization(cfg, k) for k in range(n)]
    tracer_rows = g.comparison_mask(cfg.compare, "tracer_velocity_y")
    bare_rows = g.comparison_mask(cfg.compare, "velocity_y")
    sign = np.sign(g.grid.x)[:, None] * np.ones(g.grid.shape)
    continuum, _ = g.continuum()
    ratio = np.array([_signed_mean(r.fields, "tracer_velocity_y", tracer_rows, sign)
                      / _signed_mean(r.fields, "velocity_y", bare_rows, sign) for r in reals])
    bare = _signed_mean(continuum, "velocity_y", bare_rows, sign)
    smoothed = _signed_mean(continuum, "tracer_velocity_y", tracer_rows, sign) / bare
    unsmoothed = _signed_mean(continuum, "velocity_y", tracer_rows, sign) / bare
    mean, sem = ratio.mean(), ratio.std(ddof=1) / np.sqrt(n)
    assert abs(mean - smoothed) < 4 * sem, (mean, sem, smoothed)
    assert abs(mean - unsmoothed) > 4 * sem, (mean, sem, unsmoothed)
    uy = np.mean([_signed_mean(r.fields, "tracer_velocity_y", tracer_rows, sign) for r in reals])
    for name, weight in (("tracer_velocity_x", sign), ("tracer_velocity_z", np.ones_like(sign))):
        v = np.array([_signed_mean(r.fields, name, tracer_rows, weight) for r in reals])
        z = v.mean() / (v.std(ddof=1) / np.sqrt(n))
        assert abs(z) < 4, (name, v.mean(), z)
        assert 4 * v.std(ddof=1) / np.sqrt(n) < 0.15 * abs(uy), (name, v.std(ddof=1), uy)
