"""Grain tracers in the 3D linear split-bottom cell: the displaced grain volume of one part
on a lattice of tracers (uniform and Gaussian w), the cell-list kernel against brute force
(periodic y, reflections), tracers passive, bad settings, the run file."""
import math

import numpy as np
import pytest
from scipy.integrate import quad

from mcspot import config, kernels
from mcspot.engine.realization import realization_seed
from mcspot.geometries import make_geometry
from mcspot.physics.tracers import Influence, box_cells_3d, fresh_anchor, initial_positions_box3d
from helpers import linear_tracer_cfg as _cfg


def _reflect(v, lo, hi):
    return np.array([kernels.reflect_into(float(a), lo, hi)[0] for a in v])


@pytest.mark.parametrize("kind", ["uniform", "gaussian"])
def test_grain_volume_displaced_by_a_part_on_a_lattice(kind):
    """Tracers on a cubic lattice of spacing h, each standing for the grain volume φ_p h³,
    far from the walls: one part ΔR moves them by Σ φ_p h³ Δp = −S ΔR, S = φ_p h³ Σ w.

    Exact bounds on S for one credit point m: every point q of the lattice cube around p has
    |q − m| within a = √3 h/2 of |p − m|, and w is non-increasing in the distance, so
    φ_p ∫ w(r + a) dV ≤ S ≤ φ_p ∫ w(max(r − a, 0)) dV. Averaged over m uniform in a lattice
    cell, E[S] = φ_p ∫ w dV = V_s exactly: the mean over 64 random m is V_s to 4 standard
    errors. The kernel's total displacement is −(Σ w) ΔR to rounding; no tracer is lost."""
    inf = Influence(kind, 2.5, 0.1, 0.6, dimension=3)
    h, box = 0.25, 4.0
    c = (np.arange(-box / h, box / h) + 0.5) * h
    x, y, z = (a.ravel().copy() for a in np.meshgrid(c, c + 10.0, c + 10.0, indexing="ij"))
    kind_code, radius, w0, inv = inf.kernel_args()

    def radial(shift):
        return inf.packing_fraction * quad(
            lambda r: 4 * np.pi * r * r * inf(np.array(max(r + shift, 0.0) ** 2)), 0,
            radius + abs(shift), points=[radius - shift], limit=200)[0]
    lower, upper = radial(math.sqrt(3) * h / 2), radial(-math.sqrt(3) * h / 2)
    assert lower < inf.free_volume < upper
    rng = np.random.default_rng(4)
    values = []
    for _ in range(64):
        tx, ty, tz = x.copy(), y.copy(), z.copy()
        cells = box_cells_3d(tx, ty, tz, (-40.0, 40.0, 0.0, 20.0), 20.0, radius)
        m = rng.uniform(-h / 2, h / 2, 3)
        step = rng.normal(0.0, 1.0, 3)
        tsums = np.zeros((1, 1, 3))
        moved = kernels.move_tracers_box3d(
            np.array([[m[0], 10.0 + m[1], 10.0 + m[2], *step]]), np.zeros((1, 2), dtype=int), 1,
            (kind_code, radius, w0, inv), (tx, ty, tz, fresh_anchor(tx, tz)), cells,
            (-40.0, 40.0, 0.0, 20.0), tsums, (-40.0, 0.0, 1 / 80, 1 / 20))
        r2 = (x - m[0]) ** 2 + (y - 10 - m[1]) ** 2 + (z - 10 - m[2]) ** 2
        w_sum = inf(r2).sum()
        assert moved == (r2 < radius ** 2).sum() and len(tx) == len(x)
        displacement = np.array([(tx - x).sum(), (ty - y).sum(), (tz - z).sum()])
        assert np.allclose(displacement, -w_sum * step, rtol=1e-9, atol=1e-12)
        assert np.allclose(tsums[0, 0], -w_sum * step, rtol=1e-9, atol=1e-12)
        s = inf.packing_fraction * h ** 3 * w_sum
        assert lower <= s <= upper
        values.append(s)
    mean, sem = np.mean(values), np.std(values, ddof=1) / np.sqrt(len(values))
    assert abs(mean - inf.free_volume) < 4 * sem, (mean, sem, inf.free_volume)
    assert sem < 0.01 * inf.free_volume                     # the test has power


def test_normalisation_and_projected_stencil():
    """φ_p ∫ w dV = V_s by quadrature (uniform and Gaussian), and the (x, z) stencil (w
    integrated along y, then over the cells) sums to 1 to its sub-cell accuracy."""
    for kind in ("uniform", "gaussian"):
        inf = Influence(kind, 2.5, 0.1, 0.6, dimension=3)
        total = quad(lambda r: 4 * np.pi * r * r * inf(np.array(r * r)), 0, 2.5)[0]
        assert abs(inf.packing_fraction * total - inf.free_volume) < 1e-9
        assert abs(inf.normalised_stencil(0.125, 0.125).sum() - 1) < 1e-4


@pytest.mark.parametrize("length", [6.0, 12.0])
def test_3d_part_moves_exactly_the_tracers_within_the_radius(length):
    """200 parts in a row against brute force (nearest periodic image in y): exactly the
    tracers within R_s of the credit point move, by −w ΔR, mirrored at the walls, bottom
    and surface, y modulo the period; the bin sums hold −w ΔR at the old (x, z); the cells
    stay right as tracers change cell (large parts, so that many do). Period 6: two cells
    along y, each scanned once."""
    inf = Influence("gaussian", 2.5, 0.5, 0.6, dimension=3)
    xl, xr, zb, zt = -5.0, 5.0, 0.0, 8.0
    rng = np.random.default_rng(2)
    tx, ty, tz = initial_positions_box3d(rng, 3000, "random", xl, xr, length, zt)
    cells = box_cells_3d(tx, ty, tz, (xl, xr, zb, zt), length, inf.radius)
    kind, radius, w0, inv = inf.kernel_args()
    for _ in range(200):
        m = np.array([rng.uniform(xl, xr), rng.uniform(0, length), rng.uniform(zb, zt)])
        step = rng.normal(0, 60, 3)
        before = np.array([tx, ty, tz])
        tsums = np.zeros((10, 8, 3))
        moved = kernels.move_tracers_box3d(np.array([[*m, *step]]), np.zeros((1, 2), dtype=int),
                                           1, inf.kernel_args(),
                                           (tx, ty, tz, fresh_anchor(tx, tz)), cells,
                                           (xl, xr, zb, zt), tsums, (xl, zb, 1.0, 1.0))
        d = before - m[:, None]
        d[1] -= length * np.round(d[1] / length)
        r2 = (d ** 2).sum(axis=0)
        hit = r2 < radius ** 2
        assert moved == hit.sum() and hit.sum() > 0
        after = np.array([tx, ty, tz])
        assert np.array_equal(after[:, ~hit], before[:, ~hit])
        w = inf(r2[hit])
        ex = before[:, hit] - w * step[:, None]
        assert np.allclose(tx[hit], _reflect(ex[0], xl, xr), rtol=0, atol=1e-12)
        assert np.allclose(ty[hit], np.mod(ex[1], length), rtol=0, atol=1e-12)
        assert np.allclose(tz[hit], _reflect(ex[2], zb, zt), rtol=0, atol=1e-12)
        ix = np.minimum((before[0, hit] - xl).astype(int), 9)
        iz = np.minimum((before[2, hit] - zb).astype(int), 7)
        for k in range(3):
            expected = np.zeros((10, 8))
            np.add.at(expected, (ix, iz), -w * step[k])
            assert np.allclose(tsums[..., k], expected, rtol=1e-12, atol=1e-12)
        assert np.all((tx >= xl) & (tx <= xr) & (ty >= 0) & (ty <= length) & (tz >= zb)
                      & (tz <= zt))


def test_tracers_are_passive_and_stay_inside():
    """The spots walk bit for bit as without tracers (tracer starts and spot y's come from a
    child stream); every tracer stays in the box, none is lost."""
    plain = make_geometry(_cfg())
    with_tracers = make_geometry(_cfg("tracers.count=500"))
    assert "tracer_velocity_y" not in plain.FIELDS
    assert {f"tracer_velocity_{c}" for c in "xyz"} <= set(with_tracers.FIELDS)
    a = plain.walk(np.random.default_rng(realization_seed(5, 0)), 30)
    b = with_tracers.walk(np.random.default_rng(realization_seed(5, 0)), 30)
    assert a.tracers is None and np.array_equal(a.occupancy, b.occupancy)
    assert np.array_equal(a.flux, b.flux)
    s = b.tracers.samples
    assert s.shape == (30 // 100 + 2, 500, 3) and np.all(np.isfinite(s))
    assert np.all((np.abs(s[..., 0]) <= 15) & (s[..., 1] >= 0) & (s[..., 1] <= 10)
                  & (s[..., 2] >= 0) & (s[..., 2] <= 24))
    assert b.tracers.updates > 0 and len(b.tracers.exit_step) == 500


@pytest.mark.parametrize("setting, words", [
    ("spot.free_volume=0.6", "[spot] free_volume = 0.6: must be a free volume V_s in (0, "
     "0.5236] d^3 (at most one grain, pi d^3/6)"),
    ("spot.radius=0.3", "[spot] radius = 0.3: must be a spot radius R_s >= 0.5"),
    ("tracers.count=20000", "[tracers] count = 20000: 20000 tracer grains do not fit; at most "
     "8250 fit in the 30 x 10 x 24 d tracer box at [spot] packing_fraction = 0.6"),
    ("tracers.packing_fraction=0.7", "[tracers] packing_fraction = 0.7: 9626 tracer grains do "
     "not fit"),
    ("linear.tracer_length=4", "[linear] tracer_length = 4.0: must exceed twice [spot] radius"),
])
def test_bad_linear_tracer_settings(setting, words):
    extra = [] if setting.startswith(("tracers.", "spot.radius")) else ["tracers.count=10"]
    with pytest.raises(config.ConfigError) as err:
        _cfg(setting, *extra)
    assert words in str(err.value), str(err.value)


def test_run_file_loads_and_few_tracers_per_bin_warn(repo):
    import os
    cfg = config.load(os.path.join(repo, "runs", "linear_tracers.toml"))
    g = make_geometry(cfg)
    assert g.tracers.count == 9167 and g.warnings() == []
    sparse = make_geometry(_cfg("tracers.packing_fraction=0.05"))
    (line,) = sparse.warnings()
    assert "0.96 tracers per (x, z) bin" in line and "exp(-0.96) = 0.38" in line
