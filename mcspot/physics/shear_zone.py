"""Shear-zone analysis of split-bottom flows: ω(r) = 1/2 + s/2 erf((r − R_c)/W) at one height
(Fenistein and van Hecke 2003; physics notes §6), s = ±1 the sense of the profile."""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.optimize import OptimizeWarning, curve_fit
from scipy.special import erf
from scipy.stats import chi2 as chi2_distribution


@dataclass(frozen=True)
class ErfFit:
    center: float
    center_sem: float
    width: float
    width_sem: float
    chi2: float
    dof: int

    @property
    def p_value(self) -> float:
        return float(chi2_distribution.sf(self.chi2, self.dof)) if self.dof > 0 else float("nan")


def erf_profile(r, center, width, sense=1.0):
    return 0.5 + 0.5 * sense * erf((np.asarray(r) - center) / width)


def fit_erf_profile(r, omega, sem) -> ErfFit:
    """Weighted least-squares fit of R_c and W > 0 (standard errors from the covariance of
    the fit with the given absolute errors). The sense s is taken from the ends of the data."""
    r, omega, sem = (np.asarray(a, dtype=float) for a in (r, omega, sem))
    ok = np.isfinite(omega) & np.isfinite(sem) & (sem > 0)
    r, omega, sem = r[ok], omega[ok], sem[ok]
    if r.size < 3:
        raise ValueError(f"fit_erf_profile: {r.size} usable points; at least 3 are needed")
    sense = 1.0 if omega[np.argmax(r)] >= omega[np.argmin(r)] else -1.0
    # start: the half-way crossing and the spread of the transition
    centre0 = float(r[np.argmin(np.abs(omega - 0.5))])
    width0 = max(float(np.ptp(r)) / 10.0, 1e-6)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OptimizeWarning)
        params, cov = curve_fit(lambda x, c, w: erf_profile(x, c, w, sense), r, omega,
                                p0=(centre0, width0), sigma=sem, absolute_sigma=True,
                                maxfev=20_000)
    if not np.all(np.isfinite(cov)):
        raise RuntimeError("fit_erf_profile: the data do not determine R_c and W")
    residual = (omega - erf_profile(r, params[0], params[1], sense)) / sem
    return ErfFit(float(params[0]), float(np.sqrt(cov[0, 0])), abs(float(params[1])),
                  float(np.sqrt(cov[1, 1])), float(residual @ residual), int(r.size - 2))
