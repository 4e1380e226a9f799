"""Grain tracers in the closed Couette cell: no radial drift away from the walls (with a
power check), and the azimuthal tracer velocity against the smoothed bare u_θ."""
import numpy as np
import pytest

from mcspot.engine.realization import realization_seed, run_realization
from mcspot.geometries import make_geometry
from helpers import couette_tracer_cfg as _cfg

pytestmark = pytest.mark.slow


def _displacements(samples, edges):
    """One realization's mean radial and azimuthal (r Δθ) displacement between successive
    trajectory samples, of the tracers starting each sample interval in each radial bin
    of ``edges``: (radial, azimuthal), one value per bin."""
    x, y = samples[..., 0], samples[..., 1]
    r, theta = np.hypot(x, y), np.arctan2(y, x)
    dr = (r[1:] - r[:-1]).ravel()
    dt = (np.angle(np.exp(1j * (theta[1:] - theta[:-1]))) * r[:-1]).ravel()
    idx = np.digitize(r[:-1].ravel(), edges) - 1
    ok = (idx >= 0) & (idx < len(edges) - 1)
    n = np.bincount(idx[ok], minlength=len(edges) - 1)
    return np.bincount(idx[ok], dr[ok], len(n)) / n, np.bincount(idx[ok], dt[ok], len(n)) / n


def test_tracers_do_not_drift_radially_away_from_walls_and_the_test_has_power():
    """In the closed cell no grain crosses a circle on average. From the trajectories of
    each realization: the mean radial displacement per sample interval of the tracers that
    start it at least R_s beyond the wall layer (3 sub-step lengths) of the inner wall,
    averaged over six 1 d bins there; over 20
    realizations its mean is zero to its standard error (|z| < 4). Power: a radial drift of
    3 % of the azimuthal displacement on the same bins would stand at more than 4 standard
    errors, and the same statistic over the first R_s next to the inner wall sees the
    inward push there (|z| > 6: ŵ reaches the wall layer, where the credited u_r is
    inward)."""
    cfg = _cfg("tracers.count=3000", "run.spots=600", "tracers.sample_interval=20")
    g = make_geometry(cfg)
    margin = 3 * g.step / np.sqrt(g.substeps) + g.tracers.influence.radius
    away = np.arange(g.inner_radius + margin, g.inner_radius + margin + 6.01, 1.0)
    wall = np.array([g.inner_radius, g.inner_radius + g.tracers.influence.radius])
    stats = {"r": [], "theta": [], "wall": []}
    for k in range(20):
        t = g.walk(np.random.default_rng(realization_seed(cfg.run.seed, k)), 600).tracers
        radial, azimuthal = _displacements(t.samples, away)
        stats["r"].append(radial.mean())
        stats["theta"].append(azimuthal.mean())
        stats["wall"].append(_displacements(t.samples, wall)[0][0])
    mean = {k: np.mean(v) for k, v in stats.items()}
    sem = {k: np.std(v, ddof=1) / np.sqrt(len(v)) for k, v in stats.items()}
    assert abs(mean["r"] / sem["r"]) < 4, (mean, sem)
    assert mean["theta"] / sem["theta"] > 20
    assert 0.03 * mean["theta"] > 4 * sem["r"], (mean, sem)
    assert abs(mean["wall"] / sem["wall"]) > 6, (mean, sem)


def _aggregate(fields, name, rows):
    """One realization's field averaged over the bins ``rows`` (all θ)."""
    return float(fields[name][rows].mean())


def test_tracer_velocity_fields_away_from_walls():
    """The per-kick tracer velocity field, per realization averaged over θ and the bins at
    least R_s beyond both wall layers (``comparison_mask``): its azimuthal part agrees with the smoothed continuum u_θ
    (scaled by the bare Monte Carlo's amplitude, which the continuum leaves open,
    docs/physics.md §5) to 4 standard errors; and over the bins next to the inner wall,
    where ŵ reaches the wall layer of the credited u_r, the radial part is clearly nonzero.
    Away from the walls the radial part is zero to 4 standard errors, where 5 % of the
    azimuthal part would stand out (kicks credited at the tracers' anchors, docs/physics.md
    §7; credited just before each kick it showed an inward offset of about 1 %)."""
    cfg = _cfg("tracers.count=3000", "run.spots=300")
    g = make_geometry(cfg)
    n = 14
    reals = [run_realization(cfg, k) for k in range(n)]
    visits = sum(r.visits for r in reals)
    away = g.comparison_mask(cfg.compare, "tracer_velocity_r") & (visits >= 200)
    r = g.grid.x
    wall = np.broadcast_to(((r < g.inner_radius + g.tracers.influence.radius))[:, None],
                           g.grid.shape)
    assert away.sum() >= 5
    values = {key: np.array([_aggregate(x.fields, name, rows) for x in reals])
              for key, name, rows in (("theta", "tracer_velocity_theta", away),
                                      ("r", "tracer_velocity_r", away),
                                      ("bare", "velocity_theta", away),
                                      ("wall_r", "tracer_velocity_r", wall))}
    mean = {k: v.mean() for k, v in values.items()}
    sem = {k: v.std(ddof=1) / np.sqrt(n) for k, v in values.items()}
    continuum, _ = g.continuum()
    amplitude = mean["bare"] / continuum["velocity_theta"][away].mean()
    expected = amplitude * continuum["tracer_velocity_theta"][away].mean()
    tolerance = 4 * np.hypot(sem["theta"], expected * sem["bare"] / mean["bare"])
    assert mean["theta"] / sem["theta"] > 20
    assert abs(mean["theta"] - expected) < tolerance, (mean["theta"], expected, tolerance)
    assert abs(mean["wall_r"] / sem["wall_r"]) > 6, (mean["wall_r"], sem["wall_r"])
    assert abs(mean["r"]) < 4 * sem["r"], (mean["r"], sem["r"])
    assert 0.05 * mean["theta"] > 4 * sem["r"], (mean, sem)
