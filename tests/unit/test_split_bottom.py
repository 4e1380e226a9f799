"""The cylindrical split-bottom cell in the layer approximation (seed section 3, Fig. 4): the
axisymmetric continuum against the separable exact solution, the 3D walk against the
continuum, the seed's finding (a band about L wide above the split), and bad input."""
import math

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid

from mcspot import config
from mcspot.analysis.compare import compare
from mcspot.physics.continuum import solve_axisymmetric_fokker_planck
from mcspot.io.results import read_result
from helpers import pooled_run
from mcspot.physics.shear_zone import fit_erf_profile
from mcspot.geometries.split_bottom import SplitBottom
from mcspot.physics.torque_minimization import band

SMALL = ["geometry.kind=split_bottom", "geometry.split_radius=30", "geometry.outer_radius=45",
         "geometry.height=24", "geometry.vertical_drift=0.3", "run.workers=1"]


def small(*extra):
    return config.load(assignments=SMALL + list(extra))


def test_continuum_is_separable_with_the_zero_radial_flux_profile():
    """With R_b fixed and spots entering with the slice profile f(r) = exp(∫ m_r/D dr), the
    exact solution is f(r) g(z), g = (1 − e^{−v(H − z)/D}) / v per unit inflow: the radial
    flux vanishes and the drift's jump at R_b is carried exactly."""
    g = SplitBottom.from_config(small("geometry.ring_boundary=split"))
    fine, rate, split, d_rr, theta, shear, m_z, diffusion = g.solver_inputs(g.boundary)
    assert np.all(d_rr == diffusion) and np.all(shear == 0)      # the seed rule: D = L²/2
    r, z = fine.x, fine.z
    dense = np.linspace(fine.x_lo, fine.x_hi, 200_001)
    log_f = cumulative_trapezoid(g.moments(dense, np.zeros_like(dense))[:, 0] / diffusion,
                                 dense, initial=0.0)
    centre = np.argmin(np.abs(r - g.split_radius))
    f = np.exp(np.interp(r, dense, log_f))
    f /= f[centre]
    source = f * r * fine.hx
    source /= source.sum()
    sol = solve_axisymmetric_fokker_planck(fine, rate, split, d_rr, theta, shear, m_z,
                                           diffusion, source)
    band_rows = np.abs(r - g.split_radius) < 6 * g.step
    profile = sol.density / sol.density[centre]
    assert np.max(np.abs(profile[band_rows] / f[band_rows, None] - 1)) < 2e-4
    per_height = (sol.density * r[:, None] * fine.hx).sum(axis=0) * 2 * math.pi
    exact = (1 - np.exp(-m_z * (g.height - z) / diffusion)) / m_z
    middle = (z > 0.1 * g.height) & (z < 0.9 * g.height)
    assert np.max(np.abs(per_height[middle] / exact[middle] - 1)) < 2e-3
    assert np.max(np.abs(sol.flux_r)) < 1e-3 * np.max(sol.flux_z)


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    path = tmp_path_factory.mktemp("split") / "split.h5"
    cfg = small("geometry.ring_boundary=split", "walk.substeps=64", "run.realizations=8",
                "run.spots=6000")
    pooled_run(cfg, path)
    return read_result(path)


def test_walk_agrees_with_the_continuum(small_run):
    c = compare(small_run)
    assert c.agree, c
    assert {f.name for f in c.fields} >= {"spot_density", "angular_velocity"}


def test_walk_disagrees_with_the_continuum_of_another_drift(small_run, tmp_path):
    """Power: the same Monte Carlo against the continuum of a 20 % larger vertical drift."""
    other = SplitBottom.from_config(small("geometry.ring_boundary=split", "walk.substeps=64",
                                          "geometry.vertical_drift=0.36"))
    fields, _ = other.continuum()
    density = small_run.fields["spot_density"]
    mask = other.comparison_mask(small_run.config.compare) & (small_run.visits >= 1000)
    z = (density.mean - fields["spot_density"])[mask] / density.sem[mask]
    assert np.sum(z * z) / mask.sum() > 5


def test_band_is_about_L_wide_and_goes_straight_up(small_run):
    """Seed Fig. 4: R_c within L of R_s and W of order L at every height, the Monte Carlo's
    fits beside the continuum's within their standard errors."""
    from mcspot.geometries import make_geometry
    a = make_geometry(small_run.config).analysis(small_run.fields, small_run.continuum)
    L, rs = a["step"], a["split_radius"]
    centre, width = np.array(a["center"]), np.array(a["width"])
    assert len(centre) >= 4
    assert np.all(np.abs(centre - rs) < L)
    assert np.all((width > 0.5 * L) & (width < 1.5 * L))
    zc = (centre - np.array(a["continuum_center"])) / np.array(a["center_sem"])
    assert np.sum(zc * zc) / len(zc) < 3, zc


def test_band_boundary_is_a_fixed_point_near_the_split():
    g = SplitBottom.from_config(small("geometry.ring_boundary=band"))
    boundary, iterations, change = g._band_centre
    assert change < 0.01 and iterations < 8
    assert np.max(np.abs(boundary - g.split_radius)) < 0.1 * g.step


def test_band_follows_an_imposed_torque_boundary_and_stays_narrow():
    """With R_b(z) the torque-minimisation band, the continuum's centre follows it (the
    position is the stress field's) while the width stays of order L (the spot model's)."""
    cfg = small("geometry.ring_boundary=torque", "geometry.height=18",
                "compare.exclude_bottom=1.5", "compare.exclude_top=1.5")
    g = SplitBottom.from_config(cfg)
    fields, _ = g.continuum()
    shape = band(g.split_radius, g.height)
    top = np.flatnonzero(g.grid.z <= g.height - g.step)[-1]
    zc = g.grid.z[top]
    expected = np.interp(zc, shape.z[::-1], shape.r[::-1])
    assert g.split_radius - expected > g.step            # the imposed band moves inward
    near = np.abs(g.grid.x - expected) < 8 * g.step
    fit = fit_erf_profile(g.grid.x[near], fields["angular_velocity"][near, top],
                          np.full(near.sum(), 1e-3))
    assert abs(fit.center - expected) < 0.1 * g.step
    assert 0.5 * g.step < fit.width < 1.5 * g.step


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


def test_kernel_matches_the_numpy_reference():
    """The numba walk and its plain-NumPy reference (other draw order): the radial profiles
    of occupancy and azimuthal flux, and the steps per spot, agree within batch errors."""
    from mcspot.physics.reference import walk_split_bottom as numpy_walk
    g = SplitBottom.from_config(small("geometry.ring_boundary=split", "walk.substeps=4"))
    table, du = g.ring_table
    profiles = {"numba": [], "numpy": []}
    for batch in range(8):
        sums = g.walk(np.random.default_rng(batch), 400)
        profiles["numba"].append(np.concatenate([sums.occupancy.sum(axis=1),
                                                 sums.flux[..., 1].sum(axis=1),
                                                 [sums.steps]]) / 400)
        ref, exited, steps = numpy_walk(np.random.default_rng(100 + batch),
                                        np.full(400, g.split_radius), g.substeps, g.step,
                                        g.vertical_drift, g.inner_radius, g.outer_radius,
                                        g.height, table, du, g.boundary, g.boundary_dz, g.grid,
                                        g.max_steps)
        assert exited == 400
        profiles["numpy"].append(np.concatenate([ref[..., 0].sum(axis=1),
                                                 ref[..., 2].sum(axis=1), [steps]]) / 400)
    a, b = (np.array(profiles[k]) for k in ("numba", "numpy"))
    sem = np.sqrt((a.var(axis=0, ddof=1) + b.var(axis=0, ddof=1)) / 8)
    used = sem > 0
    z = (a.mean(axis=0) - b.mean(axis=0))[used] / sem[used]
    assert np.all(np.abs(z) < 5) and np.mean(z * z) < 2.5, z


def test_slipline_rule_agrees_with_its_continuum(tmp_path):
    """The slip-line rule slice by slice: the walk against the continuum with the full
    in-plane diffusion tensor, outside the singular layer at R_b (docs/physics.md §4d); the
    band stays at the split and is narrower than L."""
    path = tmp_path / "slipline.h5"
    cfg = small("geometry.ring_boundary=split", "walk.rule=slipline", "walk.substeps=64",
                "compare.exclude_boundary=4", "run.realizations=8", "run.spots=4000")
    pooled_run(cfg, path)
    result = read_result(path)
    c = compare(result)
    assert c.agree, c
    a = c.analysis
    assert len(a["center"]) >= 4
    assert np.all(np.abs(np.array(a["center"]) - a["split_radius"]) < a["step"])
    assert np.all(np.array(a["width"]) < a["step"])
