"""Mohr-Coulomb plasticity (MCP) stress fields in 2D, and their slip lines.

Compression positive. P is the mean in-plane stress, φ the internal friction angle,
s = sin φ, ψ the angle from the reference axis (x̂, or r̂ on a polar grid) to the major
principal stress. At incipient yield everywhere (physics notes §4):

    σ_11 = P (1 + s cos 2ψ),   σ_22 = P (1 − s cos 2ψ),   σ_12 = P s sin 2ψ,

in the (reference, perpendicular) frame: (x, z) or (r, θ). The slip lines make angles
ψ ∓ ε with the reference axis, ε = π/4 − φ/2, and α̂α̂ᵀ + β̂β̂ᵀ = σ/P.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .grid import Grid


def slip_angle(friction_angle: float) -> float:
    """ε = π/4 − φ/2 (radians in, radians out)."""
    return math.pi / 4 - friction_angle / 2


@dataclass(frozen=True)
class StressField:
    """P and ψ at the bin centres of ``grid``, for friction angle φ (radians)."""
    grid: Grid
    friction_angle: float
    pressure: np.ndarray
    psi: np.ndarray

    @property
    def sin_phi(self) -> float:
        return math.sin(self.friction_angle)

    def stress_over_pressure(self) -> np.ndarray:
        """σ/P, shape grid.shape + (2, 2), in the grid's (reference, perpendicular) frame."""
        s, c2, s2 = self.sin_phi, np.cos(2 * self.psi), np.sin(2 * self.psi)
        out = np.empty(self.psi.shape + (2, 2))
        out[..., 0, 0] = 1 + s * c2
        out[..., 1, 1] = 1 - s * c2
        out[..., 0, 1] = out[..., 1, 0] = s * s2
        return out

    def principal_directions(self) -> tuple[np.ndarray, np.ndarray]:
        """Unit vectors of the major and minor principal stresses (shape grid.shape + (2,))."""
        major = np.stack([np.cos(self.psi), np.sin(self.psi)], axis=-1)
        minor = np.stack([-np.sin(self.psi), np.cos(self.psi)], axis=-1)
        return major, minor

    def slip_lines(self) -> tuple[np.ndarray, np.ndarray]:
        """α̂ (at ψ − ε) and β̂ (at ψ + ε), shape grid.shape + (2,)."""
        eps = slip_angle(self.friction_angle)
        a, b = self.psi - eps, self.psi + eps
        return (np.stack([np.cos(a), np.sin(a)], axis=-1),
                np.stack([np.cos(b), np.sin(b)], axis=-1))

    def minor_stress_angle(self) -> np.ndarray:
        """Angle from the reference axis to the minor principal stress, ψ + π/2 (seed Fig. 6)."""
        return self.psi + math.pi / 2


def bias_direction(field: StressField, body_force=(0.0, 0.0)) -> np.ndarray:
    """Unit bias b = −F at the bin centres, F ∝ ρ_g g − ∇P the force on a fluidised spot
    region (physics notes §4): b ∝ ∇P − ρ_g g. ``body_force`` is ρ_g g in the grid frame,
    in units of P per length (e.g. (0, −ρ_g g) for gravity along −z on an (x, z) grid).
    ∇P by central differences (one-sided at the edges); on a polar grid its components are
    (∂P/∂r, (1/r) ∂P/∂θ). Shape grid.shape + (2,)."""
    grid, p = field.grid, field.pressure
    d1 = np.gradient(p, grid.x, axis=0) if grid.nx > 1 else np.zeros_like(p)
    d2 = np.gradient(p, grid.z, axis=1) if grid.nz > 1 else np.zeros_like(p)
    if grid.polar:
        d2 = d2 / grid.x[:, None]
    b = np.stack([d1 - body_force[0], d2 - body_force[1]], axis=-1)
    norm = np.linalg.norm(b, axis=-1, keepdims=True)
    return np.divide(b, norm, out=np.zeros_like(b), where=norm > 0)


def couette_wall_angle(friction_angle: float) -> float:
    """ψ at a rough inner wall: π/4 + φ/2, a slip line tangent to the wall."""
    return math.pi / 4 + friction_angle / 2


def couette_psi(r, inner_radius: float, friction_angle: float, rotation: int = 1) -> np.ndarray:
    """ψ(r) of the annular Couette cell without gravity in the plane, rough inner wall.

    Torque and radial balance give dψ/d ln r = −sin 2ψ / (sin φ + cos 2ψ), integrated in
    closed form as r² sin 2ψ (tan ψ)^{sin φ} = const, on the branch where ψ falls from the
    wall value π/4 + φ/2 toward 0 outward. ``rotation`` = ±1 is the sense of rotation of
    the inner wall (counter-clockwise +1); the other sense mirrors ψ → −ψ.
    """
    if rotation not in (1, -1):
        raise ValueError("rotation must be +1 or -1")
    s = math.sin(friction_angle)
    psi_w = couette_wall_angle(friction_angle)

    def g(psi):
        return np.sin(2 * psi) * np.tan(psi) ** s

    radii = np.asarray(r, dtype=float)
    if np.any(radii < inner_radius * (1 - 1e-12)):
        raise ValueError(f"r = {radii.min()} lies inside the inner wall ({inner_radius})")
    target = g(psi_w) * (inner_radius / radii) ** 2
    # g rises monotonically on (0, ψ_w): bisection, vectorised, to the last bit
    lo, hi = np.zeros_like(target), np.full_like(target, psi_w)
    for _ in range(64):
        mid = 0.5 * (lo + hi)
        below = g(mid) < target
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    # g is flat at its maximum ψ_w, so near the wall rounding limits ψ to ~1e-8 rad;
    # on the wall itself the value is exact
    psi = rotation * np.where(radii <= inner_radius, psi_w, 0.5 * (lo + hi))
    return psi if np.ndim(r) else float(psi)


def couette_pressure_ratio(r, inner_radius: float, friction_angle: float) -> np.ndarray:
    """P(r)/P(R_i) = (tan ψ(r) / tan ψ_w)^{sin φ}."""
    s = math.sin(friction_angle)
    psi = np.abs(couette_psi(r, inner_radius, friction_angle))
    return (np.tan(psi) / math.tan(couette_wall_angle(friction_angle))) ** s


def couette_stress(grid: Grid, friction_angle: float, rotation: int = 1,
                   inner_radius: float | None = None) -> StressField:
    """The Couette stress field at the bin centres of a polar grid (P normalised to 1 at the
    inner wall, by default the grid's lower edge; no bin centre may lie inside it)."""
    if not grid.polar:
        raise ValueError("couette_stress needs a polar (r, theta) grid")
    r = grid.x
    wall = grid.x_lo if inner_radius is None else inner_radius
    psi = couette_psi(r, wall, friction_angle, rotation)
    pressure = couette_pressure_ratio(r, wall, friction_angle)
    return StressField(grid, friction_angle, np.repeat(pressure[:, None], grid.nz, axis=1),
                       np.repeat(psi[:, None], grid.nz, axis=1))
