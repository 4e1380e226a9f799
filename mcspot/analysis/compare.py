"""Monte Carlo ensemble against the continuum solution, field by field.

For each field, over the bins where both are defined and that lie away from the boundary
layers the continuum limit does not resolve (by default 5 L above the orifice and 4 L below
the absorbing free surface, see docs/physics.md), the deviation in each bin is turned into a
standard normal score: t = (mean − continuum) / sem has a Student t law with R − 1 degrees
of freedom for R realizations, and z = Φ⁻¹(F_t(t)). Then

- chi2 = Σ z² against χ²(dof = number of bins): sensitive to small deviations everywhere
  (it treats bins as independent; neighbouring bins share spots, so it is approximate);
- max_abs_z with a Bonferroni p-value: valid whatever the correlation between bins.

The continuum limit does not resolve the layers a few steps thick at sources and walls;
away from them the discrete walk shows up only through one constant of the outer solution:
the silo's source offset δ (in steps), the Couette cell's outer amplitude (docs/physics.md
§5). That nuisance parameter is fitted by weighted least squares on the linear response of
each field to it, stored with the continuum, reported with its standard error, and costs one
degree of freedom.

A field disagrees when either p-value falls below significance / (2 × number of fields), so
that the chance of a false "disagree" for the whole file is at most the significance.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Callable

import numpy as np
from scipy import special, stats

from ..geometries import make_geometry
from ..io.results import ResultFile


@dataclass(frozen=True)
class FieldComparison:
    name: str
    chi2: float
    dof: int
    p_value: float
    max_abs_z: float
    max_abs_z_p_value: float
    nuisance: float
    nuisance_sem: float
    agree: bool


@dataclass(frozen=True)
class Comparison:
    fields: list[FieldComparison]
    significance: float
    per_test_threshold: float
    nuisance_name: str
    region: str
    agree: bool
    analysis: dict
    analysis_lines: Callable[[dict], list[str]] = lambda analysis: []

    def to_dict(self) -> dict:
        return {"agree": self.agree, "significance": self.significance,
                "per_test_threshold": self.per_test_threshold, "region": self.region,
                "nuisance_name": self.nuisance_name,
                "analysis": self.analysis,
                "fields": {f.name: {k: v for k, v in asdict(f).items() if k != "name"}
                           for f in self.fields}}


def normal_scores(deviation: np.ndarray, sem: np.ndarray, realizations: int) -> np.ndarray:
    """Standard normal scores of t = deviation / sem (Student t, realizations − 1 dof)."""
    t = deviation / sem
    log_tail = stats.t.logsf(np.abs(t), df=realizations - 1)
    return np.sign(t) * -special.ndtri_exp(log_tail)


def fit_nuisance(deviation, sem, response):
    """Weighted least-squares a for deviation ≈ a · response, with its standard error."""
    w = 1.0 / sem ** 2
    information = float(np.sum(w * response * response))
    if information <= 0.0:
        return 0.0, float("nan")
    return float(np.sum(w * response * deviation)) / information, information ** -0.5


def compare_field(name, mean, sem, realizations, continuum, mask, threshold,
                  response=None) -> FieldComparison:
    ok = mask & np.isfinite(continuum) & np.isfinite(sem) & (sem > 0)
    n = int(ok.sum())
    nan = float("nan")
    if n < 2:
        return FieldComparison(name, nan, 0, nan, nan, nan, nan, nan, False)
    deviation = mean[ok] - continuum[ok]
    nuisance, nuisance_sem, dof = nan, nan, n
    if response is not None and np.any(response[ok] != 0):
        nuisance, nuisance_sem = fit_nuisance(deviation, sem[ok], response[ok])
        deviation = deviation - nuisance * response[ok]
        dof = n - 1
    z = normal_scores(deviation, sem[ok], realizations)
    chi2 = float(np.sum(z * z))
    p = float(stats.chi2.sf(chi2, dof))
    max_z = float(np.max(np.abs(z)))
    # Bonferroni: n × two-sided tail, computed in logs so that it stays accurate when tiny
    p_max = float(min(1.0, np.exp(np.log(2.0 * n) + stats.norm.logsf(max_z))))
    return FieldComparison(name, chi2, dof, p, max_z, p_max, nuisance, nuisance_sem,
                           p >= threshold and p_max >= threshold)


def compare(result: ResultFile, significance: float | None = None) -> Comparison:
    cfg = result.config
    alpha = cfg.compare.significance if significance is None else significance
    geometry = make_geometry(cfg)
    realizations = result.realizations
    visited = result.visits >= cfg.compare.min_visits
    names = [n for n in result.fields if n in result.continuum]
    threshold = alpha / (2 * len(names))
    fields = [compare_field(n, result.fields[n].mean, result.fields[n].sem, realizations,
                            result.continuum[n],
                            geometry.comparison_mask(cfg.compare, n) & visited, threshold,
                            result.nuisance_response.get(n)) for n in names]
    region = f"{geometry.comparison_region(cfg.compare)}, at least {cfg.compare.min_visits} visits"
    return Comparison(fields, alpha, threshold, result.nuisance_name, region,
                      realizations >= 2 and all(f.agree for f in fields),
                      geometry.analysis(result.fields, result.continuum),
                      geometry.analysis_lines)


def format_comparison(c: Comparison) -> str:
    width = max([14] + [len(f.name) for f in c.fields])
    lines = [f"{'field':<{width}} {'chi2':>9} {'dof':>5} {'p_value':>9} {'max|z|':>7} "
             f"{'p(max|z|)':>9} {c.nuisance_name:>22}  verdict"]
    for f in c.fields:
        fitted = "" if np.isnan(f.nuisance) else f"{f.nuisance:+.4f} ± {f.nuisance_sem:.4f}"
        lines.append(f"{f.name:<{width}} {f.chi2:>9.1f} {f.dof:>5d} {f.p_value:>9.3g} "
                     f"{f.max_abs_z:>7.2f} {f.max_abs_z_p_value:>9.3g} {fitted:>22}  "
                     f"{'agrees' if f.agree else 'DISAGREES'}")
    lines.append(f"compared: {c.region}")
    if c.analysis:
        lines += c.analysis_lines(c.analysis)
    lines.append(f"verdict: Monte Carlo and continuum {'AGREE' if c.agree else 'DISAGREE'} "
                 f"at significance {c.significance:g} (each test at {c.per_test_threshold:.3g})")
    return "\n".join(lines)
