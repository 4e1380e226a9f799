"""Shear-band centre of split-bottom cells by torque minimisation (Unger, Török, Kertész and
Wolf, PRL 2004; physics notes §6).

The band is an infinitely thin surface r(z) from the split r(0) = R_s to the free surface
z = H; it minimises the torque E[r] = ∫_0^H (H − z) r² √(1 + r'²) dz. With p = r' the
Euler-Lagrange equation is

    p' = (1 + p²) (2/r + p / (H − z)),

singular at the surface. The regular solution has p ≈ −(H − z)/r there, so it meets the
surface vertically (the free end's natural condition). It is found by shooting down from
the surface: start at r(H) = R_c with that slope, integrate to z = 0, and solve
r(0; R_c) = R_s for R_c. Small H: R_c = R_s − H²/(2 R_s) + ... Beyond a filling height
H_max ≈ 0.7 R_s no R_c reaches R_s: the open band stops existing and a closed dome (the band
meets the axis below the surface) takes over.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, minimize_scalar


@dataclass(frozen=True)
class Band:
    """The open band: centre at the surface and the shape r(z) on ``z``."""
    split_radius: float
    fill_height: float
    center: float
    z: np.ndarray
    r: np.ndarray


def _shoot(center: float, fill_height: float, start: float = 1e-6, points: int = 0):
    """Integrate the Euler-Lagrange equation from the surface (r = center) down to z = 0.
    Returns (z, r, p) at ``points`` heights (or the end only), or None if r hits 0."""
    w0 = start * fill_height
    # series at the surface: r = R_c − w²/(2 R_c), p = −w / R_c  (w = H − z)
    y0 = [center - w0 * w0 / (2 * center), -w0 / center]

    def rhs(z, y):
        r, p = y
        return [p, (1 + p * p) * (2 / r + p / (fill_height - z))]

    def hits_axis(z, y):
        return y[0] - 1e-9 * center
    hits_axis.terminal = True
    t_eval = np.linspace(fill_height - w0, 0.0, points) if points else None
    sol = solve_ivp(rhs, (fill_height - w0, 0.0), y0, rtol=1e-11, atol=1e-13 * center,
                    events=hits_axis, t_eval=t_eval, method="LSODA")
    if sol.status == 1:                         # reached the axis: no open band from here
        return None
    return sol.t, sol.y[0], sol.y[1]


def split_radius_for(center: float, fill_height: float) -> float:
    """r(0) of the regular band whose surface centre is ``center`` (nan if it hits the axis)."""
    out = _shoot(center, fill_height)
    return float("nan") if out is None else float(out[1][-1])


def max_open_height(split_radius: float) -> float:
    """The largest filling height with an open band, H_max. By scaling, r(0)/H depends on
    R_c/H only; an open band of height H reaches the split iff R_s/H is at least the
    smallest r(0)/H over surface centres (below it the band meets the axis: a dome)."""
    def scaled_split(c):
        value = split_radius_for(c, 1.0)
        return math.inf if math.isnan(value) else value
    grid = np.linspace(0.05, 3.0, 120)
    k = int(np.argmin([scaled_split(c) for c in grid]))
    best = minimize_scalar(scaled_split, bounds=(grid[max(k - 1, 0)], grid[min(k + 1, 119)]),
                           method="bounded", options={"xatol": 1e-12})
    return split_radius / best.fun


def band_center(split_radius: float, fill_height: float) -> float:
    """R_c(H): the open band's centre at the surface. Raises ValueError where no open band
    exists (H > H_max ≈ 0.7 R_s: the closed dome)."""
    if split_radius <= 0 or fill_height <= 0:
        raise ValueError(f"split_radius = {split_radius}, fill_height = {fill_height}: "
                         f"both must be positive")
    return band(split_radius, fill_height).center


@functools.lru_cache(maxsize=256)
def band(split_radius: float, fill_height: float, points: int = 201) -> Band:
    """The open band r(z) (z from the surface down to 0) and its surface centre (remembered
    per arguments: the analysis, the comparison and the figures of a run each ask)."""
    h = fill_height / split_radius
    # the regular solution with R_c = R_s lands at r(0) > R_s: shoot between a small centre
    # (r(0) below R_s, or hitting the axis) and R_s, on the branch that ends at the split
    def miss(c):
        value = split_radius_for(c * split_radius, fill_height)
        return (-1.0 if math.isnan(value) else value / split_radius) - 1.0
    hi = 1.0
    if miss(hi) < 0:
        raise ValueError(f"fill_height / split_radius = {h:g}: no open band (closed dome)")
    # scan down from R_s for the first centre that undershoots the split
    grid = np.linspace(1.0, 1e-3, 400)
    # lazily: only the centres down to the first undershoot are shot
    k = next((i for i, c in enumerate(grid) if miss(c) < 0), None)
    if k is None:
        raise ValueError(f"fill_height / split_radius = {h:g}: no open band (closed dome)")
    c = brentq(miss, grid[k], grid[k - 1], xtol=1e-14)
    z, r, _ = _shoot(c * split_radius, fill_height, points=points)
    return Band(split_radius, fill_height, c * split_radius, z, r)


def torque(z: np.ndarray, r: np.ndarray, fill_height: float) -> float:
    """E[r] = ∫ (H − z) r² √(1 + r'²) dz for a band sampled at increasing or decreasing z."""
    order = np.argsort(z)
    z, r = np.asarray(z)[order], np.asarray(r)[order]
    dz, dr = np.diff(z), np.diff(r)
    zm, rm = 0.5 * (z[1:] + z[:-1]), 0.5 * (r[1:] + r[:-1])
    return float(np.sum((fill_height - zm) * rm * rm * np.sqrt(dz * dz + dr * dr)))


def band_center_discrete(split_radius: float, fill_height: float, nodes: int = 200) -> float:
    """Independent check of ``band_center``: minimise the torque of a polygonal band with
    ``nodes`` equal height steps directly (L-BFGS-B, analytic gradient), r(0) = R_s fixed and
    the surface end free. Converges to the shooting solution like 1/nodes²."""
    from scipy.optimize import minimize
    z = np.linspace(0.0, fill_height, nodes + 1)
    zm, dz = 0.5 * (z[1:] + z[:-1]), np.diff(z)
    weight = fill_height - zm

    def energy_and_gradient(free):
        r = np.concatenate([[split_radius], free])
        dr, rm = np.diff(r), 0.5 * (r[1:] + r[:-1])
        s = np.sqrt(dz * dz + dr * dr)
        grad = np.zeros(nodes + 1)
        grad[:-1] += weight * (rm * s - rm * rm * dr / s)
        grad[1:] += weight * (rm * s + rm * rm * dr / s)
        return float(np.sum(weight * rm * rm * s)), grad[1:]

    start = np.full(nodes, split_radius)
    res = minimize(energy_and_gradient, start, jac=True, method="L-BFGS-B",
                   options={"maxiter": 100_000, "ftol": 1e-16, "gtol": 1e-13})
    return float(res.x[-1])
