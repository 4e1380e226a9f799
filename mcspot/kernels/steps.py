"""Step distributions of the walk rules and the drift-direction field lookup.

One function per piece of physics: the Monte Carlo kernels draw steps with
``seed_rule_step`` and the continuum solver takes the moments of the same step from
``seed_rule_moments``; both evaluate the drift with ``drift_direction``.
"""
import numpy as np

from .jit import inline_kernel, kernel

# the walk rules of the tabulated walks (``annulus_step_table``): the table rows hold the seed
# rule's drift (d_1, d_2, 0, 0, 0) or the slip-line rule's (α̂_1, α̂_2, β̂_1, β̂_2, p_α)
SEED_RULE = 0
SLIPLINE_RULE = 1


@inline_kernel
def bilinear_cell(x0, z0, hx, hz, nfx, nfz, x, z):
    """The cell (i, j) of a node table (nfx × nfz nodes from (x0, z0), spacings hx, hz)
    holding (x, z), clamped to the table, and the four nodes' bilinear weights:
    (i, j, w00, w10, w01, w11)."""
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
    return i, j, (1.0 - tx) * (1.0 - tz), tx * (1.0 - tz), (1.0 - tx) * tz, tx * tz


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
    i, j, w00, w10, w01, w11 = bilinear_cell(x0, z0, hx, hz, nfx, nfz, x, z)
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
def seed_rule_part(dx, dz, inv_root, part, xi_x, xi_z):
    """One of n parts of a seed-rule step: a seed-rule step of L/√n (``part``) with drift
    d/√n (``inv_root`` = 1/√n), L (d/n + ξ/√n)."""
    return seed_rule_step(dx * inv_root, dz * inv_root, part, xi_x, xi_z)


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


@kernel
def mcp_drift_direction(psi, sin_phi, b1, b2):
    """Seed-rule drift from a Mohr-Coulomb stress state: d̂ ∝ (σ/P) b, normalised.

    Components in the stress field's frame; ψ is the major principal stress angle and
    b = (b1, b2) the bias (physics notes §2, §4).
    """
    c2 = np.cos(2.0 * psi)
    s2 = np.sin(2.0 * psi)
    d1 = (1.0 + sin_phi * c2) * b1 + sin_phi * s2 * b2
    d2 = sin_phi * s2 * b1 + (1.0 - sin_phi * c2) * b2
    norm = np.sqrt(d1 * d1 + d2 * d2)
    if norm == 0.0:
        return 0.0, 0.0
    return d1 / norm, d2 / norm


@kernel
def slipline_choice(psi, eps, b1, b2):
    """The slip-line rule's two candidate steps and the chance of the first.

    Returns (a1, a2, c1, c2, p_alpha): α̂ (at ψ − ε) and β̂ (at ψ + ε), each turned to point
    along the bias (sign(b·ℓ) ℓ), and p_α = |b·α̂| / (|b·α̂| + |b·β̂|).
    """
    a1 = np.cos(psi - eps)
    a2 = np.sin(psi - eps)
    c1 = np.cos(psi + eps)
    c2 = np.sin(psi + eps)
    ba = b1 * a1 + b2 * a2
    bb = b1 * c1 + b2 * c2
    if ba < 0.0:
        a1, a2 = -a1, -a2
    if bb < 0.0:
        c1, c2 = -c1, -c2
    total = abs(ba) + abs(bb)
    p_alpha = 0.5 if total == 0.0 else abs(ba) / total
    return a1, a2, c1, c2, p_alpha


@kernel
def slipline_step_from_choice(a1, a2, c1, c2, p_alpha, step, backward, u_line, u_sense):
    """A slip-line step of length ``step`` given ``slipline_choice``'s result.

    ``u_line`` and ``u_sense`` are uniform on [0, 1): the first picks the line (α̂ with
    chance p_α), the second the sense: along the bias except with chance ``backward``.
    """
    sense = -step if u_sense < backward else step
    if u_line < p_alpha:
        return sense * a1, sense * a2
    return sense * c1, sense * c2


@kernel
def slipline_rule_step(psi, eps, b1, b2, step, backward, u_line, u_sense):
    """Slip-line rule (stochastic flow rule): a step of length L along α̂ or β̂."""
    a1, a2, c1, c2, p_alpha = slipline_choice(psi, eps, b1, b2)
    return slipline_step_from_choice(a1, a2, c1, c2, p_alpha, step, backward, u_line, u_sense)


@kernel
def slipline_substep(step, backward, substeps):
    """Length and backward fraction of each of ``substeps`` parts of a slip-line step.

    Length L / √n and backward fraction f_n with 1 − 2 f_n = (1 − 2 f) / √n: the n parts
    have together the mean and the second moment of one step of length L (docs/physics.md).
    """
    root = np.sqrt(substeps)
    return step / root, 0.5 * (1.0 - (1.0 - 2.0 * backward) / root)


@kernel
def part_sizes(step, backward, substeps):
    """What every part of a spot step taken in ``substeps`` parts needs, for ``rule_part``
    and the credits: (1/n, 1/√n, the seed rule's L/√n, the slip-line part's length and
    backward fraction (``slipline_substep``))."""
    inv_root = 1.0 / np.sqrt(substeps)
    length, back = slipline_substep(step, backward, substeps)
    return 1.0 / substeps, inv_root, step * inv_root, length, back


@kernel
def slipline_rule_moments(psi, eps, b1, b2, step, backward, substeps):
    """Mean and covariance of one slip-line spot step made of ``substeps`` parts:
    (m1, m2, C11, C12, C22).

    m = L (1 − 2f) Σ p_ℓ ℓ̂ = L (1 − 2f) (σ/P) b / (|b·α̂| + |b·β̂|) and
    C = L² Σ p_ℓ ℓ̂ℓ̂ᵀ − m mᵀ / n, with f the backward fraction (docs/physics.md §4b).
    """
    a1, a2, c1, c2, p = slipline_choice(psi, eps, b1, b2)
    return slipline_moments_from_choice(a1, a2, c1, c2, p, step, backward, substeps)


@kernel
def slipline_moments_from_choice(a1, a2, c1, c2, p, step, backward, substeps):
    """``slipline_rule_moments`` given ``slipline_choice``'s result."""
    q = 1.0 - p
    bias = step * (1.0 - 2.0 * backward)
    m1 = bias * (p * a1 + q * c1)
    m2 = bias * (p * a2 + q * c2)
    l2 = step * step
    return (m1, m2, l2 * (p * a1 * a1 + q * c1 * c1) - m1 * m1 / substeps,
            l2 * (p * a1 * a2 + q * c1 * c2) - m1 * m2 / substeps,
            l2 * (p * a2 * a2 + q * c2 * c2) - m2 * m2 / substeps)


@kernel
def linear_cell_drift(x, alpha, shear_drift, shear_width):
    """Drift vector of the linear split-bottom cell (not normalised), d = (−αx, d_y(x), 1)
    with d_y = −shear_drift · tanh(x / shear_width): ẑ in the centre plane, spots carried
    against the moving halves of the bottom (grains move with them). See docs/physics.md."""
    return -alpha * x, -shear_drift * np.tanh(x / shear_width), 1.0


@inline_kernel
def rule_part(rng, rule, row, sign, inv_root, part, length, back):
    """One part (of n) of a spot step of ``rule`` from the table row ``row`` (a tuple of
    its five values: pass scalars, not the table, to this per-part helper: an array argument
    of an inlined function measured a third slower), its vectors times ``sign`` (±1; the
    split-bottom cell's point mirror): the seed rule's L (d/n + ξ/√n) (two normals drawn;
    ``part`` = L/√n, ``inv_root`` = 1/√n), or a slip-line step of ``length`` with backward
    fraction ``back`` (two uniforms drawn; ``slipline_substep``). Returns the part's two
    components in the table's frame."""
    if rule == SEED_RULE:
        return seed_rule_part(sign * row[0], sign * row[1], inv_root, part,
                              rng.standard_normal(), rng.standard_normal())
    return slipline_step_from_choice(sign * row[0], sign * row[1], sign * row[2],
                                     sign * row[3], row[4], length, back, rng.random(),
                                     rng.random())


@kernel
def rule_moments(rule, row, sign, step, backward, substeps):
    """Mean and covariance of one spot step (all its ``substeps`` parts) of ``rule`` from
    the table row ``row`` (its five values), its vectors times ``sign``: (m_1, m_2, C_11,
    C_12, C_22) in the table's frame (the sign flips the mean and keeps the covariance)."""
    if rule == SEED_RULE:
        return seed_rule_moments(sign * row[0], sign * row[1], step)
    return slipline_moments_from_choice(sign * row[0], sign * row[1], sign * row[2],
                                        sign * row[3], row[4], step, backward, substeps)


@kernel
def row_of(table, i):
    """Row i of a step table (``annulus_step_table``) as a tuple of its five values, for
    ``rule_part`` and ``rule_moments``."""
    return table[i, 0], table[i, 1], table[i, 2], table[i, 3], table[i, 4]
