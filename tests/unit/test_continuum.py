"""The continuum solver against exact solutions, and the normalisation of the references."""
import numpy as np
import pytest

from mcspot import config
from mcspot.physics.continuum import kinematic_velocity_z, segment_overlap, solve_box_fokker_planck
from mcspot.physics.grid import Grid
from mcspot.geometries.silo import Silo


def test_full_width_source_gives_the_1d_boundary_layer():
    """Orifice as wide as the silo: ρ(z) = Q/(vW) (1 − exp(−v (H − z) / D)), u_z = −Q/W."""
    cfg = config.load(assignments=["geometry.orifice_width=60", "spot.step=3", "grid.spacing=3"])
    silo = Silo.from_config(cfg)
    fields, _ = silo.continuum()
    v, d, q, w, h = 3.0, 4.5, 1.0, 60.0, 90.0
    edges = silo.grid.z_edges
    # bin average of the exact profile
    exact = q / (v * w) * (1 - (d / v) * (np.exp(-v * (h - edges[1:]) / d)
                                          - np.exp(-v * (h - edges[:-1]) / d)) / np.diff(edges))
    # fourth order: 1e-10 in the bulk, 1e-4 in the top bin across the L/2 boundary layer
    assert np.allclose(fields["spot_density"][:, :-8], exact[None, :-8], rtol=1e-9)
    assert np.allclose(fields["spot_density"], exact[None, :], rtol=1e-4)
    assert np.allclose(fields["velocity_z"], -q / w, rtol=1e-9)
    assert np.allclose(fields["velocity_x"], 0.0, atol=1e-12)


def test_discharge_crosses_every_height(small_cfg):
    silo = Silo.from_config(small_cfg)
    fields, _ = silo.continuum()
    through_rows = fields["velocity_z"].sum(axis=0) * silo.grid.hx
    assert np.allclose(through_rows, -small_cfg.flow.discharge, rtol=1e-9)


def test_richardson_converges_fourth_order(small_cfg):
    """Halving the solver cells shrinks the extrapolated error ~16x; the default refinement
    is converged far below Monte Carlo precision (1e-4)."""
    silo = Silo.from_config(small_cfg)
    a, _ = silo.continuum(refine=1)
    b, _ = silo.continuum(refine=2)
    c, _ = silo.continuum(refine=8)
    err_a = np.max(np.abs(a["spot_density"] - c["spot_density"]))
    err_b = np.max(np.abs(b["spot_density"] - c["spot_density"]))
    assert err_b < err_a / 8
    default, _ = silo.continuum()
    rel = np.abs(default["spot_density"] / c["spot_density"] - 1)
    assert np.max(rel[:, 2:]) < 1e-4


def test_kinematic_profile_carries_the_discharge():
    x = np.linspace(-30, 30, 6001)
    for z in (5.0, 30.0, 80.0):
        u = kinematic_velocity_z(x, z, -3.0, 3.0, 1.5, 2.0, -30.0, 30.0)
        flux = np.sum(0.5 * (u[1:] + u[:-1]) * np.diff(x))
        assert flux == pytest.approx(-2.0, rel=1e-6)


def test_kinematic_profile_variance_is_2bz_plus_orifice():
    x = np.linspace(-400, 400, 80001)
    z, b, w = 50.0, 1.5, 6.0
    u = kinematic_velocity_z(x, z, -w / 2, w / 2, b, 1.0, -400.0, 400.0)
    var = np.sum(x * x * u) / np.sum(u)
    assert var == pytest.approx(2 * b * z + w * w / 12, rel=1e-6)


def test_source_is_normalised():
    edges = np.linspace(-30, 30, 41)
    overlap = segment_overlap(edges, -3.3, 2.9)
    assert overlap.sum() == pytest.approx(6.2, rel=1e-12)
    assert np.all(overlap >= 0) and np.all(overlap <= 1.5 + 1e-12)


def cross_diffusion_moment_shift(cross: float, h: float, solve_cross: bool = True):
    """A plume from a narrow source in a wide box: m = ẑ, C = [[1, c], [c, 1]]. Far from the
    walls, ∂_x J_x + ∂_z J_z = 0 gives d/dz ∫ x J_z dx = ∫ J_x dx = −D_xz d/dz ∫ ρ dx, so
    between two heights ΔM = −D_xz ΔN: (ΔM, −D_xz ΔN), heights 3 d and 7.5 d (ρ falls
    toward the absorbing top at 8 d)."""
    nx, nz = int(60 / h), int(8 / h)
    grid = Grid(-30, 30, 0, 8, nx, nz)
    moments = np.zeros((nx, nz, 5))
    moments[..., 1] = moments[..., 2] = moments[..., 4] = 1.0
    moments[..., 3] = cross if solve_cross else 0.0
    source = np.exp(-grid.x ** 2 / 2)
    sol = solve_box_fokker_planck(grid, moments, source / source.sum())
    n = sol.density.sum(axis=0) * grid.hx
    m = (grid.x[:, None] * sol.flux_z).sum(axis=0) * grid.hx
    i, j = np.argmin(abs(grid.z - 3.0)), np.argmin(abs(grid.z - 7.5))
    top = (sol.density[:, -1] / grid.hz).sum() * grid.hx      # 2 D_zz ρ / hz, D_zz = 1/2
    return m[j] - m[i], -0.5 * cross * (n[j] - n[i]), top


def test_solver_cross_diffusion_shifts_the_flux_centroid_as_derived():
    errors = []
    for h in (0.2, 0.1, 0.05):
        shift, expected, top = cross_diffusion_moment_shift(0.4, h)
        assert abs(top - 1.0) < 1e-12                # conservative: the source leaves the top
        errors.append(abs(shift - expected))
        assert abs(shift - expected) < 0.05 * abs(expected)
    assert errors[0] / errors[1] > 3 and errors[1] / errors[2] > 3, errors   # second order
    # power: without the cross term the centroid does not move
    shift, expected, _ = cross_diffusion_moment_shift(0.4, 0.1, solve_cross=False)
    assert abs(shift) < 1e-12 and abs(expected) > 0.05


def test_nuisance_response_is_the_derivative(small_cfg):
    """∂field/∂δ against a finite difference: widen the orifice variance by ε L²."""
    silo = Silo.from_config(small_cfg)
    response = silo.nuisance_response()
    base, _ = silo.continuum()
    # a uniform orifice of width w has variance w²/12: a wider one, same centre, adds ε L²
    eps = 0.05
    w = small_cfg.geometry.orifice_width
    wider = np.sqrt(w * w + 12 * eps * small_cfg.spot.step ** 2)
    moved, _ = Silo.from_config(small_cfg.replace(geometry={"orifice_width": wider})).continuum()
    far = slice(silo.grid.nz // 3, 2 * silo.grid.nz // 3)   # where only the variance matters
    for name in ("spot_density", "velocity_z"):
        fd = (moved[name] - base[name])[:, far] / eps
        scale = np.max(np.abs(fd))
        assert np.max(np.abs(fd - response[name][:, far])) < 0.05 * scale
