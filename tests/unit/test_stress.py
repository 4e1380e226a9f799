"""Mohr-Coulomb Couette stresses, slip lines, and the step distributions built on them."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mcspot import kernels
from mcspot.physics.grid import Grid
from mcspot.physics.stress import (couette_psi, couette_pressure_ratio, couette_stress,
                           couette_wall_angle, slip_angle)

PHI30 = math.radians(30)


def test_check_values_for_phi_30():
    assert couette_pressure_ratio(2.0, 1.0, PHI30) == pytest.approx(0.408, abs=5e-4)
    assert math.degrees(couette_psi(2.0, 1.0, PHI30)) == pytest.approx(16.05, abs=5e-3)


@pytest.mark.parametrize("phi_deg", [20, 25, 30, 40])
def test_closed_form_solves_the_equilibrium_ode(phi_deg):
    """ψ(r) against direct integration of dψ/d ln r = −sin 2ψ / (sin φ + cos 2ψ)."""
    phi = math.radians(phi_deg)
    s = math.sin(phi)
    r0 = 1.02                                       # the ODE is singular at the wall itself
    radii = np.array([1.2, 1.5, 2.0, 3.0])
    sol = solve_ivp(lambda t, p: [-math.sin(2 * p[0]) / (s + math.cos(2 * p[0]))],
                    (math.log(r0), math.log(radii[-1])), [couette_psi(r0, 1.0, phi)],
                    t_eval=np.log(radii), rtol=1e-12, atol=1e-14)
    assert np.allclose(sol.y[0], couette_psi(radii, 1.0, phi), rtol=1e-9, atol=1e-12)


def test_stresses_balance_force_and_torque():
    """dσ_rr/dr + (σ_rr − σ_θθ)/r = 0 and r² σ_rθ = const, from P and ψ on a fine grid."""
    grid = Grid(1.0, 2.0, 0.0, 2 * math.pi, 4000, 1, ("r", "theta"))
    field = couette_stress(grid, PHI30)
    sigma = field.stress_over_pressure() * field.pressure[..., None, None]
    r = grid.x
    srr, stt, srt = sigma[:, 0, 0, 0], sigma[:, 0, 1, 1], sigma[:, 0, 0, 1]
    residual = np.gradient(srr, r) + (srr - stt) / r
    assert np.max(np.abs(residual[50:-2])) < 1e-5 * np.max(np.abs(srr))
    torque = r * r * srt
    assert np.ptp(torque) < 1e-12 * torque[0]


def test_wall_values_and_far_field():
    grid = Grid(1.0, 5.0, 0.0, 2 * math.pi, 400, 1, ("r", "theta"))
    field = couette_stress(grid, PHI30)
    psi_w = couette_wall_angle(PHI30)
    assert couette_psi(1.0, 1.0, PHI30) == pytest.approx(psi_w, rel=1e-12)
    # at the rough wall a slip line (β̂, at ψ + ε) is tangent to it: angle π/2 from r̂
    assert psi_w + slip_angle(PHI30) == pytest.approx(math.pi / 2)
    # the minor principal stress: 3π/4 + φ/2 at the wall, decreasing toward π/2 outward
    assert couette_psi(1.0, 1.0, PHI30) + math.pi / 2 == pytest.approx(3 * math.pi / 4 + PHI30 / 2)
    minor = field.minor_stress_angle()[:, 0]
    assert np.all(np.diff(minor) < 0) and np.all(minor > math.pi / 2)
    # far out r² sin 2ψ (tan ψ)^s = const gives ψ ∝ r^(-2/(1+s)): the angle creeps to π/2
    s = math.sin(PHI30)
    ratio = (minor[-1] - math.pi / 2) / (minor[len(minor) // 2] - math.pi / 2)
    assert ratio == pytest.approx((grid.x[-1] / grid.x[len(minor) // 2]) ** (-2 / (1 + s)), rel=0.02)


def test_slip_lines_sum_to_stress_over_pressure():
    grid = Grid(1.0, 3.0, 0.0, 2 * math.pi, 50, 1, ("r", "theta"))
    for phi in (math.radians(20), PHI30):
        field = couette_stress(grid, phi)
        a, b = field.slip_lines()
        outer = a[..., :, None] * a[..., None, :] + b[..., :, None] * b[..., None, :]
        assert np.allclose(outer, field.stress_over_pressure(), atol=1e-14)


def test_sense_of_rotation_mirrors_psi():
    r = np.linspace(1, 3, 7)
    assert np.allclose(couette_psi(r, 1.0, PHI30, rotation=-1), -couette_psi(r, 1.0, PHI30))
    with pytest.raises(ValueError):
        couette_psi(0.5, 1.0, PHI30)


def test_seed_rule_drift_in_the_couette_cell():
    """d̂ ∝ −[(1 + s cos 2ψ) r̂ + s sin 2ψ θ̂]: |d_θ/d_r| = tan φ at the wall, → −r̂ far out."""
    s = math.sin(PHI30)
    dr, dt = kernels.mcp_drift_direction(couette_psi(1.0, 1.0, PHI30), s, -1.0, 0.0)
    assert abs(dt / dr) == pytest.approx(math.tan(PHI30), rel=1e-12) and dr < 0
    dr, dt = kernels.mcp_drift_direction(couette_psi(50.0, 1.0, PHI30), s, -1.0, 0.0)
    assert dr == pytest.approx(-1.0, abs=1e-4) and abs(dt) < 1e-2
    dr2, dt2 = kernels.mcp_drift_direction(couette_psi(1.0, 1.0, PHI30, -1), s, -1.0, 0.0)
    assert dt2 == pytest.approx(-kernels.mcp_drift_direction(couette_psi(1.0, 1.0, PHI30), s,
                                                             -1.0, 0.0)[1])


CASES = [(0.7, PHI30, (-1.0, 0.0), 0.0), (1.2, math.radians(20), (-0.3, 0.8), 0.0),
         (0.3, math.radians(35), (0.5, -0.5), 0.2), (2.5, PHI30, (0.0, 1.0), 0.1)]


@pytest.mark.parametrize("psi, phi, bias, backward", CASES)
def test_slipline_mean_is_along_stress_times_bias(psi, phi, bias, backward):
    """Exact: m = L (1 − 2f) (σ/P) b / (|b·α̂| + |b·β̂|), hence the same direction as the seed
    rule's drift (σ/P) b."""
    eps, s, step = slip_angle(phi), math.sin(phi), 2.0
    m1, m2, *_ = kernels.slipline_rule_moments(psi, eps, *bias, step, backward, 1)
    a = np.array([math.cos(psi - eps), math.sin(psi - eps)])
    b = np.array([math.cos(psi + eps), math.sin(psi + eps)])
    sp = np.eye(2) + s * np.array([[math.cos(2 * psi), math.sin(2 * psi)],
                                   [math.sin(2 * psi), -math.cos(2 * psi)]])
    bv = np.array(bias)
    expected = step * (1 - 2 * backward) * sp @ bv / (abs(bv @ a) + abs(bv @ b))
    assert np.allclose([m1, m2], expected, rtol=1e-12, atol=1e-14)
    d = kernels.mcp_drift_direction(psi, s, *bias)
    assert np.allclose(np.array([m1, m2]) / np.hypot(m1, m2), d, atol=1e-12)


@pytest.mark.parametrize("psi, phi, bias, backward", CASES)
def test_slipline_steps_match_their_moments(psi, phi, bias, backward, rng):
    """Empirical mean and covariance of drawn steps against slipline_rule_moments, 4 s.e."""
    eps, step, n = slip_angle(phi), 2.0, 100_000
    u = rng.random((n, 2))
    steps = np.array([kernels.slipline_rule_step(psi, eps, *bias, step, backward, a, b)
                      for a, b in u])
    assert np.allclose(np.hypot(steps[:, 0], steps[:, 1]), step)        # length exactly L
    m1, m2, c11, c12, c22 = kernels.slipline_rule_moments(psi, eps, *bias, step, backward, 1)
    mean = steps.mean(axis=0)
    se = steps.std(axis=0, ddof=1) / math.sqrt(n)
    assert abs(mean[0] - m1) < 4 * se[0] + 1e-12 and abs(mean[1] - m2) < 4 * se[1] + 1e-12
    cov = np.cov(steps.T)
    # standard error of a sample covariance from the fourth moments of the draws
    centred = steps - mean
    for (i, j), c in (((0, 0), c11), ((0, 1), c12), ((1, 1), c22)):
        prod = centred[:, i] * centred[:, j]
        assert abs(cov[i, j] - c) < 4 * prod.std(ddof=1) / math.sqrt(n) + 1e-12


def test_slipline_choice_is_a_distribution():
    for psi in np.linspace(-3, 3, 13):
        for bias in ((-1.0, 0.0), (0.3, 0.4), (0.0, -2.0)):
            a1, a2, c1, c2, p = kernels.slipline_choice(psi, slip_angle(PHI30), *bias)
            assert 0.0 <= p <= 1.0
            assert a1 * bias[0] + a2 * bias[1] >= -1e-15 and c1 * bias[0] + c2 * bias[1] >= -1e-15


def test_bias_points_down_the_pressure_gradient():
    """b ∝ ∇P − ρ_g g: in the Couette cell (no gravity in the plane) b = −r̂ everywhere, the
    bias the annulus kernel uses; a body force tilts it."""
    from mcspot.physics.stress import bias_direction
    grid = Grid(1.0, 3.0, 0.0, 2 * math.pi, 200, 4, ("r", "theta"))
    field = couette_stress(grid, PHI30)
    b = bias_direction(field)
    assert np.allclose(b[..., 0], -1.0) and np.allclose(b[..., 1], 0.0, atol=1e-12)
    # a uniform field on an (x, z) grid with gravity along −z: spots are pushed up
    flat = Grid(0.0, 1.0, 0.0, 1.0, 5, 5)
    still = type(field)(flat, PHI30, np.ones(flat.shape), np.zeros(flat.shape))
    up = bias_direction(still, body_force=(0.0, -1.0))
    assert np.allclose(up[..., 1], 1.0) and np.allclose(up[..., 0], 0.0)
