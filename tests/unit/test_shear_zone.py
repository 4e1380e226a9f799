"""Split-bottom analysis tools: torque minimisation (against two independent checks) and the
erf fit of ω(r)."""
import numpy as np
import pytest

from mcspot.physics.shear_zone import erf_profile, fit_erf_profile
from mcspot.physics.torque_minimization import (band, band_center, band_center_discrete,
                                        max_open_height, torque)


@pytest.mark.parametrize("h", [0.05, 0.1, 0.2])
def test_small_height_expansion(h):
    """Linearised Euler-Lagrange equation: (R_s − R_c)/R_s = h²/2 + O(h⁴)."""
    shift = 1.0 - band_center(1.0, h)
    assert abs(shift / (h * h / 2) - 1) < h * h


@pytest.mark.parametrize("h", [0.3, 0.6])
def test_shooting_agrees_with_direct_minimisation(h):
    """A polygonal band minimised directly converges to the shooting solution as 1/n²."""
    exact = band_center(1.0, h)
    e100 = band_center_discrete(1.0, h, 100) - exact
    e200 = band_center_discrete(1.0, h, 200) - exact
    assert abs(e200) < 1e-4
    assert 3.0 < e100 / e200 < 5.0


def test_band_is_a_torque_minimum():
    """Perturbing the shooting solution (keeping r(0)) raises the torque."""
    b = band(1.0, 0.5, points=2001)
    base = torque(b.z, b.r, 0.5)
    # a perturbation that vanishes at the split (z = 0) and moves the free surface end
    bump = np.sin(np.pi * (0.5 - b.z))
    bump = bump - bump[np.argmin(b.z)]
    for eps in (1e-3, -1e-3):
        assert torque(b.z, b.r + eps * bump, 0.5) > base


@pytest.mark.slow
def test_scaling_and_limits():
    assert band_center(2.0, 0.8) == pytest.approx(2 * band_center(1.0, 0.4), rel=1e-9)
    h_max = max_open_height(1.0)
    assert 0.7 < h_max < 0.8                              # "about 0.7 R_s" (physics notes §6)
    assert band_center(1.0, 0.99 * h_max) < band_center(1.0, 0.9 * h_max) < 1.0
    with pytest.raises(ValueError, match="closed dome"):
        band_center(1.0, 1.01 * h_max)
    with pytest.raises(ValueError, match="positive"):
        band_center(1.0, 0.0)


def test_erf_fit_recovers_centre_and_width(rng):
    r = np.linspace(60, 110, 60)
    sem = np.full(r.size, 0.02)
    for sense in (1.0, -1.0):
        omega = erf_profile(r, 82.0, 6.5, sense) + sem * rng.standard_normal(r.size)
        fit = fit_erf_profile(r, omega, sem)
        assert abs(fit.center - 82.0) < 4 * fit.center_sem
        assert abs(fit.width - 6.5) < 4 * fit.width_sem
        assert fit.p_value > 1e-3
    with pytest.raises(ValueError, match="at least 3"):
        fit_erf_profile(r[:2], r[:2], sem[:2])
