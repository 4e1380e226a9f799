"""The LAMMPS DEM driver (mcspot.engine.dem): a tiny real pour and drain, the contact law's
restitution and friction against their closed forms, the reference file, the loader's error.

The [dem] extra is part of the test extra, so CI runs these for real; without it they skip
locally (and fail where CI is set).
"""
import math

import numpy as np
import pytest

from mcspot.engine import dem


def _require_lammps():
    """LAMMPS is part of the test extra: a missing one is a broken install, not a skip."""
    dem.load_lammps()


SILO = dem.DemSilo(width=8.0, thickness=4.0, orifice_width=3.0, orifice_center=0.5,
                   n_grains=250, d_min=0.9, d_max=1.1)
CONST = dem.DemConstants()
DRAIN = 0.15


@pytest.fixture(scope="module")
def poured():
    _require_lammps()
    return dem.pour(SILO, CONST, rng_seed=3)


@pytest.fixture(scope="module")
def drained(poured):
    return dem.drain(SILO, CONST, poured, drain_fraction=DRAIN, sample_interval=0.5)


@pytest.mark.slow
def test_pour_settles_inside_the_box_without_deep_overlaps(poured):
    p = poured
    n = SILO.n_grains
    assert p.positions.shape == (n, 3) and p.diameters.shape == (n,)
    assert np.all(np.isfinite(p.positions))
    assert p.settled and p.ke_per_grain < CONST.ke_tol
    # the column fell: the pour ran past the top grain's free-fall time
    a = CONST.pour_spacing
    layers = math.ceil(n / (math.floor(SILO.width / a) * math.floor(SILO.thickness / a)))
    assert p.sim_time >= math.sqrt(2 * (a / 2 + a * (layers - 1)))
    assert p.diameters.min() >= SILO.d_min and p.diameters.max() <= SILO.d_max
    r, x = p.diameters / 2, p.positions
    tol = 0.01  # the overlap criterion: no grain pokes more than 1 % of d into a wall
    assert np.all(x[:, 0] - r > -SILO.width / 2 - tol)
    assert np.all(x[:, 0] + r < SILO.width / 2 + tol)
    assert np.all(x[:, 1] - r > -tol) and np.all(x[:, 1] + r < SILO.thickness + tol)
    assert np.all(x[:, 2] - r > -tol)
    ov = dem.max_overlaps(x, p.diameters, SILO)
    assert 0 < ov["grain_grain"] < 0.01 and 0 < ov["grain_wall"] < 0.01
    # settled under gravity: the pile is far below the lattice's top and denser than it
    assert x[:, 2].max() < 0.8 * (a / 2 + a * (layers - 1))
    # raining batches: fewer grain-steps than all N grains for every step
    assert 0 < p.grain_steps < p.steps * n


@pytest.mark.slow
def test_drain_removes_grains_only_through_the_slot(drained, poured):
    run = drained
    n = SILO.n_grains
    gone = ~np.isnan(run.removed_time)
    assert gone.sum() == run.drained_count[-1] >= math.ceil(DRAIN * n)
    assert run.drain_fraction == pytest.approx(gone.sum() / n)
    # every removed grain left through the slot: below the bottom, x inside |x - c| < w/2
    rp = run.removed_position[gone]
    assert np.all(rp[:, 2] < CONST.remove_below)
    assert np.all(np.abs(rp[:, 0] - SILO.orifice_center) < SILO.orifice_width / 2)
    assert np.all(np.isnan(run.removed_position[~gone]))
    # no sampled grain is ever below the plates outside the slot
    s = run.samples
    below = s[..., 2] < 0
    assert np.all(np.abs(s[below][:, 0] - SILO.orifice_center) < SILO.orifice_width / 2)
    # a sample is NaN exactly once its grain was removed
    for k, t in enumerate(run.sample_times):
        removed = gone & (run.removed_time <= t + 1e-12)
        assert np.all(np.isnan(s[k, removed])) and np.all(np.isfinite(s[k, ~removed]))
    # the first sample is the packing as the slot opens: the re-settled pour, barely moved
    assert np.max(np.abs(s[0] - poured.positions)) < 0.2
    assert run.samples.shape == (len(run.sample_times), n, 3)
    assert run.sample_times[0] == 0 and np.all(np.diff(run.sample_times) > 0)
    assert run.sample_times[-1] == pytest.approx(run.drained_times[-1])
    assert np.all(run.alive == (~gone).astype(np.int8))


@pytest.mark.slow
def test_drained_count_grows_steadily(drained):
    t, c = drained.drained_times, drained.drained_count
    assert np.all(np.diff(c) >= 0) and np.all(np.diff(t) > 0)
    assert c[0] == 0 and c[-1] > 0
    # flowing, not a single burst: the second half of the drain drained a third or more
    half = c[np.searchsorted(t, t[-1] / 2)]
    assert c[-1] - half >= c[-1] / 3
    rate, se = dem.discharge_rate(drained)
    assert rate > 0 and np.isfinite(se)
    assert drained.grain_steps > 0 and drained.wall_time_s > 0
    assert drained.dt == pytest.approx(CONST.contact_time(SILO.d_min) / 50)


@pytest.mark.slow
def test_reference_file_round_trip(drained, poured, tmp_path):
    path = tmp_path / "ref.h5"
    dem.write_dem_reference(path, drained, poured, command="pytest", sample_every=2)
    p2, r2, attrs = dem.read_dem_reference(path)
    assert attrs["command"] == "pytest"
    assert np.array_equal(p2.positions, poured.positions)
    assert np.array_equal(p2.diameters, poured.diameters)
    keep = list(range(0, len(drained.sample_times), 2))
    if keep[-1] != len(drained.sample_times) - 1:
        keep.append(len(drained.sample_times) - 1)
    assert np.array_equal(r2.sample_times, drained.sample_times[keep])
    np.testing.assert_array_equal(np.isnan(r2.samples), np.isnan(drained.samples[keep]))
    assert np.nanmax(np.abs(r2.samples - drained.samples[keep])) < 1e-5 * 20  # float32
    assert np.array_equal(r2.drained_count, drained.drained_count)
    assert r2.constants["k_t"] == pytest.approx(2 / 7 * CONST.k_n)
    assert r2.silo["n_grains"] == SILO.n_grains
    assert r2.wall_time_s == drained.wall_time_s and p2.time_s == poured.time_s


def _one_grain(x, v, constants, silo):
    """A LAMMPS instance with one grain of diameter 1 at x with velocity v."""
    lmp, dt = dem._setup(silo, constants, np.array([x], float), np.array([1.0]), np.array([1]))
    lmp.command(f"velocity all set {v[0]!r} {v[1]!r} {v[2]!r}")
    return lmp, dt


def _velocity(lmp):
    return np.array(lmp.numpy.extract_atom("v")[0], dtype=float)


@pytest.mark.slow
def test_bounce_off_the_bottom_rebounds_with_the_restitution_coefficient():
    _require_lammps()
    silo = dem.DemSilo(width=10.0, thickness=4.0, orifice_width=2.0, n_grains=1)
    c = dem.DemConstants(gravity=1e-9)  # no gravity to speak of: a free collision
    lmp, dt = _one_grain((0.0, 2.0, 0.51), (0.0, 0.0, -1.0), c, silo)
    try:
        lmp.command(f"run {int(0.2 / dt)}")  # 0.01 to contact, then about 0.019 in contact
        v = _velocity(lmp)
    finally:
        lmp.close()
    # a grain on a wall: m_eff = m, the same e as a grain pair (coeff_restitution)
    assert v[2] == pytest.approx(c.restitution, rel=0.01)


@pytest.mark.slow
def test_a_sliding_sphere_rolls_at_five_sevenths_after_two_sevenths_v0_over_mu_g():
    """Friction on: a sphere launched sliding on the bottom decelerates at mu g until it
    rolls, at t = 2 v0 / (7 mu g), with v = 5/7 v0. A tangential 'stiffness' of 0.29 (a
    ratio read as a stiffness) would leave it sliding far longer."""
    _require_lammps()
    silo = dem.DemSilo(width=40.0, thickness=4.0, orifice_width=2.0, n_grains=1)
    c = dem.DemConstants()
    v0 = 1.0
    lmp, dt = _one_grain((-15.0, 2.0, 0.5 - 1.0 / c.k_n), (v0, 0.0, 0.0), c, silo)
    t_roll = 2 * v0 / (7 * c.mu_wall * c.gravity)
    try:
        lmp.command(f"run {int(0.2 / dt)}")  # settle the small bounce of the normal spring
        v_early = _velocity(lmp)[0]
        lmp.command(f"run {int((0.5 * t_roll - 0.2) / dt)}")
        v_half = _velocity(lmp)[0]
        lmp.command(f"run {int(1.0 * t_roll / dt)}")
        v_end = _velocity(lmp)[0]
    finally:
        lmp.close()
    assert v_early == pytest.approx(v0 - c.mu_wall * 0.2, abs=0.02)
    assert v_half == pytest.approx(v0 - c.mu_wall * 0.5 * t_roll, abs=0.02)
    assert v_end == pytest.approx(5 / 7 * v0, rel=0.02)


def test_beverloo_slot_law_in_grains_per_time():
    silo = dem.DemSilo(width=16, thickness=6, orifice_width=4, n_grains=10, d_min=1, d_max=1)
    # C (phi / (pi/6)) T (w - k)^{3/2} for monodisperse d = 1
    expected = 0.58 * 0.6 / (math.pi / 6) * 6 * 2.5 ** 1.5
    assert dem.beverloo_rate(silo, 0.6) == pytest.approx(expected)
    poly = dem.DemSilo(width=16, thickness=6, orifice_width=4, n_grains=10, d_min=0.9, d_max=1.1)
    mean_v = math.pi / 6 * np.mean((0.9 + 0.2 * (np.arange(100000) + 0.5) / 100000) ** 3)
    assert dem.beverloo_rate(poly, 0.6) == pytest.approx(0.58 * 0.6 / mean_v * 6 * 2.5 ** 1.5,
                                                         rel=1e-8)


def test_initial_lattice_has_no_overlaps_and_follows_the_seed():
    c = dem.DemConstants()
    silo = dem.DemSilo(width=16, thickness=6, orifice_width=4, n_grains=500)
    x1, d1 = dem.initial_lattice(silo, c, np.random.default_rng(5))
    x2, d2 = dem.initial_lattice(silo, c, np.random.default_rng(5))
    assert np.array_equal(x1, x2) and np.array_equal(d1, d2)
    ov = dem.max_overlaps(x1, d1, silo)
    assert ov["grain_grain"] == 0 and ov["grain_wall"] == 0


def test_constants_from_a_stored_run_and_at_another_stiffness():
    stored = CONST.resolved(SILO)
    again = dem.DemConstants.of_run(stored)
    assert again.resolved(SILO) == stored
    softer = dem.DemConstants(k_t=1.0, dt=1e-4).with_stiffness(CONST.k_n / 4)
    # k_t and the time step follow k_n again (a stored run has both resolved)
    assert softer.tangential_stiffness == pytest.approx(2 / 7 * CONST.k_n / 4)
    assert softer.time_step(SILO) == pytest.approx(2 * CONST.time_step(SILO), rel=1e-12)


def test_bad_inputs_name_what_is_wrong():
    with pytest.raises(ValueError, match="orifice_width"):
        dem.DemSilo(width=4, orifice_width=5)
    with pytest.raises(ValueError, match="d_min"):
        dem.DemSilo(d_min=1.2, d_max=1.1)
    with pytest.raises(ValueError, match="leaves the silo"):
        dem.DemSilo(width=8, orifice_width=3, orifice_center=3)
    with pytest.raises(ValueError, match="restitution"):
        dem.DemConstants(restitution=1.5)
    with pytest.raises(ValueError, match="remove_below"):
        dem.DemConstants(remove_below=0.5)
    p = dem.Packing(positions=np.zeros((2, 3)), diameters=np.ones(2), time_s=0, sim_time=0)
    with pytest.raises(ValueError, match="drain_fraction"):
        dem.drain(SILO, CONST, p, drain_fraction=0)


def test_load_lammps_says_which_extra_when_lammps_is_missing(monkeypatch):
    real_import = dem.importlib.import_module

    def no_lammps(name, *args):
        if name == "lammps":
            raise ImportError("No module named 'lammps'")
        return real_import(name, *args)

    monkeypatch.setattr(dem, "_LAMMPS_MODULE", None)
    monkeypatch.setattr(dem.importlib, "import_module", no_lammps)
    monkeypatch.setattr(dem, "_mpich_library", lambda: "libc.so.6")
    with pytest.raises(dem.DemUnavailable) as err:
        dem.load_lammps()
    assert str(err.value) == "the DEM needs the [dem] extra: pip install 'mcspot[dem]'"
    monkeypatch.setattr(dem, "_mpich_library", lambda: None)
    with pytest.raises(dem.DemUnavailable, match=r"pip install 'mcspot\[dem\]'"):
        dem.load_lammps()
