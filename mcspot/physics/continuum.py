"""Continuum limit of the spot walks: the steady Fokker-Planck equation (physics notes Eq. 2)

    0 = −∇·J + S,   J = ρ m − ∇·(D ρ),   D = C / 2      (lengths in d, time in steps)

on a box, by finite volumes with central fluxes on a grid that refines the bins, and the
kinematic model as an analytic reference. m and C come from the same step-distribution
functions the Monte Carlo kernels draw from. Grain velocity is u = −J.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.special import ndtr

from .grid import Grid


@dataclass(frozen=True)
class ContinuumSolution:
    """ρ and J at the cell centres of ``grid``."""
    grid: Grid
    density: np.ndarray
    flux_x: np.ndarray
    flux_z: np.ndarray


def _couple(rows, cols, vals, p, e, coef_p, coef_e, area) -> None:
    """Matrix entries of a face flux F = coef_p ρ_p + coef_e ρ_e through ``area`` that leaves
    cells ``p`` and enters cells ``e`` (index arrays), appended to the COO lists."""
    for a, b, v in ((p, p, coef_p), (p, e, coef_e), (e, p, -coef_p), (e, e, -coef_e)):
        rows.append(a.ravel())
        cols.append(b.ravel())
        vals.append(np.broadcast_to(v * area, a.shape).ravel())


def add_stencil_flux(rows, cols, vals, before, after, cells, coefs, area) -> None:
    """Matrix entries of face fluxes F = Σ_k coefs[:, k] ρ[cells[:, k]] through faces of
    ``area`` (a scalar or one per face) that leave cells ``before`` and enter ``after``
    (flat indices), appended to the COO lists (``_couple`` for a stencil of any width)."""
    for cell, sign in ((before, 1.0), (after, -1.0)):
        rows.append(np.repeat(cell, cells.shape[1]))
        cols.append(cells.ravel())
        vals.append((sign * np.asarray(area)[..., None] * coefs).ravel())


def solve_box_fokker_planck(grid: Grid, moments: np.ndarray, bottom_source: np.ndarray) -> ContinuumSolution:
    """Steady state in a box: no flux through the side walls and the bottom except the
    prescribed ``bottom_source`` (spots per step entering through each bottom cell face),
    absorbing (ρ = 0) top.

    ``moments[ix, iz]`` = (m_x, m_z, C_xx, C_xz, C_zz) of the step at each cell centre.
    A cross term D_xz = C_xz / 2 (the slip-line rule's) adds −∂_z(D_xz ρ) to the x faces'
    flux and −∂_x(D_xz ρ) to the z faces', central differences over the four cells around
    each face (``cross_diffusion_stencil``); the seed rule has none, and then nothing is added.
    """
    nx, nz = grid.shape
    hx, hz = grid.hx, grid.hz
    mx, mz = moments[..., 0], moments[..., 1]
    dxx, dzz = 0.5 * moments[..., 2], 0.5 * moments[..., 4]
    index = np.arange(nx * nz).reshape(nx, nz)
    rows, cols, vals = [], [], []

    m_face = 0.5 * (mx[:-1, :] + mx[1:, :])
    _couple(rows, cols, vals, index[:-1, :], index[1:, :], 0.5 * m_face + dxx[:-1, :] / hx,
            0.5 * m_face - dxx[1:, :] / hx, hz)
    m_face = 0.5 * (mz[:, :-1] + mz[:, 1:])
    _couple(rows, cols, vals, index[:, :-1], index[:, 1:], 0.5 * m_face + dzz[:, :-1] / hz,
            0.5 * m_face - dzz[:, 1:] / hz, hx)
    # absorbing top: ρ = 0 on the face, so the outflow is the diffusive flux 2 D ρ / hz
    top = index[:, -1]
    rows.append(top)
    cols.append(top)
    vals.append(2.0 * dzz[:, -1] / hz * hx)
    dxz = 0.5 * moments[..., 3]
    cross = np.any(dxz != 0.0)
    if cross:
        for axis, area, spacing in ((0, hz, hz), (1, hx, hx)):
            add_stencil_flux(rows, cols, vals, *cross_diffusion_stencil(dxz, axis, spacing),
                             area)

    a = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(nx * nz, nx * nz))
    b = np.zeros(nx * nz)
    b[index[:, 0]] = bottom_source
    rho = spla.spsolve(a, b).reshape(nx, nz)

    fx = np.zeros((nx + 1, nz))
    m_face = 0.5 * (mx[:-1, :] + mx[1:, :])
    fx[1:-1, :] = m_face * 0.5 * (rho[:-1, :] + rho[1:, :]) - (dxx[1:, :] * rho[1:, :] - dxx[:-1, :] * rho[:-1, :]) / hx
    fz = np.zeros((nx, nz + 1))
    m_face = 0.5 * (mz[:, :-1] + mz[:, 1:])
    fz[:, 1:-1] = m_face * 0.5 * (rho[:, :-1] + rho[:, 1:]) - (dzz[:, 1:] * rho[:, 1:] - dzz[:, :-1] * rho[:, :-1]) / hz
    if cross:
        _, _, k, c = cross_diffusion_stencil(dxz, 0, hz)
        fx[1:-1, :] += (c * rho.ravel()[k]).sum(axis=1).reshape(nx - 1, nz)
        _, _, k, c = cross_diffusion_stencil(dxz, 1, hx)
        fz[:, 1:-1] += (c * rho.ravel()[k]).sum(axis=1).reshape(nz - 1, nx).T
    fz[:, 0] = bottom_source / hx
    fz[:, -1] = 2.0 * dzz[:, -1] * rho[:, -1] / hz
    return ContinuumSolution(grid, rho, 0.5 * (fx[:-1] + fx[1:]), 0.5 * (fz[:, :-1] + fz[:, 1:]))


def cross_diffusion_stencil(dxz: np.ndarray, axis: int, h: float):
    """The cross-diffusion part of the interior faces' flux densities normal to ``axis``
    (0: the x faces, 1: the z faces), as (cell before, cell after, cells k, coefficients
    c): flux = Σ c ρ[k] over the four cells around the face, −∂(D_xz ρ) along the other
    axis by central differences (its spacing ``h``), the two cells' mean. Beyond the walls
    and the bottom the mirror image has −D_xz ρ (a mirror flips D_xz); beyond the top the
    absorbing surface's odd image −D_xz ρ too (ρ = 0 on it). Cells in flat (C-order)
    indices of the (nx, nz) grid; the x faces in C order of their cell before, the z faces
    in C order of the transposed grid. The wedge hopper's (r, θ) grid has the same images
    (mirrors at its walls and orifice arc, the absorbing top arc) and uses it too."""
    nx, nz = dxz.shape
    index = np.arange(nx * nz).reshape(nx, nz)
    if axis == 1:                       # the z faces: swap the roles of x and z
        p, e, k, c = cross_diffusion_stencil(dxz.T, 0, h)
        swapped = index.T.ravel()
        return swapped[p], swapped[e], swapped[k], c
    i, j = np.meshgrid(np.arange(nx - 1), np.arange(nz), indexing="ij")
    i, j = i.ravel(), j.ravel()
    cells, coefs = [], []
    for di in (0, 1):
        for dj, sign in ((1, -1.0), (-1, 1.0)):
            jj = j + dj
            parity = np.where((jj < 0) | (jj >= nz), -1.0, 1.0)
            jj = np.clip(jj, 0, nz - 1)
            cells.append(index[i + di, jj])
            coefs.append(sign * parity * dxz[i + di, jj] / (4.0 * h))
    return index[i, j], index[i + 1, j], np.stack(cells, axis=1), np.stack(coefs, axis=1)


def solve_closed_box_fokker_planck(grid: Grid, moments: np.ndarray) -> ContinuumSolution:
    """Steady state of a closed box: no flux through any side, ρ normalised to mean 1 over
    the cells (of equal area).

    ``moments[ix, iz]`` = (m_x, m_z, C_xx, C_xz, C_zz) of the step at each cell centre (the
    cross term must vanish). Each face flux is Scharfetter-Gummel with the face means of m
    and D = C/2 (exact in 1D for a piecewise-constant m/D): F = (D/h)(e^a ρ_p − ρ_e)/φ(a),
    a = m h/D, φ(a) = (e^a − 1)/a, so a density layer much thinner than a cell stays
    stable. The equations fix ρ only up to a factor (their sum vanishes): one of them is
    replaced by ρ = 1 in the cell of largest guessed density, then ρ is rescaled.
    """
    nx, nz = grid.shape
    hx, hz = grid.hx, grid.hz
    if np.any(moments[..., 3] != 0.0):
        raise NotImplementedError("solve_closed_box_fokker_planck: off-diagonal step covariance")
    mx, mz = moments[..., 0], moments[..., 1]
    dxx, dzz = 0.5 * moments[..., 2], 0.5 * moments[..., 4]
    index = np.arange(nx * nz).reshape(nx, nz)
    rows, cols, vals = [], [], []

    def face(m, d, h):
        """(coefficient of ρ before, of ρ after) of the face flux."""
        a = m * h / d
        return d / h * np.exp(a) / _relative_growth(a), -d / h / _relative_growth(a)

    cx = face(0.5 * (mx[:-1] + mx[1:]), 0.5 * (dxx[:-1] + dxx[1:]), hx)
    _couple(rows, cols, vals, index[:-1, :], index[1:, :], *cx, hz)
    cz = face(0.5 * (mz[:, :-1] + mz[:, 1:]), 0.5 * (dzz[:, :-1] + dzz[:, 1:]), hz)
    _couple(rows, cols, vals, index[:, :-1], index[:, 1:], *cz, hx)
    # the largest density, guessed from the drift: where the potential ∫ m/D is largest
    guess = np.cumsum(mz / dzz, axis=1) * hz + np.cumsum(mx / dxx, axis=0) * hx
    pin = int(np.argmax(guess))
    rows, cols, vals = (np.concatenate(v) for v in (rows, cols, vals))
    keep = rows != pin
    a = sp.csc_matrix((np.append(vals[keep], 1.0), (np.append(rows[keep], pin),
                                                    np.append(cols[keep], pin))),
                      shape=(nx * nz, nx * nz))
    b = np.zeros(nx * nz)
    b[pin] = 1.0
    rho = spla.spsolve(a, b, permc_spec="MMD_AT_PLUS_A").reshape(nx, nz)     # 1/4 faster
    rho /= rho.mean()
    fx = np.zeros((nx + 1, nz))
    fx[1:-1] = cx[0] * rho[:-1] + cx[1] * rho[1:]
    fz = np.zeros((nx, nz + 1))
    fz[:, 1:-1] = cz[0] * rho[:, :-1] + cz[1] * rho[:, 1:]
    return ContinuumSolution(grid, rho, 0.5 * (fx[:-1] + fx[1:]), 0.5 * (fz[:, :-1] + fz[:, 1:]))


def automatic_refinement(grid: Grid, step: float, max_cells: int = 100_000) -> int:
    """Refinement of the bins for the solver: cells no wider than L/4 (cell Péclet number
    |m| h / D ≤ 1/2, where central fluxes are accurate), within ``max_cells``."""
    factor = max(1, math.ceil(max(grid.hx, grid.hz) / (step / 4.0) - 1e-9))
    # the largest factor f <= that with nx nz f^2 <= max_cells (closed form: a tiny step
    # would make a loop down from it take forever)
    return max(1, min(factor, math.isqrt(max_cells // (grid.nx * grid.nz))))


def segment_overlap(edges: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Length of [lo, hi] inside each interval [edges[k], edges[k+1]]."""
    return np.clip(np.minimum(edges[1:], hi) - np.maximum(edges[:-1], lo), 0.0, None)


def kinematic_velocity_z(x, z, orifice_lo, orifice_hi, diffusion_length, discharge,
                         x_left, x_right, images: int = 6):
    """Kinematic model: ∂u_z/∂z = b ∂²u_z/∂x², u_z(x, 0) = −discharge/width on the orifice.

    A Gaussian of variance 2 b z convolved with the orifice, with mirror images in the side
    walls (no flux through them). Arrays ``x``, ``z`` broadcast; z > 0.
    """
    x = np.asarray(x, dtype=float)
    s = np.sqrt(2.0 * diffusion_length * np.asarray(z, dtype=float))
    period = 2.0 * (x_right - x_left)
    total = np.zeros(np.broadcast(x, s).shape)
    for k in range(-images, images + 1):
        for lo, hi in ((orifice_lo, orifice_hi),
                       (2 * x_right - orifice_hi, 2 * x_right - orifice_lo)):
            lo_k, hi_k = lo + k * period, hi + k * period
            total += ndtr((x - lo_k) / s) - ndtr((x - hi_k) / s)
    return -discharge / (orifice_hi - orifice_lo) * total


@dataclass(frozen=True)
class RadialSolution:
    """Axisymmetric steady state at radii ``r``: density and azimuthal flux (J_r = 0)."""
    r: np.ndarray
    density: np.ndarray
    flux_theta: np.ndarray


def solve_annulus_zero_radial_flux(r: np.ndarray, moments: np.ndarray) -> RadialSolution:
    """Steady state of a closed annulus, ρ(r) with no radial flux (physics notes §4).

    ``moments[k]`` = (m_r, m_θ, C_rr, C_rθ, C_θθ) at radius r[k] (uniform, increasing),
    D = C/2. In polar coordinates J = m ρ − ∇·(D ρ) has

        J_r = m_r ρ − d(D_rr ρ)/dr − (D_rr − D_θθ) ρ / r = 0,
        J_θ = m_θ ρ − (1/r²) d(r² D_rθ ρ)/dr,

    so q = D_rr ρ has d ln q/dr = (m_r + (D_θθ − D_rr)/r) / D_rr. ρ is normalised to mean 1
    over the annulus (∫ ρ dA = area) on the given radii as midpoint nodes.
    """
    m_r, m_t = moments[:, 0], moments[:, 1]
    d_rr, d_rt, d_tt = 0.5 * moments[:, 2], 0.5 * moments[:, 3], 0.5 * moments[:, 4]
    rate = (m_r + (d_tt - d_rr) / r) / d_rr
    log_q = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(r))])
    rho = np.exp(log_q - log_q.max()) / d_rr
    rho /= np.sum(rho * r) / np.sum(r)
    flux_theta = m_t * rho - np.gradient(r * r * d_rt * rho, r) / (r * r)
    return RadialSolution(r, rho, flux_theta)


@dataclass(frozen=True)
class AxisymmetricSolution:
    """ρ and J = (J_r, J_θ, J_z) at the cell centres of an (r, z) ``grid``, and D_rr ρ at
    the split point of every interior radial face (``split_potential``, shape (nr − 1, nz))."""
    grid: Grid
    density: np.ndarray
    flux_r: np.ndarray
    flux_theta: np.ndarray
    flux_z: np.ndarray
    split_potential: np.ndarray


def _relative_growth(a):
    """(e^a − 1)/a, 1 at a = 0."""
    small = np.abs(a) < 1e-8
    return np.where(small, 1.0 + 0.5 * a, np.expm1(a) / np.where(small, 1.0, a))


def solve_axisymmetric_fokker_planck(grid: Grid, radial_rate: np.ndarray,
                                     radial_split: np.ndarray, radial_diffusion: np.ndarray,
                                     theta_drift: np.ndarray, theta_shear: np.ndarray,
                                     vertical_drift: float, vertical_diffusion: float,
                                     bottom_source: np.ndarray,
                                     top: str = "absorbing") -> AxisymmetricSolution:
    """Steady axisymmetric state in cylinder coordinates on the (r, z) ``grid``, with an
    in-plane diffusion tensor (D_rr, D_rθ, D_θθ) and a constant vertical drift and
    diffusion (physics notes §4 for the polar terms):

        (1/r) ∂_r (r J_r) + ∂_z J_z = S,
        J_r = m_r ρ − ∂_r(D_rr ρ) − (D_rr − D_θθ) ρ / r = v q − ∂_r q,   q = D_rr ρ,
        J_θ = m_θ ρ − r⁻² ∂_r (r² D_rθ ρ),   J_z = m_z ρ − D_zz ∂_z ρ.

    ``radial_diffusion`` is D_rr at the cell centres. The rate v = (m_r − (D_rr − D_θθ)/r)
    / D_rr may jump between two cell centres (the ring boundary of the split-bottom cell):
    the segment from centre i to centre i + 1 is split at ``radial_split[i, j]`` (the
    distance from centre i) into two parts with constant rates ``radial_rate[i, j]`` =
    (v before, v after). Each face flux is the exact 1D flux of constant F through the two
    parts, F = (q_i e^{a₁+a₂} − q_{i+1}) / (ℓ₂ φ(a₂) + e^{a₂} ℓ₁ φ(a₁)), a_k = v_k ℓ_k,
    φ(a) = (e^a − 1)/a: Scharfetter-Gummel when the rates agree, exact for a piecewise-
    constant rate in 1D; the vertical fluxes are Scharfetter-Gummel. ``theta_drift`` is m_θ
    averaged over each cell, ``theta_shear`` D_rθ at the centres (the r-derivative by
    central differences).

    No flux through the walls r = grid.x_lo (the axis, when 0) and r = grid.x_hi, nor the
    bottom except ``bottom_source`` (spots per step entering each bottom cell, all angles
    together); absorbing (ρ = 0) top. Areas and volumes are per radian. With ``top`` =
    "reflecting" the cell is closed: no source (``bottom_source`` unused), no flux through
    the top, and ρ is normalised to ∫ ρ dV = 1 per radian (one equation of the singular
    system replaced by that).
    """
    nr, nz = grid.shape
    hr, hz = grid.hx, grid.hz
    r_faces = grid.x_edges
    r_centres = grid.x
    index = np.arange(nr * nz).reshape(nr, nz)
    rows, cols, vals = [], [], []

    def two_part_flux(l1, v1, l2, v2):
        """(coefficient of q before, of q after) in F, and a₁."""
        a1, a2 = v1 * l1, v2 * l2
        den = l2 * _relative_growth(a2) + np.exp(a2) * l1 * _relative_growth(a1)
        return np.exp(a1 + a2) / den, -1.0 / den, a1

    l1 = np.clip(radial_split, 0.0, hr)
    qp, qe, a1 = two_part_flux(l1, radial_rate[..., 0], hr - l1, radial_rate[..., 1])
    rp, re = qp * radial_diffusion[:-1], qe * radial_diffusion[1:]
    _couple(rows, cols, vals, index[:-1, :], index[1:, :], rp, re, (r_faces[1:-1] * hz)[:, None])
    zp, ze, _ = two_part_flux(hz / 2, vertical_drift / vertical_diffusion, hz / 2,
                              vertical_drift / vertical_diffusion)
    zp, ze = zp * vertical_diffusion, ze * vertical_diffusion
    _couple(rows, cols, vals, index[:, :-1], index[:, 1:], zp, ze, (r_centres * hr)[:, None])
    closed = top == "reflecting"
    if not closed:
        top_cells = index[:, -1]
        rows.append(top_cells)
        cols.append(top_cells)
        vals.append(2.0 * vertical_diffusion / hz * r_centres * hr)
    a = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(nr * nz, nr * nz))
    b = np.zeros(nr * nz)
    if closed:
        # the equations sum to zero: replace the last by the normalisation
        volume = np.repeat(r_centres * hr * hz, nz)
        a = sp.vstack([a.tocsr()[:-1], sp.csr_matrix(volume[None, :])]).tocsc()
        b[-1] = 1.0
    else:
        b[index[:, 0]] = np.asarray(bottom_source) / (2.0 * np.pi)
    rho = spla.spsolve(a, b).reshape(nr, nz)

    fr = np.zeros((nr + 1, nz))
    fr[1:-1] = rp * rho[:-1] + re * rho[1:]
    # q at the split point, from the first part's exact profile
    split_potential = radial_diffusion[:-1] * rho[:-1] * np.exp(a1) \
        - fr[1:-1] * l1 * _relative_growth(a1)
    fz = np.zeros((nr, nz + 1))
    fz[:, 1:-1] = zp * rho[:, :-1] + ze * rho[:, 1:]
    if not closed:
        fz[:, 0] = np.asarray(bottom_source) / (2.0 * np.pi * r_centres * hr)
        fz[:, -1] = 2.0 * vertical_diffusion * rho[:, -1] / hz
    r2 = r_centres[:, None] ** 2
    shear = np.gradient(r2 * theta_shear * rho, r_centres, axis=0) / r2 if nr > 1 else 0.0
    return AxisymmetricSolution(grid, rho, 0.5 * (fr[:-1] + fr[1:]),
                                theta_drift * rho - shear,
                                0.5 * (fz[:, :-1] + fz[:, 1:]), split_potential)
