"""The nonlocal granular fluidity (NGF) continuum (Kamrin and Koval 2012; Henann and Kamrin
2013; docs/physics.md §8). Units: lengths in grain diameters d, time in √(d/g), pressure in
ρ_s g d, fluidity in √(g/d).

    g_loc(μ, p) = √p (μ − μ_s)/(b μ)  for μ > μ_s, else 0
    ξ(μ)        = A / √|μ − μ_s|       (capped at ``xi_max``)
    ξ² ∇²g      = g − g_loc,            ∂g/∂n = 0 at walls and free surfaces
    γ̇ = μ g (co-axial),  η = p / g

One function per piece of physics (``local_fluidity``, ``cooperativity_length``, ...), and
the solvers built from them: planar simple shear, creep below yield (1D, any μ(x), p(x)),
the annular Couette cell without gravity, and the cylindrical split-bottom cell in (r, z).
"""
from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.optimize import brentq

from .shear_zone import ErfFit, fit_erf_profile


@dataclass(frozen=True)
class Material:
    """NGF parameters. Defaults: glass beads (Henann and Kamrin 2013; the same numbers in
    HenannResearchGroup/NonlocalGranularRheology, ShearGrav_3D.inp: mus = 0.3819,
    b = 0.9377, A = 0.48, volfrac = 0.62)."""
    mu_s: float = 0.3819
    b: float = 0.9377
    A: float = 0.48
    solid_fraction: float = 0.62
    xi_max: float = 1000.0     # d: the cap on ξ near μ_s

    @property
    def min_inverse_xi2(self) -> float:
        """1/ξ_max², the floor of 1/ξ² = |μ − μ_s|/A²."""
        return 1.0 / (self.xi_max * self.xi_max)


GLASS_BEADS = Material()


G_FLOOR = 1e-250   # √(g/d): ln g is the Newton unknown; below this, g is zero for ω


class NotConvergedWarning(RuntimeWarning):
    """A nonlinear NGF solve stopped before its stopping criterion was met."""


# --- the pieces of physics -------------------------------------------------------------

def local_fluidity(mu, p, material: Material = GLASS_BEADS):
    """g_loc = √p (μ − μ_s)/(b μ) for μ > μ_s, else 0: the homogeneous-flow fluidity, the
    inverse of μ = μ_s + b I with I = γ̇/√p and γ̇ = μ g."""
    mu = np.asarray(mu, dtype=float)
    p = np.asarray(p, dtype=float)
    safe = np.where(mu > material.mu_s, mu, 1.0)
    return np.where(mu > material.mu_s,
                    np.sqrt(p) * (safe - material.mu_s) / (material.b * safe), 0.0)


def inverse_xi2(mu, material: Material = GLASS_BEADS):
    """1/ξ² = |μ − μ_s|/A², floored at 1/ξ_max² (the form the solvers use: smooth through
    μ_s, where ξ itself diverges)."""
    mu = np.asarray(mu, dtype=float)
    return np.maximum(np.abs(mu - material.mu_s) / material.A ** 2, material.min_inverse_xi2)


def cooperativity_length(mu, material: Material = GLASS_BEADS):
    """ξ(μ) = A/√|μ − μ_s|, capped at ``material.xi_max``."""
    return 1.0 / np.sqrt(inverse_xi2(mu, material))


def crowding_rate(mu, p, material: Material = GLASS_BEADS):
    """b μ/√p: the dynamic form's death rate per unit of fluidity (per t₀), the b μ g/√p
    of t₀ ∂g/∂t = A²∇²g − (μ_s − μ) g − b μ g²/√p."""
    return material.b * np.asarray(mu, dtype=float) / np.sqrt(np.asarray(p, dtype=float))


def mean_field_linearisation(mu, p, reference, material: Material = GLASS_BEADS,
                             safeguard: bool = False):
    """(c, θḡ) of the mean-field birth-death walk about ḡ = ``reference``: c = b μ/√p
    (``crowding_rate``), its death c θ ḡ and its source c ḡ (θḡ − ḡ) per t₀, so that at
    g = ḡ the reaction is the dynamic form's, (μ − μ_s) ḡ − c ḡ², for any θ. θ = 2 is
    Newton's linearisation, whose steady state is the Newton step (to first order
    insensitive to errors in ḡ). With ``safeguard``, θ = max(2, 2 g_loc/ḡ): where
    ḡ < g_loc (a reference below the local fixed point) θ grows so that the net rate
    μ − μ_s − c θ ḡ stays at or below −(μ − μ_s), and the linear walk is never
    supercritical (with θ = 2 a cell with ḡ < g_loc/2 multiplies without bound). The
    self-consistent iteration, whose references are noisy, uses it; the frozen-stress
    walk, whose reference is the continuum's fixed point, does not (there θ > 2 passes the
    continuum's discretisation error on at first order: measured, fluidity χ² 587 on 455
    bins against 477 on 450 with Newton's). The walk (``birth_death.birth_death_rates``)
    and its continuum (``frozen_newton_step``, ``SelfConsistentUpdate``) both take it from
    here."""
    ref = np.asarray(reference, dtype=float)
    linear = np.maximum(2.0 * ref, 2.0 * local_fluidity(mu, p, material)) if safeguard \
        else 2.0 * ref
    return crowding_rate(mu, p, material), linear


def inertial_number(shear_rate, p):
    """I = γ̇ d/√(p/ρ_s) = γ̇/√p in these units."""
    return np.asarray(shear_rate, dtype=float) / np.sqrt(np.asarray(p, dtype=float))


def viscosity(p, g):
    """η = p/g (co-axial flow rule: τ = μ p and γ̇ = μ g)."""
    return np.asarray(p, dtype=float) / np.asarray(g, dtype=float)


def hydrostatic_pressure(z, height, material: Material = GLASS_BEADS, surface_pressure=None):
    """p = φ (H − z) + p₀ (weight of the grains above, ρ_s g d units). p₀ defaults to the
    weight of half a grain layer, φ/2: the continuum resolves nothing above the centre of
    the top layer of grains, and p₀ > 0 keeps g_loc and η finite at the free surface
    (docs/physics.md §8 measures what halving p₀ does to R_c and W)."""
    p0 = 0.5 * material.solid_fraction if surface_pressure is None else surface_pressure
    return material.solid_fraction * (height - np.asarray(z, dtype=float)) + p0


# --- 1D: the fluidity equation for a given stress field ---------------------------------

def _faces_to_centres(faces):
    faces = np.asarray(faces, dtype=float)
    return 0.5 * (faces[1:] + faces[:-1])


def solve_fluidity_1d(faces, mu, p, *, geometry="planar", wall_fluidity=(None, None),
                      material: Material = GLASS_BEADS):
    """The fluidity equation ξ²(μ) ∇²g = g − g_loc(μ, p) on the cells between ``faces``
    (x for ``planar``, r for ``annular``: ∇² = r⁻¹ d/dr r d/dr), for μ and p given at the
    cell centres. The stress is known, so the equation is linear in g; it is solved as
    ∇²g − ξ⁻²(g − g_loc) = 0 by cell-centred finite volumes (second order). Each end is
    ∂g/∂n = 0 unless ``wall_fluidity`` gives g there (a Dirichlet value). Returns g at the
    centres."""
    faces = np.asarray(faces, dtype=float)
    n = faces.size - 1
    mu = np.broadcast_to(np.asarray(mu, dtype=float), (n,))
    p = np.broadcast_to(np.asarray(p, dtype=float), (n,))
    x = _faces_to_centres(faces)
    width = np.diff(faces)
    if geometry == "planar":
        weight_f = np.ones(n + 1)
        volume = width
    elif geometry == "annular":
        weight_f = faces.copy()
        volume = 0.5 * (faces[1:] ** 2 - faces[:-1] ** 2)
    else:
        raise ValueError(f"geometry={geometry!r}: 'planar' or 'annular'")
    k = inverse_xi2(mu, material)
    rhs = -k * local_fluidity(mu, p, material) * volume
    main = -k * volume
    lower = np.zeros(n)   # coefficient of g[i-1] in row i
    upper = np.zeros(n)   # coefficient of g[i+1] in row i
    t = weight_f[1:-1] / np.diff(x)           # interior faces
    main[:-1] -= t
    main[1:] -= t
    upper[:-1] = t
    lower[1:] = t
    for end, cell, dist in ((0, 0, x[0] - faces[0]), (1, n - 1, faces[-1] - x[-1])):
        value = wall_fluidity[end]
        if value is not None:
            tb = weight_f[0 if end == 0 else -1] / dist
            main[cell] -= tb
            rhs[cell] -= tb * value
    a = sp.diags([lower[1:], main, upper[:-1]], [-1, 0, 1], format="csc")
    return spla.spsolve(a, rhs)


@dataclass(frozen=True)
class PlanarShear:
    """Simple shear of a layer 0 < x < ``gap`` between rough walls, the wall at x = gap
    moving at ``speed``: τ and p uniform, so μ uniform, and g = g_loc(μ, p) solves the
    fluidity equation with ∂g/∂n = 0 exactly."""
    x: np.ndarray
    mu: float
    fluidity: np.ndarray
    shear_rate: np.ndarray
    velocity: np.ndarray     # at the faces


def planar_shear(gap, speed, pressure, cells=64, material: Material = GLASS_BEADS) -> PlanarShear:
    """Homogeneous planar shear at wall speed ``speed``: the 1D nonlinear problem for the
    uniform μ (∫ μ g dx = speed), solved by bracketing; g from ``solve_fluidity_1d``."""
    faces = np.linspace(0.0, gap, cells + 1)

    def wall_speed(mu):
        g = solve_fluidity_1d(faces, mu, pressure, material=material)
        return float(np.sum(mu * g * np.diff(faces)))

    mu_hi = material.mu_s + 1.0
    while wall_speed(mu_hi) < speed:
        mu_hi *= 2.0
    mu = brentq(lambda m: wall_speed(m) - speed, material.mu_s * (1 + 1e-12), mu_hi,
                xtol=1e-15, rtol=1e-14)
    g = solve_fluidity_1d(faces, mu, pressure, material=material)
    rate = mu * g
    velocity = np.concatenate([[0.0], np.cumsum(rate * np.diff(faces))])
    return PlanarShear(_faces_to_centres(faces), float(mu), g, rate, velocity)


def creep_half_space(depth, mu, pressure, wall_fluidity, cells=200,
                     material: Material = GLASS_BEADS):
    """Below yield (μ < μ_s uniform, so g_loc = 0) next to a wall of fluidity g_w at x = 0,
    ∂g/∂n = 0 at x = ``depth``: returns (x, g). Closed form g_w cosh((D − x)/ξ)/cosh(D/ξ),
    → g_w e^{−x/ξ} as D/ξ → ∞."""
    faces = np.linspace(0.0, depth, cells + 1)
    g = solve_fluidity_1d(faces, mu, pressure, wall_fluidity=(wall_fluidity, None),
                          material=material)
    return _faces_to_centres(faces), g


def creep_half_space_exact(x, depth, mu, wall_fluidity, material: Material = GLASS_BEADS):
    xi = float(cooperativity_length(mu, material))
    return wall_fluidity * np.cosh((depth - np.asarray(x)) / xi) / math.cosh(depth / xi)


# --- the annular Couette cell without gravity --------------------------------------------

@dataclass(frozen=True)
class CouetteSolution:
    """The annular Couette cell R_i < r < R_o without gravity, inner wall turning at
    angular velocity ``inner_speed`` (ω), outer wall at rest, both rough (no slip)."""
    r: np.ndarray                 # cell centres
    faces: np.ndarray
    pressure: float
    wall_friction: float          # μ_w = μ(R_i)
    mu: np.ndarray
    fluidity: np.ndarray
    shear_rate: np.ndarray        # γ̇ = μ g = −r dω/dr
    omega_faces: np.ndarray       # ω at the faces (ω(R_o) = 0)

    @property
    def omega(self):
        return _faces_to_centres(self.omega_faces)   # at the centres (second order)


def couette_friction(r, inner_radius, wall_friction):
    """Torque balance r² σ_rθ = const with p uniform: μ(r) = μ_w (R_i/r)²."""
    return wall_friction * (inner_radius / np.asarray(r, dtype=float)) ** 2


def _couette_at(faces, inner_radius, pressure, wall_friction, material, form="steady"):
    r = _faces_to_centres(faces)
    mu = couette_friction(r, inner_radius, wall_friction)
    if form == "steady":
        g = solve_fluidity_1d(faces, mu, pressure, geometry="annular", material=material)
    else:       # the dynamic form's steady state: nonlinear in g, Newton from g_loc
        p = np.full((r.size, 1), float(pressure))
        start = local_fluidity(mu, pressure, material) + 1e-6 * math.sqrt(pressure)
        g = solve_fluidity_frozen(faces, [0.0, 1.0], mu[:, None], p, material=material,
                                  form=form, initial=start[:, None])[0][:, 0]
    rate = mu * g
    # dω/dr = −γ̇/r, ω(R_o) = 0: the midpoint rule cell by cell from the outer wall
    drop = rate / r * np.diff(faces)
    omega = np.concatenate([np.cumsum(drop[::-1])[::-1], [0.0]])
    return r, mu, g, rate, omega


def annular_couette(inner_radius, outer_radius, pressure, inner_speed, cells=400,
                    material: Material = GLASS_BEADS, form="steady") -> CouetteSolution:
    """The Couette cell without gravity: p uniform (radial balance with σ_rr = σ_θθ = −p
    under the co-axial rule), μ = μ_w (R_i/r)², and the 1D nonlinear problem for μ_w: the
    fluidity equation (linear in g for a given μ_w) and ω(R_i) = ``inner_speed``, which
    increases with μ_w; solved by bracketing μ_w. ``form`` "dynamic": the steady state of
    the dynamic form (the birth-death spots' mean field) instead of ξ²∇²g = g − g_loc."""
    faces = np.linspace(inner_radius, outer_radius, cells + 1)

    def speed(mu_w):
        return _couette_at(faces, inner_radius, pressure, mu_w, material, form)[4][0]

    lo, hi = 1e-6, material.mu_s * 1.05
    while speed(hi) < inner_speed:
        lo, hi = hi, hi * 1.5
        if hi > 1e3:
            raise ValueError(f"annular_couette: inner speed {inner_speed} not reached")
    if form == "steady":
        mu_w = brentq(lambda m: math.log(speed(m)) - math.log(inner_speed), lo, hi,
                      xtol=1e-15, rtol=1e-13)
    else:   # below its onset the dynamic form has only g = 0 (speed 0): no logarithm
        mu_w = brentq(lambda m: speed(m) / inner_speed - 1.0, lo, hi, xtol=1e-15,
                      rtol=1e-13)
    r, mu, g, rate, omega = _couette_at(faces, inner_radius, pressure, mu_w, material, form)
    return CouetteSolution(r, faces, float(pressure), float(mu_w), mu, g, rate, omega)


def couette_creep_rate(r, inner_radius, wall_friction, material: Material = GLASS_BEADS):
    """The WKB decay rate of g below yield in the Couette cell, −d ln g/dr ≈ 1/ξ(r) −
    ξ'(r)/(2ξ) + 1/(2r) (from ξ²(g'' + g'/r) = g with g ≈ C (ξ/r)^{1/2} e^{−∫dr/ξ}),
    valid where ξ' ≪ 1 and several ξ from the outer wall."""
    r = np.asarray(r, dtype=float)
    mu = couette_friction(r, inner_radius, wall_friction)
    xi = cooperativity_length(mu, material)
    dmu = -2.0 * mu / r
    # ξ = A (μ_s − μ)^{-1/2} below yield: ξ' = (A/2)(μ_s − μ)^{-3/2} μ'
    gap = np.where(mu < material.mu_s, material.mu_s - mu, np.nan)
    dxi = 0.5 * material.A * gap ** -1.5 * dmu
    return 1.0 / xi - dxi / (2 * xi) + 1.0 / (2 * r)   # NaN at and above yield


# --- the cylindrical split-bottom cell in (r, z) -----------------------------------------

@dataclass(frozen=True)
class SplitBottomCell:
    """The Fenistein-van Hecke cell in grain diameters (runs/split_bottom.toml): a disc
    cell (no inner cylinder unless ``inner_radius`` > 0; it then turns with the disc), the
    bottom disc r < R_s turning, R_s < r < R_o and the wall r = R_o at rest, filled to H."""
    split_radius: float = 283.0
    outer_radius: float = 350.0
    height: float = 0.3 * 283.0
    inner_radius: float = 0.0
    drive: float = 5e-5            # Ω in √(g/d): the disc's angular velocity (§8: I ≲ 1e-3)
    surface_pressure: float | None = None   # p₀ (default φ/2, hydrostatic_pressure)


@dataclass
class SplitBottomSolution:
    cell: SplitBottomCell
    r_faces: np.ndarray
    z_faces: np.ndarray
    omega: np.ndarray       # ω/Ω at the cell centres, shape (nr, nz)
    fluidity: np.ndarray    # g (√(g/d))
    pressure: np.ndarray
    mu: np.ndarray
    shear_rate: np.ndarray  # γ̇ = r|∇ω| Ω
    iterations: int
    residual: float
    converged: bool
    seconds: float
    history: list = field(default_factory=list)

    @property
    def r(self):
        return _faces_to_centres(self.r_faces)

    @property
    def z(self):
        return _faces_to_centres(self.z_faces)

    @property
    def inertial_number(self):
        return inertial_number(self.shear_rate, self.pressure)


def _graded_faces(a, b, h_max, h_fine, growth, fine_end):
    """Faces from a to b: cells of h_fine at ``fine_end`` ("a" or "b"), growing by the
    factor 1 + growth per cell up to h_max, then uniform; scaled to fit b − a exactly."""
    length = b - a
    sizes, h = [], min(h_fine, h_max)
    while sum(sizes) < length:
        sizes.append(h)
        h = min(h * (1 + growth), h_max)
    sizes = np.asarray(sizes)
    if sizes.size > 1 and sizes.sum() - length > 0.5 * sizes[-1]:
        sizes = sizes[:-1]
    sizes *= length / sizes.sum()
    if fine_end == "b":
        sizes = sizes[::-1]
    return a + np.concatenate([[0.0], np.cumsum(sizes)])


def _segment_faces(points, spacing):
    """Faces at every point of ``points`` (increasing) with cells close to ``spacing``."""
    out = [points[0]]
    for a, b in zip(points[:-1], points[1:]):
        n = max(1, int(round((b - a) / spacing)))
        out.extend(np.linspace(a, b, n + 1)[1:])
    return np.asarray(out)


class _SplitBottomProblem:
    """Finite volumes on the (r, z) cells; unknowns ω/Ω and g at the cell centres.

    Momentum: ∂_r(r³ η ∂_r ω) + ∂_z(r³ η ∂_z ω) = 0 integrated over dr dz, face
    coefficients r³ times the harmonic mean of η = p/g of the two cells (the exact mean
    of r³ over the cell on z faces); Dirichlet ω on the bottom and the walls, no flux
    through the free surface and the axis (r³ = 0 there).
    Fluidity: (1/r)∂_r(r ∂_r g) + ∂_z² g − ξ⁻²(g − g_loc) = 0 integrated over r dr dz,
    ∂g/∂n = 0 on every boundary. μ = r|∇ω|Ω/(g + g_min) with ∇ω at a centre interpolated
    linearly from its two face gradients (wall values on Dirichlet faces, 0 on no-flux
    faces)."""

    def __init__(self, cell: SplitBottomCell, spacing: float, material: Material,
                 form: str = "steady", viscosity_cap: float = 1e-4,
                 split_spacing: float | None = None, growth: float = 0.1, faces=None):
        if form not in ("steady", "dynamic"):
            raise ValueError(f"form={form!r}: 'steady' or 'dynamic'")
        self.cell, self.material, self.form = cell, material, form
        self.g_min = viscosity_cap * cell.drive
        pts = [cell.inner_radius, cell.split_radius, cell.outer_radius]
        if cell.inner_radius >= cell.split_radius:
            raise ValueError("inner_radius must be below split_radius")
        fine = spacing if split_spacing is None else split_spacing
        if faces is not None:       # given (r, z) faces: e.g. a Monte Carlo rate grid
            self.rf, self.zf = (np.asarray(f, dtype=float) for f in faces)
        elif fine >= spacing:
            self.rf = _segment_faces(np.asarray(pts, dtype=float), spacing)
            self.zf = _segment_faces(np.asarray([0.0, cell.height]), spacing)
        else:   # refined towards the split's singular point (R_s, 0)
            inner = _graded_faces(pts[0], pts[1], spacing, fine, growth, "b")
            outer = _graded_faces(pts[1], pts[2], spacing, fine, growth, "a")
            self.rf = np.concatenate([inner, outer[1:]])
            self.zf = _graded_faces(0.0, cell.height, spacing, fine, growth, "a")
        rf, zf = self.rf, self.zf
        nr, nz = rf.size - 1, zf.size - 1
        self.nr, self.nz, self.n = nr, nz, nr * nz
        r = _faces_to_centres(rf)
        z = _faces_to_centres(zf)
        dr, dz = np.diff(rf), np.diff(zf)
        self.rc = np.repeat(r, nz)                # index i*nz + j
        idx = np.arange(self.n).reshape(nr, nz)
        self.idx = idx
        self.p = np.tile(hydrostatic_pressure(z, cell.height, material, cell.surface_pressure), nr)
        # momentum faces: r faces (interior), z faces (interior)
        r3_mean = (rf[1:] ** 4 - rf[:-1] ** 4) / (4 * dr)          # mean of r³ over a cell
        P, Q, G = [], [], []
        P.append(idx[:-1, :].ravel()); Q.append(idx[1:, :].ravel())
        G.append(np.outer(rf[1:-1] ** 3 / np.diff(r), dz).ravel())
        P.append(idx[:, :-1].ravel()); Q.append(idx[:, 1:].ravel())
        G.append(np.outer(r3_mean * dr, 1.0 / np.diff(z)).ravel())
        self.mP, self.mQ, self.mG = (np.concatenate(a) for a in (P, Q, G))
        # Dirichlet faces for ω: bottom (z = 0), outer wall, inner wall (if any)
        bP, bG, bW = [], [], []
        bottom = self.bottom_omega
        bP.append(idx[:, 0]); bG.append(r3_mean * dr / (z[0] - zf[0])); bW.append(bottom)
        bP.append(idx[-1, :]); bG.append(rf[-1] ** 3 * dz / (rf[-1] - r[-1]))
        bW.append(np.zeros(nz))
        if cell.inner_radius > 0:
            bP.append(idx[0, :]); bG.append(rf[0] ** 3 * dz / (r[0] - rf[0]))
            bW.append(np.ones(nz))
        self.bP, self.bG, self.bW = (np.concatenate(a) for a in (bP, bG, bW))
        # fluidity Laplacian (constant), integrated over r dr dz
        vol = np.outer(0.5 * (rf[1:] ** 2 - rf[:-1] ** 2), dz)
        self.volume = vol.ravel()
        rows, cols, vals = [], [], []
        for a, b, t in ((idx[:-1, :].ravel(), idx[1:, :].ravel(),
                         np.outer(rf[1:-1] / np.diff(r), dz).ravel()),
                        (idx[:, :-1].ravel(), idx[:, 1:].ravel(),
                         np.outer(0.5 * (rf[1:] ** 2 - rf[:-1] ** 2), 1.0 / np.diff(z)).ravel())):
            rows += [a, a, b, b]; cols += [a, b, a, b]; vals += [-t, t, t, -t]
        n = self.n
        self.lap_g = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows),
                                    np.concatenate(cols))), shape=(n, n))
        # centre gradients of ω: a = Ar ω + ar0 (∂_r), b = Az ω + az0 (∂_z)
        self.Ar, self.ar0 = self._centre_gradient(axis=0)
        self.Az, self.az0 = self._centre_gradient(axis=1)

    @property
    def bottom_omega(self):
        """ω on each cell's bottom face: the share of the face's area on the turning disc
        (1 or 0, except for a cell that R_s cuts when it is not a face)."""
        lo2, hi2 = self.rf[:-1] ** 2, self.rf[1:] ** 2
        return np.clip((self.cell.split_radius ** 2 - lo2) / (hi2 - lo2), 0.0, 1.0)

    def _centre_gradient(self, axis):
        """∂ω at the centres, interpolated linearly from the two face gradients, as a sparse
        matrix plus a constant (the wall values)."""
        faces = self.rf if axis == 0 else self.zf
        c = _faces_to_centres(faces)
        m = c.size
        idx = self.idx if axis == 0 else self.idx.T     # idx[k along axis, other]
        rows, cols, vals = [], [], []
        const = np.zeros(self.n)
        cell = self.cell
        r = _faces_to_centres(self.rf)
        # where each face gradient is second-order accurate: midway between the two centres
        # (interior), midway between centre and wall (Dirichlet), at the face (no flux: 0)
        x = np.empty(m + 1)
        x[1:-1] = 0.5 * (c[1:] + c[:-1])
        if axis == 0:
            lo_dirichlet, hi_dirichlet = cell.inner_radius > 0, True
        else:
            lo_dirichlet, hi_dirichlet = True, False
        x[0] = 0.5 * (faces[0] + c[0]) if lo_dirichlet else faces[0]
        x[-1] = 0.5 * (faces[-1] + c[-1]) if hi_dirichlet else faces[-1]
        w_plus = (c - x[:-1]) / (x[1:] - x[:-1])      # weight of the + face gradient
        w_minus = 1.0 - w_plus
        inv = 1.0 / np.diff(c)
        for k in range(m - 1):
            lo, hi = idx[k], idx[k + 1]
            for cell_rows, w in ((lo, w_plus[k] * inv[k]), (hi, w_minus[k + 1] * inv[k])):
                rows += [cell_rows, cell_rows]; cols += [hi, lo]
                vals += [np.full(lo.size, w), np.full(lo.size, -w)]
        if axis == 0:
            ends = [(idx[-1], np.zeros(self.nz), faces[-1] - c[-1], +1, w_plus[-1])]
            if cell.inner_radius > 0:
                ends.append((idx[0], np.ones(self.nz), c[0] - faces[0], -1, w_minus[0]))
        else:
            ends = [(idx[0], self.bottom_omega, c[0] - faces[0], -1, w_minus[0])]
        for cells, wall, dist, sign, weight in ends:
            w = weight / dist * sign   # outward gradient (ω_b − ω_P)/dist on the + side
            rows.append(cells); cols.append(cells); vals.append(np.full(cells.size, -w))
            const[cells] += w * wall
        a = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(self.n, self.n))
        return a, const

    # the state x = [ω (n), g (n)]
    def shear_rate(self, omega):
        a = self.Ar @ omega + self.ar0
        b = self.Az @ omega + self.az0
        mag = np.sqrt(a * a + b * b + 1e-300)
        return self.rc * mag * self.cell.drive, a, b, mag

    def residual(self, omega, g, jacobian=False):
        mat, p, n = self.material, self.p, self.n
        mP, mQ, mG = self.mP, self.mQ, self.mG
        ge = g + self.g_min                # the viscosity cap: η = p/(g + g_min)
        s = ge / p                         # 1/η
        eta_f = 2.0 / (s[mP] + s[mQ])
        flux = mG * eta_f * (omega[mQ] - omega[mP])
        r_om = np.zeros(n)
        np.add.at(r_om, mP, flux)
        np.add.at(r_om, mQ, -flux)
        eta_b = p[self.bP] / ge[self.bP]
        bflux = self.bG * eta_b * (self.bW - omega[self.bP])
        np.add.at(r_om, self.bP, bflux)
        rate, a, b, mag = self.shear_rate(omega)
        mu = rate / ge                     # μ = τ/p with τ = η γ̇, η = p/(g + g_min)
        vol = self.volume
        if self.form == "dynamic":
            # A²∇²g = (μ_s − μ) g + b μ g²/√p
            sq = np.sqrt(p)
            local = (mat.mu_s - mu) * g + mat.b * mu * g * g / sq
            r_g = self.lap_g @ g - vol * local / mat.A ** 2
        else:
            k = inverse_xi2(mu, mat)
            gl = local_fluidity(mu, p, mat)
            r_g = self.lap_g @ g - vol * k * (g - gl)
        if not jacobian:
            return r_om, r_g, mu
        # d(momentum)/dω
        T = mG * eta_f
        Tb = self.bG * eta_b
        diag = np.zeros(n)
        np.add.at(diag, mP, -T)
        np.add.at(diag, mQ, -T)
        np.add.at(diag, self.bP, -Tb)
        J11 = sp.csr_matrix((np.concatenate([T, T, diag]),
                             (np.concatenate([mP, mQ, np.arange(n)]),
                              np.concatenate([mQ, mP, np.arange(n)]))), shape=(n, n))
        # d(momentum)/dg: η_f = 2/(s_P + s_Q), dη_f/dg_P = −η_f²/(2 p_P)
        dfP = -mG * eta_f ** 2 / (2 * p[mP]) * (omega[mQ] - omega[mP])
        dfQ = -mG * eta_f ** 2 / (2 * p[mQ]) * (omega[mQ] - omega[mP])
        dbP = -self.bG * p[self.bP] / ge[self.bP] ** 2 * (self.bW - omega[self.bP])
        J12 = sp.csr_matrix((np.concatenate([dfP, dfQ, -dfP, -dfQ, dbP]),
                             (np.concatenate([mP, mP, mQ, mQ, self.bP]),
                              np.concatenate([mP, mQ, mP, mQ, self.bP]))), shape=(n, n))
        # the local term L(g, μ), μ = γ̇/(g + g_min): explicit ∂L/∂g and ∂L/∂μ
        if self.form == "dynamic":
            dL_dg = vol * (mat.mu_s - mu + 2 * mat.b * mu * g / sq) / mat.A ** 2
            dL_dmu = vol * (-g + mat.b * g * g / sq) / mat.A ** 2
        else:
            dL_dg, dL_dmu = self._local_derivatives(mu, g, k, gl)
        dL_drate = dL_dmu / ge
        dL_dg = dL_dg - dL_dmu * mu / ge
        scale = self.rc * self.cell.drive / mag
        drate = sp.diags(scale * a) @ self.Ar + sp.diags(scale * b) @ self.Az
        J21 = -(sp.diags(dL_drate) @ drate)
        J22 = self.lap_g - sp.diags(dL_dg)
        J = sp.bmat([[J11, J12], [J21, J22]], format="csc")
        return r_om, r_g, mu, J

    def _local_derivatives(self, mu, g, k, gl):
        """Explicit ∂/∂g and ∂/∂μ of the local term L = vol k(μ)(g − g_loc(μ))."""
        mat, p, vol = self.material, self.p, self.volume
        above = mu > mat.mu_s
        dk = np.where(np.abs(mu - mat.mu_s) / mat.A ** 2 > mat.min_inverse_xi2,
                      np.sign(mu - mat.mu_s) / mat.A ** 2, 0.0)
        safe = np.where(above, mu, 1.0)
        dgl = np.where(above, np.sqrt(p) * mat.mu_s / (mat.b * safe ** 2), 0.0)
        return vol * k, vol * (dk * (g - gl) - k * dgl)

    def momentum_solution(self, g):
        """ω solving the momentum balance (linear in ω) for the fluidity field g."""
        n = self.n
        ge = g + self.g_min
        s = ge / self.p
        T = self.mG * 2.0 / (s[self.mP] + s[self.mQ])
        Tb = self.bG * self.p[self.bP] / ge[self.bP]
        diag = np.zeros(n)
        np.add.at(diag, self.mP, -T)
        np.add.at(diag, self.mQ, -T)
        np.add.at(diag, self.bP, -Tb)
        a = sp.csr_matrix((np.concatenate([T, T, diag]),
                           (np.concatenate([self.mP, self.mQ, np.arange(n)]),
                            np.concatenate([self.mQ, self.mP, np.arange(n)]))), shape=(n, n))
        rhs = np.zeros(n)
        np.add.at(rhs, self.bP, -Tb * self.bW)
        return spla.spsolve(a.tocsc(), rhs)

    def initial_guess(self):
        """ω from the momentum balance with η ∝ p (no localisation), g from the local
        solution of that γ̇: g = √p γ̇/(b γ̇ + μ_s √p), i.e. μ = μ_s + b I."""
        om = self.momentum_solution(np.ones(self.n))
        rate = self.shear_rate(om)[0]
        sq = np.sqrt(self.p)
        g = sq * rate / (self.material.b * rate + self.material.mu_s * sq)
        return om, np.maximum(g, 1e-12 * g.max())


def _newton(prob, om, g, tol, log_tol, max_iterations, max_log_step, history):
    """Newton's method with nonlinear elimination of ω. Each iteration solves the full
    Jacobian system in (ω, ln g) (sparse LU), takes its ln g part (clipped at
    ``max_log_step`` per cell), and then re-solves the momentum balance, linear in ω, for
    the new g: ω always satisfies its equation (and so stays within [0, 1]), and the
    iteration is Newton's method on the fluidity equation with ω(g) eliminated. (Plain
    Newton on both fields wanders: its ω steps leave [0, 1] by orders of magnitude.)
    Where the change of ω stops falling (below 1e-2), the ln g steps are halved, down to
    1/64: at yield the equation has a kink, and full steps can cycle between its branches.
    Returns (ω, g, iterations, converged)."""
    n = prob.n
    settled = 0
    relax = 1.0
    for it in range(1, max_iterations + 1):
        r_om, r_g, _, J = prob.residual(om, g, jacobian=True)
        J = J @ sp.diags(np.concatenate([np.ones(n), g]))
        step = spla.splu(J.tocsc()).solve(-np.concatenate([r_om, r_g]))
        if not np.all(np.isfinite(step)):
            return om, g, it, False
        d_u = relax * np.clip(step[n:], -max_log_step, max_log_step)
        g_new = np.maximum(g * np.exp(d_u), G_FLOOR)
        om_new = prob.momentum_solution(g_new)
        # the change of ln(g + g_min): what η, hence ω, sees (a cell far below g_min is
        # rigid whatever its g, and may take many clipped steps to settle)
        dl = float(np.abs(np.log((g_new + prob.g_min) / (g + prob.g_min))).max())
        du = float(np.abs(om_new - om).max())
        g = g_new
        om = om_new
        # a limit cycle (cells at yield flipping branch): damp the steps; once the change
        # falls fast again, the cycle is broken: undamp them (a step size stuck at its
        # floor crawls, and where it was reached depends on round-off)
        if len(history) >= 2 and du < 1e-2 and du > 0.7 * history[-1][1]:
            relax = max(0.5 * relax, 1.0 / 64)
        elif history and du < 0.5 * history[-1][1]:
            relax = min(2.0 * relax, 1.0)
        history.append((it, du, dl))
        settled = settled + 1 if du < tol and (log_tol is None or dl < log_tol) else 0
        if settled >= 2:
            return om, g, it, True
    return om, g, max_iterations, False


def solve_split_bottom(cell: SplitBottomCell = SplitBottomCell(), spacing=1.0, *,
                       material: Material = GLASS_BEADS, tol=1e-4, log_tol=None,
                       max_iterations=60,
                       strict=False, initial=None, max_log_step=1.0, form="steady",
                       viscosity_cap=1e-4, split_spacing=0.25,
                       growth=0.1, faces=None) -> SplitBottomSolution:
    """Steady azimuthal flow u_θ = r ω(r, z) in the split-bottom cell: the momentum balance
    ∇·(r³ η ∇ω) = 0 in the (r, z) plane and the fluidity equation, coupled through
    η = p/g and μ = r|∇ω|Ω/g (finite volumes, ``_SplitBottomProblem``; Ω = ``cell.drive``),
    by Newton's method
    with ω eliminated (``_newton``), from ω of η ∝ p and the local g of its shear rate.
    Default grid: cells of ``spacing`` = 1 d, graded by ``growth`` = 10 % per cell down to
    ``split_spacing`` = 0.25 d at the split's singular point (None: uniform); ``faces``
    = (r faces, z faces) instead (R_s need not be a face: the cell it cuts gets ω = its
    bottom's share on the turning disc).

    Stopping criterion: two iterations in a row that change ω by less than ``tol`` (in units
    of Ω) in every cell (and, if ``log_tol`` is given, ln(g + g_min) by less than it in every
    cell). Newton converges fast down to max|δω| ~ 1e-4 ... 1e-5 and can then cycle: the
    fluidity equation is not differentiable at μ = μ_s (|μ − μ_s| in ξ, the kink of g_loc),
    and cells at yield flip between the branches; ``_newton`` then damps the ln g steps,
    which ends the cycle (docs/physics.md §8). Otherwise, after ``max_iterations``, a
    NotConvergedWarning (a RuntimeError with ``strict``).

    ``initial``: (ω, g) on the same grid to start from (ω is re-solved from g), e.g. a
    solution at a neighbouring drive or height.
    ``form``: "steady" is ξ²∇²g = g − g_loc (the model); "dynamic" is the steady state of
    the dynamic form, A²∇²g = (μ_s − μ)g + bμg²/√p (docs/physics.md §8).
    ``viscosity_cap``: a background fluidity g_min = viscosity_cap Ω in the flow rule,
    γ̇ = μ (g + g_min), so η = p/(g + g_min) and μ = r|∇ω|Ω/(g + g_min). Without it the
    rigid zones are 0/0: g underflows there and μ = γ̇/g is the ratio of two round-off
    numbers, which kept Newton from settling. At 1e-4 Ω the rigid zones shear at about
    1e-6 of the band's rate; 1e-3 Ω moves R_c by 1e-5 R_s and W by 0.07 %.
    """
    start = time.perf_counter()
    prob = _SplitBottomProblem(cell, spacing, material, form, viscosity_cap, split_spacing,
                               growth, faces)
    if initial is not None:
        om, g = (np.asarray(a, dtype=float).ravel().copy() for a in initial)
        om = prob.momentum_solution(g)
    else:
        om, g = prob.initial_guess()
    history = []
    om, g, its, converged = _newton(prob, om, g, tol, log_tol, max_iterations, max_log_step,
                                    history)
    r_om, r_g, mu = prob.residual(om, g)
    rate = prob.shear_rate(om)[0]
    shape = (prob.nr, prob.nz)
    c_ref = prob.volume * material.mu_s / material.A ** 2
    residual = float(np.abs(r_g / (c_ref * g.max())).max())
    sol = SplitBottomSolution(cell, prob.rf, prob.zf, om.reshape(shape), g.reshape(shape),
                              prob.p.reshape(shape), mu.reshape(shape), rate.reshape(shape),
                              its, residual, converged, time.perf_counter() - start, history)
    if not converged:
        last = history[-1] if history else (0, float("nan"), float("nan"))
        message = (f"solve_split_bottom: not converged after {its} Newton iterations (last "
                   f"max|δω| {last[1]:.3g}, max|δ ln g| {last[2]:.3g}, tolerance {tol:g})")
        if strict:
            raise RuntimeError(message)
        warnings.warn(message, NotConvergedWarning, stacklevel=2)
    return sol


# --- the fluidity equation alone, for a frozen stress ------------------------------------

def axisymmetric_laplacian(r_faces, z_faces):
    """(L, volume): the cell-centred finite-volume (1/r)∂_r(r ∂_r g) + ∂_z² g integrated over
    r dr dz of the (r, z) cells between the faces, ∂g/∂n = 0 on every boundary, as a
    sparse matrix over the cells (index i nz + j), and the cells' r dr dz."""
    rf, zf = np.asarray(r_faces, dtype=float), np.asarray(z_faces, dtype=float)
    nr, nz = rf.size - 1, zf.size - 1
    r, z = _faces_to_centres(rf), _faces_to_centres(zf)
    dz = np.diff(zf)
    idx = np.arange(nr * nz).reshape(nr, nz)
    ring = 0.5 * (rf[1:] ** 2 - rf[:-1] ** 2)
    rows, cols, vals = [], [], []
    for a, b, t in ((idx[:-1, :].ravel(), idx[1:, :].ravel(),
                     np.outer(rf[1:-1] / np.diff(r), dz).ravel()),
                    (idx[:, :-1].ravel(), idx[:, 1:].ravel(),
                     np.outer(ring, 1.0 / np.diff(z)).ravel())):
        rows += [a, a, b, b]; cols += [a, b, a, b]; vals += [-t, t, t, -t]
    lap = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                        shape=(nr * nz, nr * nz))
    return lap, np.outer(ring, dz).ravel()


def on_subdivided(values, shape, parts: int) -> np.ndarray:
    """Cell values of ``shape`` repeated on each cell's ``parts`` × ``parts`` sub-cells."""
    a = np.asarray(values, dtype=float).reshape(shape)
    return np.repeat(np.repeat(a, parts, axis=0), parts, axis=1)


def subdivide_faces(faces, parts: int) -> np.ndarray:
    """Each cell between ``faces`` cut into ``parts`` equal cells."""
    faces = np.asarray(faces, dtype=float)
    if parts == 1:
        return faces
    t = np.arange(parts) / parts
    inner = (faces[:-1, None] + np.diff(faces)[:, None] * t[None, :]).ravel()
    return np.append(inner, faces[-1])


class MomentumResponse:
    """ω/Ω of the split-bottom momentum balance for fluidities near ``fluidity`` (on the
    cells of ``solution``), to first order: ω(g) ≈ ω(g₀) − J₁₁⁻¹ J₁₂ (g − g₀), J₁₁ and J₁₂
    the derivatives of the momentum residual by ω and g at g₀. Linear in g, so the mean
    of ω over noisy estimates of g is ω at their mean: the estimator of ω from Monte Carlo
    fluidities, which through η = p/g would otherwise be biased by their variance."""

    def __init__(self, solution: SplitBottomSolution, fluidity, material=GLASS_BEADS,
                 viscosity_cap=1e-4):
        self.problem = _SplitBottomProblem(solution.cell, 1.0, material, "dynamic",
                                           viscosity_cap,
                                           faces=(solution.r_faces, solution.z_faces))
        prob = self.problem
        self.g0 = np.maximum(np.asarray(fluidity, dtype=float).ravel(), G_FLOOR)
        self.omega0 = prob.momentum_solution(self.g0)
        jac = prob.residual(self.omega0, self.g0, jacobian=True)[3].tocsc()
        n = prob.n
        self.j12 = jac[:n, n:]
        self.lu = spla.splu(jac[:n, :n].tocsc())

    def __call__(self, fluidity) -> np.ndarray:
        dg = np.asarray(fluidity, dtype=float).ravel() - self.g0
        omega = self.omega0 - self.lu.solve(self.j12 @ dg)
        return omega.reshape(self.problem.nr, self.problem.nz)


MAX_STRESS_RATIO = 2.0     # the self-consistent walk's μ cap (SelfConsistentUpdate.stress)


class SelfConsistentUpdate:
    """One generation of the self-consistent birth-death walk on the split-bottom cells of
    ``solution`` (docs/physics.md §8e). The walk of generation k runs in the stress of its
    reference g_k (μ_k from the momentum balance with η = p/g_k, μ = r|∇ω|Ω/(g_k + g_min)),
    Newton-linearised about g_k, and returns N_k, the Newton step of its own frozen-stress
    fluidity equation from g_k: N_k − g_k = −J_μ⁻¹ F(g_k), F the walk's residual, J_μ the
    frozen-stress Jacobian. The coupled Newton step then follows from the finite volumes'
    Jacobian J of the coupled problem (ω and g): J (δω, δg) = (0, J_μ (N_k − g_k)), so
    g_{k+1} = g_k + δg, whose fixed point N = g is the walk's own self-consistent state;
    the finite-volume Jacobians only set how fast it is reached. (Plain iteration, g_{k+1}
    = N_k, converges at 1 − O(bI/μ_s, A²k²/μ_s) per generation: the local rheology is
    rate independent, so the band's shape is nearly neutral.)"""

    def __init__(self, solution: SplitBottomSolution, material=GLASS_BEADS,
                 viscosity_cap=1e-4):
        self.problem = _SplitBottomProblem(solution.cell, 1.0, material, "dynamic",
                                           viscosity_cap,
                                           faces=(solution.r_faces, solution.z_faces))
        self.material = material

    def stress(self, fluidity):
        """(μ, ω/Ω) of the reference fluidity on the cells, μ at most MAX_STRESS_RATIO: a
        noisy reference can leave a cell whose g is far below its shear rate's, and there
        μ = γ̇/(g + g_min) would ask the next walk for more than one offspring per step.
        (The continua never reach the cap: their largest μ is 0.88, at the split.)"""
        prob = self.problem
        g = np.maximum(np.asarray(fluidity, dtype=float).ravel(), G_FLOOR)
        omega = prob.momentum_solution(g)
        mu = np.minimum(prob.residual(omega, g)[2], MAX_STRESS_RATIO)
        return mu.reshape(prob.nr, prob.nz), omega.reshape(prob.nr, prob.nz)

    def __call__(self, reference, newton_step) -> np.ndarray:
        """g_{k+1} from g_k = ``reference`` and N_k = ``newton_step`` (on the cells)."""
        prob, mat = self.problem, self.material
        g = np.maximum(np.asarray(reference, dtype=float).ravel(), G_FLOOR)
        omega = prob.momentum_solution(g)
        mu = self.stress(g)[0].ravel()           # the walk's (capped) stress
        jac = prob.residual(omega, g, jacobian=True)[3]
        # the walk's linear operator: N_k − g_k = −L⁻¹ F(g_k) with L = ∇² + (μ − μ_s −
        # θ b μ g/√p)/A², θ = max(2, 2 g_loc/g) (frozen_newton_step), so F = −L (N_k − g_k)
        crowd, linear = mean_field_linearisation(mu, prob.p, g, mat, safeguard=True)
        walk_operator = prob.lap_g + sp.diags(prob.volume * (mu - mat.mu_s - crowd * linear)
                                              / mat.A ** 2)
        rhs = np.concatenate([np.zeros(prob.n),
                              walk_operator @ (np.asarray(newton_step, dtype=float).ravel()
                                               - g)])
        step = spla.splu(jac.tocsc()).solve(rhs)[prob.n:]
        # positivity: a cell may at most fall to a tenth of its value in one generation
        return np.maximum(g + step, 0.1 * g).reshape(prob.nr, prob.nz)


def frozen_newton_step(r_faces, z_faces, mu, p, reference, *,
                       material: Material = GLASS_BEADS, subdivide: int = 1,
                       safeguard: bool = True) -> np.ndarray:
    """The steady state of the mean-field birth-death walk about the fluidity ḡ =
    ``reference`` in the frozen stress (μ, p), all three constant over each (r, z) cell:
    A²∇²g + (μ − μ_s − θbμḡ/√p) g + (θ − 1)bμḡ²/√p = 0 with, by default (``safeguard``),
    θ = max(2, 2 g_loc/ḡ) (``mean_field_linearisation``: the self-consistent walk's),
    and θ = 2, one Newton step of the dynamic form from ḡ, without it; each
    cell cut into ``subdivide`` × ``subdivide`` finite volumes. Returns g averaged over
    each cell, shape (nr, nz)."""
    k = int(subdivide)
    rf, zf = subdivide_faces(r_faces, k), subdivide_faces(z_faces, k)
    nr, nz = len(r_faces) - 1, len(z_faces) - 1

    mu_f, p_f, ref = (on_subdivided(a, (nr, nz), k).ravel() for a in (mu, p, reference))
    lap, vol = axisymmetric_laplacian(rf, zf)
    mat = material
    crowd, linear = mean_field_linearisation(mu_f, p_f, ref, mat, safeguard)
    rate = mu_f - mat.mu_s - crowd * linear
    jac = lap + sp.diags(vol * rate / mat.A ** 2)
    g = spla.spsolve(jac.tocsc(), -vol * crowd * ref * (linear - ref) / mat.A ** 2)
    gv = (g * vol).reshape(nr, k, nz, k).sum(axis=(1, 3))
    return gv / vol.reshape(nr, k, nz, k).sum(axis=(1, 3))


def solve_fluidity_frozen(r_faces, z_faces, mu, p, *, material: Material = GLASS_BEADS,
                          form="dynamic", initial, subdivide: int = 1, tol=1e-10,
                          max_iterations=50) -> np.ndarray:
    """The fluidity equation alone for a frozen stress: μ and p given on the (r, z) cells
    between the faces (cell values, constant over each cell), ∂g/∂n = 0 on every boundary.
    ``form`` "dynamic": A²∇²g = (μ_s − μ) g + bμg²/√p, the steady state of the birth-death
    spots' mean field; "steady": ξ²∇²g = g − g_loc. ``subdivide``: each cell cut into
    subdivide × subdivide finite volumes with its μ and p (the same piecewise-constant
    stress, better resolved: the walk's continuum, which sees the stress as constant over
    each cell). Newton's method in g from ``initial`` (on the given cells), until no cell
    changes by more than ``tol`` times the largest g. The dynamic form always has the
    solution g = 0, and only g = 0 where the flowing region cannot outgrow the diffusive
    losses (below onset): g falling below 1e-12 of its start is taken as that. Returns g
    averaged back over each given cell (volume-weighted), shape (nr, nz), and on the
    subdivided cells.""" 
    k = int(subdivide)
    rf, zf = subdivide_faces(r_faces, k), subdivide_faces(z_faces, k)
    nr, nz = len(r_faces) - 1, len(z_faces) - 1

    mu_f, p_f = (on_subdivided(a, (nr, nz), k).ravel() for a in (mu, p))
    g = np.maximum(on_subdivided(initial, (nr, nz), k).ravel(), G_FLOOR)
    lap, vol = axisymmetric_laplacian(rf, zf)
    mat = material
    sq = np.sqrt(p_f)
    kx = inverse_xi2(mu_f, mat)
    gl = local_fluidity(mu_f, p_f, mat)
    change = float("inf")
    scale = float(g.max())
    for _ in range(max_iterations):
        if form == "dynamic":
            local = (mat.mu_s - mu_f) * g + mat.b * mu_f * g * g / sq
            slope = (mat.mu_s - mu_f) + 2 * mat.b * mu_f * g / sq
            res = lap @ g - vol * local / mat.A ** 2
            jac = lap - sp.diags(vol * slope / mat.A ** 2)
        elif form == "steady":
            res = lap @ g - vol * kx * (g - gl)
            jac = lap - sp.diags(vol * kx)
        else:
            raise ValueError(f"form={form!r}: 'steady' or 'dynamic'")
        step = spla.spsolve(jac.tocsc(), -res)
        g_new = np.maximum(g + step, 0.5 * g)      # positivity: at most halve a cell
        change = float(np.max(np.abs(g_new - g)) / g_new.max())
        g = g_new
        if g.max() < 1e-12 * scale:     # the dynamic form below its onset: g = 0 only
            g = np.zeros_like(g)
            change = 0.0
        if change < tol:
            gv = (g * vol).reshape(nr, k, nz, k).sum(axis=(1, 3))
            v = vol.reshape(nr, k, nz, k).sum(axis=(1, 3))
            return gv / v, g.reshape(nr * k, nz * k)
    raise RuntimeError(f"solve_fluidity_frozen: not converged after {max_iterations} Newton "
                       f"iterations (last relative change {change:.3g})")


# --- the erf fits --------------------------------------------------------------------------

def shear_zone_fits(solution: SplitBottomSolution, heights=None) -> list[tuple[float, ErfFit]]:
    """The erf fit ω(r) = 1/2 + s/2 erf((r − R_c)/W) (``shear_zone.fit_erf_profile``, the
    spot model's definition) of the continuum ω at each cell-centre height (or the rows
    nearest to ``heights``), all radii, equal weights (the continuum has no errors, so
    the fit's χ² is not a test). Returns (z, fit) pairs."""
    z = solution.z
    rows = range(z.size) if heights is None else sorted({int(np.argmin(np.abs(z - h)))
                                                          for h in np.atleast_1d(heights)})
    out = []
    for j in rows:
        fit = fit_erf_profile(solution.r, solution.omega[:, j], np.ones(solution.r.size))
        out.append((float(z[j]), fit))
    return out


def surface_fit(solution: SplitBottomSolution) -> ErfFit:
    """The erf fit at the top cell row (∂ω/∂z = 0 at the free surface, so it is ω at the
    surface to O(h²))."""
    return shear_zone_fits(solution, heights=[solution.z[-1]])[0][1]
