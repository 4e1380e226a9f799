"""Step distributions of the walk rules and the drift-direction field lookup.

One function per piece of physics: the Monte Carlo kernels draw steps with
``seed_rule_step`` and the continuum solver takes the moments of the same step from
``seed_rule_moments``; both evaluate the drift with ``drift_direction``.
"""
import numpy as np

from .jit import kernel


@kernel
def drift_direction(field, x0, z0, hx, hz, x, z):
    """Unit drift direction d̂ at (x, z): bilinear interpolation of ``field``, normalised.

    ``field[i, j]`` is the (x, z) drift vector at node (x0 + i hx, z0 + j hz); points outside
    the node box take the value on its edge. A 1×1 field is a constant drift. Returns (0, 0)
    where the interpolated vector vanishes.
    """
    nfx = field.shape[0]
    nfz = field.shape[1]
    if nfx == 1 and nfz == 1:
        dx = field[0, 0, 0]
        dz = field[0, 0, 1]
        if dx == 0.0 or dz == 0.0:      # axis-aligned constant drift: no square root needed
            return np.sign(dx), np.sign(dz)
        norm = np.sqrt(dx * dx + dz * dz)
        return dx / norm, dz / norm
    fx = (x - x0) / hx
    fz = (z - z0) / hz
    if fx < 0.0:
        fx = 0.0
    elif fx > nfx - 1.0:
        fx = nfx - 1.0
    if fz < 0.0:
        fz = 0.0
    elif fz > nfz - 1.0:
        fz = nfz - 1.0
    i = min(int(fx), nfx - 2)
    j = min(int(fz), nfz - 2)
    tx = fx - i
    tz = fz - j
    w00 = (1.0 - tx) * (1.0 - tz)
    w10 = tx * (1.0 - tz)
    w01 = (1.0 - tx) * tz
    w11 = tx * tz
    dx = w00 * field[i, j, 0] + w10 * field[i + 1, j, 0] + w01 * field[i, j + 1, 0] + w11 * field[i + 1, j + 1, 0]
    dz = w00 * field[i, j, 1] + w10 * field[i + 1, j, 1] + w01 * field[i, j + 1, 1] + w11 * field[i + 1, j + 1, 1]
    norm = np.sqrt(dx * dx + dz * dz)
    if norm == 0.0:
        return 0.0, 0.0
    return dx / norm, dz / norm


@kernel
def seed_rule_step(dx, dz, step, xi_x, xi_z):
    """Seed rule (seed Eq. 1): ΔR = L (d̂ + ξ) from standard normal deviates ξ."""
    return step * (dx + xi_x), step * (dz + xi_z)


@kernel
def seed_rule_moments(dx, dz, step):
    """Mean m and covariance C of the seed-rule step: m = L d̂, C = L² I.

    Returns (m_x, m_z, C_xx, C_xz, C_zz). The Fokker-Planck diffusion tensor is half the
    step *covariance*, D = C / 2Δt: for Gaussian steps this makes the continuum density
    exact at whole steps (docs/physics.md §1).
    """
    return step * dx, step * dz, step * step, 0.0, step * step


@kernel
def seed_rule_moment_field(field, x0, z0, hx, hz, step, xs, zs):
    """Step mean and covariance of the seed rule at points (xs[k], zs[k]), for the continuum.

    Returns an array of shape (len(xs), 5): m_x, m_z, C_xx, C_xz, C_zz.
    """
    out = np.empty((xs.shape[0], 5))
    for k in range(xs.shape[0]):
        dx, dz = drift_direction(field, x0, z0, hx, hz, xs[k], zs[k])
        mx, mz, cxx, cxz, czz = seed_rule_moments(dx, dz, step)
        out[k, 0] = mx
        out[k, 1] = mz
        out[k, 2] = cxx
        out[k, 3] = cxz
        out[k, 4] = czz
    return out
