"""Exact properties of the kernels: conservation, the midpoint rule, reflections, lookup."""
import numpy as np
import pytest

from mcspot import kernels
from mcspot.geometries.silo import Silo


def test_reflect_into_by_hand():
    assert kernels.reflect_into(3.0, 0.0, 10.0) == (3.0, 1.0)
    assert kernels.reflect_into(-0.5, 0.0, 10.0) == (0.5, -1.0)
    assert kernels.reflect_into(10.5, 0.0, 10.0) == (9.5, -1.0)
    assert kernels.reflect_into(21.0, 0.0, 10.0) == (1.0, 1.0)     # two reflections
    assert kernels.reflect_into(-12.0, -1.0, 1.0) == (0.0, 1.0)


def test_bin_index_edges():
    # arguments: position, origin, 1 / spacing, number of bins
    assert kernels.bin_index(0.0, 0.0, 0.5, 5) == 0
    assert kernels.bin_index(1.999, 0.0, 0.5, 5) == 0
    assert kernels.bin_index(2.0, 0.0, 0.5, 5) == 1
    assert kernels.bin_index(10.0, 0.0, 0.5, 5) == 4   # the far wall belongs to the last bin
    assert kernels.bin_index(-1e-12, 0.0, 0.5, 5) == 0
    assert kernels.bin_index(-7.0, 0.0, 0.5, 5) == 0
    assert kernels.bin_index(3.0, 1.0, 0.5, 5) == 1


def test_drift_direction_is_normalised_bilinear(rng):
    # a linear field is reproduced exactly by bilinear interpolation, then normalised
    xs, zs = np.linspace(0, 4, 5), np.linspace(-1, 2, 4)
    field = np.empty((5, 4, 2))
    field[..., 0] = 0.5 + 0.25 * xs[:, None] - 0.1 * zs[None, :]
    field[..., 1] = 1.0 + 0.2 * zs[None, :] + 0.05 * xs[:, None]
    for x, z in rng.uniform([0, -1], [4, 2], size=(50, 2)):
        dx, dz = kernels.drift_direction(field, 0.0, -1.0, 1.0, 1.0, x, z)
        ex, ez = 0.5 + 0.25 * x - 0.1 * z, 1.0 + 0.2 * z + 0.05 * x
        norm = np.hypot(ex, ez)
        assert dx == pytest.approx(ex / norm, rel=1e-12)
        assert dz == pytest.approx(ez / norm, rel=1e-12)
    # outside the node box the edge value holds
    assert kernels.drift_direction(field, 0.0, -1.0, 1.0, 1.0, -5.0, -9.0) == \
        kernels.drift_direction(field, 0.0, -1.0, 1.0, 1.0, 0.0, -1.0)


def test_constant_field_weights_sum_to_one(rng):
    field = np.zeros((2, 2, 2))
    field[..., 0], field[..., 1] = 0.6, 0.8
    for x, z in rng.uniform(-3, 3, size=(20, 2)):
        assert kernels.drift_direction(field, 0.0, 0.0, 1.0, 1.0, x, z) == (0.6, 0.8)


def single_step(seed, inject_x, box=(0.0, 10.0, 0.0, 20.0), step=2.0):
    """Run one spot for one step from (inject_x, 0); returns the kernel's arrays and the
    step it drew (the kernel draws: one uniform for injection, then ξ_x, ξ_z)."""
    x_left, x_right, z_bottom, z_top = box
    sums = np.zeros((10, 20, 3))
    field = np.zeros((2, 2, 2))     # a 2x2 field, so the bilinear lookup runs as well
    field[..., 1] = 1.0
    exited, stuck, steps = kernels.walk_box_seed_rule(
        np.random.default_rng(seed), 1, step, x_left, x_right, z_bottom, z_top,
        inject_x, inject_x, field, x_left, z_bottom, x_right - x_left, z_top - z_bottom,
        x_left, z_bottom, 1.0, 1.0, sums, 1)
    occ, fx, fz = sums[..., 0], sums[..., 1], sums[..., 2]
    replay = np.random.default_rng(seed)
    replay.random()
    xi_x, xi_z = replay.standard_normal(), replay.standard_normal()
    return occ, fx, fz, (exited, stuck, steps), (step * xi_x, step * (1.0 + xi_z))


def find_seed(condition):
    for seed in range(10_000):
        replay = np.random.default_rng(seed)
        replay.random()
        xi_x, xi_z = replay.standard_normal(), replay.standard_normal()
        if condition(2.0 * xi_x, 2.0 * (1.0 + xi_z)):
            return seed
    raise AssertionError("no seed found")


def test_midpoint_rule_plain_step():
    seed = find_seed(lambda sx, sz: sz > 0.5 and 1.0 < 5.0 + sx / 2 < 9.0)
    occ, fx, fz, counts, (sx, sz) = single_step(seed, 5.0)
    assert counts == (0, 1, 1)          # stopped by max_steps = 1, never left
    ix, iz = int(np.floor(5.0 + sx / 2)), int(np.floor(sz / 2))
    assert occ.sum() == 1.0 and occ[ix, iz] == 1.0
    assert fx[ix, iz] == sx and fz[ix, iz] == sz
    assert np.count_nonzero(fx) <= 1 and np.count_nonzero(fz) == 1


def test_midpoint_rule_start_point_would_differ():
    # a long step: its midpoint and its start are in different bins
    seed = find_seed(lambda sx, sz: sz > 3.0 and 1.0 < 5.0 + sx / 2 < 9.0)
    occ, fx, fz, counts, (sx, sz) = single_step(seed, 5.0)
    assert occ[:, 0].sum() == 0.0 and fz[:, 0].sum() == 0.0   # nothing at the start bin row
    assert fz[int(np.floor(5.0 + sx / 2)), int(np.floor(sz / 2))] == sz


def test_midpoint_rule_reflected_by_wall():
    # the straight path's midpoint lies beyond the left wall: credited at its mirror image,
    # with the x component of the displacement flipped
    seed = find_seed(lambda sx, sz: sx < -2.2 and sz > 0.5)
    occ, fx, fz, counts, (sx, sz) = single_step(seed, 0.5)
    mx = abs(0.5 + sx / 2)
    ix, iz = int(np.floor(mx)), int(np.floor(sz / 2))
    assert occ[ix, iz] == 1.0 and occ.sum() == 1.0
    assert fx[ix, iz] == -sx and fz[ix, iz] == sz


def test_midpoint_rule_reflected_by_bottom():
    seed = find_seed(lambda sx, sz: sz < -1.0 and 1.0 < 5.0 + sx / 2 < 9.0)
    occ, fx, fz, counts, (sx, sz) = single_step(seed, 5.0)
    ix, iz = int(np.floor(5.0 + sx / 2)), int(np.floor(-sz / 2))
    assert occ[ix, iz] == 1.0
    assert fx[ix, iz] == sx and fz[ix, iz] == -sz     # moving up at the path's midpoint


def test_every_injected_spot_exits(small_cfg):
    silo = Silo.from_config(small_cfg)
    sums = silo.walk(np.random.default_rng(3), 5000)
    assert sums.injected == 5000
    assert sums.exited == 5000 and sums.stuck == 0
    # every step but (at most) the exiting ones is credited once
    assert sums.steps - sums.exited <= sums.occupancy.sum() <= sums.steps


def test_stuck_spots_are_counted_not_dropped(small_cfg):
    silo = Silo.from_config(small_cfg.replace(walk={"max_steps": 3}))
    sums = silo.walk(np.random.default_rng(3), 1000)
    assert sums.exited + sums.stuck == 1000 and sums.stuck > 900


def test_seed_rule_step_moments_match_shared_moments(rng):
    """Empirical mean and covariance of kernel steps equal seed_rule_moments (4 s.e.)."""
    dx, dz, step, n = 0.6, 0.8, 2.5, 200_000
    xi = rng.standard_normal((n, 2))
    steps = np.array([kernels.seed_rule_step(dx, dz, step, a, b) for a, b in xi[:20_000]])
    steps = np.vstack([steps, np.column_stack(kernels.seed_rule_step(dx, dz, step, xi[20_000:, 0],
                                                                      xi[20_000:, 1]))])
    mx, mz, cxx, cxz, czz = kernels.seed_rule_moments(dx, dz, step)
    mean = steps.mean(axis=0)
    se_mean = steps.std(axis=0, ddof=1) / np.sqrt(n)
    assert abs(mean[0] - mx) < 4 * se_mean[0] and abs(mean[1] - mz) < 4 * se_mean[1]
    cov = np.cov(steps.T)
    # s.e. of a Gaussian sample covariance entry: sqrt((C_ii C_jj + C_ij²) / n)
    for (i, j), c in (((0, 0), cxx), ((0, 1), cxz), ((1, 1), czz)):
        se = np.sqrt((cov[i, i] * cov[j, j] + cov[i, j] ** 2) / n)
        assert abs(cov[i, j] - c) < 4 * se
