"""Shear-zone analysis of split-bottom flows: ω(r) = 1/2 + s/2 erf((r − R_c)/W) at one height
(Fenistein and van Hecke 2003; physics notes §6), s = ±1 the sense of the profile; and what
the Fenistein-van Hecke experiments give to compare with (``experimental_center``,
``experimental_widest_width``; docs/physics.md §8 has the quotes and their sources)."""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.optimize import OptimizeWarning, curve_fit
from scipy.special import erf, erfinv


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
        from scipy.stats import chi2   # scipy.stats takes 0.3 s to import: only when asked
        return float(chi2.sf(self.chi2, self.dof)) if self.dof > 0 else float("nan")


# The experiments (Fenistein and van Hecke, Nature 425, 256 (2003): glass beads of
# d = 0.3 ± 0.1 mm, R_s = 85 mm = 283 d): "the widest zones exceeded 50 grain-diameters".
# No width law with a prefactor (W(H) in d, or its dependence on d) was found in the sources
# searched, so none is coded: the zones have "position and width tunable by the experimental
# geometry and particle properties" (D. Fenistein, Isaac Newton Institute abstract), while the
# centre law below is "particle-independent" (PRL 2004).
WIDEST_EXPERIMENTAL_ZONE = 50.0          # grain diameters, a lower bound, height not given


def experimental_center(height_over_split):
    """R_c/R_s at the surface by the experiments' empirical law, 1 − (H/R_s)^{5/2}
    (Fenistein, van de Meent and van Hecke, PRL 92, 094301 (2004): "a simple,
    particle-independent scaling law"), for H/R_s ≥ 0."""
    h = np.asarray(height_over_split, dtype=float)
    if np.any(h < 0):
        raise ValueError(f"experimental_center: H/R_s = {h.min():g} < 0")
    return 1.0 - h ** 2.5


def erf_extent(width, low=0.1):
    """The radial distance over which ω = 1/2 + 1/2 erf((r − R_c)/W) rises from ``low`` to
    1 − ``low``: 2 W erfinv(1 − 2 low), 1.8124 W for 0.1 ... 0.9 (the "extension of the
    shear zone" of Nature 2003, Fig. 1b, is where ω ranges from 0.1 to 0.9)."""
    if not 0 < low < 0.5:
        raise ValueError(f"erf_extent: low = {low!r} is not in (0, 0.5)")
    return 2.0 * np.asarray(width, dtype=float) * erfinv(1.0 - 2.0 * low)


def experimental_widest_width(measure: str = "width") -> float:
    """The widest experimental zones' W in grain diameters, as a lower bound, in the
    convention of ``erf_profile`` and ``fit_erf_profile`` (W in erf((r − R_c)/W); the
    strain rate is then a Gaussian of standard deviation W/√2).

    The one number found is Nature 2003's "the widest zones exceeded 50 grain-diameters",
    which does not say which width it means. Its Fig. 1d plots the profiles against
    λ = (r − R_c)/W beside "an error function", i.e. W is the erf width, this module's W
    (factor 1; read from the caption, not from a printed formula). ``measure="width"``
    takes the 50 d as that W (bound 50 d); ``measure="extent"`` takes it as the 0.1 ... 0.9
    extension of Fig. 1b, so W > 50 d / 1.8124 = 27.6 d. No height is given for it (the
    Fig. 1c profiles span h = 10 ... 50 mm at R_s = 85 mm, H/R_s = 0.12 ... 0.59)."""
    if measure == "width":
        return WIDEST_EXPERIMENTAL_ZONE
    if measure == "extent":
        return float(WIDEST_EXPERIMENTAL_ZONE / erf_extent(1.0))
    raise ValueError(f"experimental_widest_width: measure = {measure!r} is not 'width' or "
                     f"'extent'")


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
