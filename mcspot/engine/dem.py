"""A real DEM of the 3D silo (issue 14, item 4): LAMMPS granular, poured then drained.

The optional extra ``[dem]`` (``pip install 'mcspot[dem]'``) brings the ``lammps`` wheel and the
``mpich`` package whose MPI runtime the wheel links against; :func:`load_lammps` loads that
runtime from the installed mpich distribution (ctypes, RTLD_GLOBAL) before importing lammps, so
a bare ``pytest`` works in a fresh virtual environment.

Units (the spot model's): lengths in the mean grain diameter d, time in sqrt(d/g), gravity 1,
mass in m = the mass of a d = 1 sphere, so the grain density is 6/pi and a grain of diameter D
weighs D**3 (LAMMPS ``units lj``, ``atom_style sphere``, density 6/pi). Stiffnesses are in
m g / d, energies in m g d.

Geometry (docs: the shared spec of issue 14): x in [-W/2, W/2], y in [0, T], flat bottom at
z = 0 with a slot |x - c| < w/2 through the whole thickness, open top. All walls are
frictional granular walls with the grains' own contact law (``fix wall/gran``): the side walls
are planes; the bottom is a plane while pouring and, while draining, the top faces of two
blocks either side of the slot (``fix wall/gran/region`` on the intersection of the two blocks'
outsides), so grains touch the slot's edges as they would a real plate's. Drained grains (centre
below z = ``remove_below``) are deleted, not re-inserted.

Contact law (``pair_style granular``): Hookean normal force k_n delta plus a viscous damping set
by a normal restitution coefficient (``damping coeff_restitution``: eta_n = sqrt(4 m_eff k_n /
(1 + (pi / ln e)**2)), so a binary collision rebounds with e whatever the masses); tangential
``linear_history`` with the tangential stiffness k_t itself (2/7 k_n; NOT a ratio), tangential
damping x_gamma_t times the normal one, Coulomb friction mu. The defaults are those of the DEM
Rycroft et al. (PRE 73, 051306, 2006) calibrated against (Silbert/Landry: k_t = 2/7 k_n,
e = 0.88, i.e. gamma_n = 50 sqrt(g/d) at their k_n, gamma_t = 0, mu = 0.5) except k_n, ten
times softer (2e4 instead of 2e5 m g/d), chosen by the issue's overlap criterion (the largest
overlap under the bottom pressure below 1 % of d, measured on the poured packing by
docs/scripts/dem_validation.py), and the time step, taken from the contact time:
dt = t_contact / steps_per_contact with t_contact the damped Hookean collision time of the two
smallest grains (d_min) and steps_per_contact = 50.

Nothing here prints: :func:`pour` and :func:`drain` report through an optional ``progress``
callback that receives one line of text.
"""
from __future__ import annotations

import ctypes
import dataclasses
import importlib
import importlib.metadata
import math
import os
import tempfile
import time
from dataclasses import dataclass, field

import numpy as np

DEM_EXTRA_MESSAGE = "the DEM needs the [dem] extra: pip install 'mcspot[dem]'"
GRAIN_DENSITY = 6.0 / math.pi  # the d = 1 sphere weighs 1


class DemUnavailable(RuntimeError):
    """LAMMPS (with its GRANULAR package) or the mpich runtime it links against is missing."""


_LAMMPS_MODULE = None


def _mpich_library():
    """The path of libmpi.so.12 inside the installed ``mpich`` distribution (None if absent)."""
    try:
        dist = importlib.metadata.distribution("mpich")
    except importlib.metadata.PackageNotFoundError:
        return None
    found = []
    for f in dist.files or ():
        name = os.path.basename(str(f))
        if name.startswith("libmpi.so"):
            path = os.path.realpath(dist.locate_file(f))
            if os.path.exists(path):
                found.append((name != "libmpi.so.12", len(name), path))
    return min(found)[2] if found else None


def load_lammps():
    """The ``lammps`` module, after loading the MPI runtime it needs (once per process).

    Raises :class:`DemUnavailable` with one line naming the extra when mpich, lammps or
    LAMMPS's GRANULAR package is missing.
    """
    global _LAMMPS_MODULE
    if _LAMMPS_MODULE is not None:
        return _LAMMPS_MODULE
    lib = _mpich_library()
    if lib is None:
        raise DemUnavailable(DEM_EXTRA_MESSAGE)
    try:
        ctypes.CDLL(lib, mode=ctypes.RTLD_GLOBAL)
        module = importlib.import_module("lammps")
    except (ImportError, OSError):
        raise DemUnavailable(DEM_EXTRA_MESSAGE) from None
    _LAMMPS_MODULE = module
    return module


def _new_lammps():
    module = load_lammps()
    try:
        lmp = module.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    except Exception as exc:  # the shared library failed to load
        raise DemUnavailable(f"{DEM_EXTRA_MESSAGE} ({exc})") from None
    if not lmp.has_package("GRANULAR"):
        lmp.close()
        raise DemUnavailable(DEM_EXTRA_MESSAGE + " (this LAMMPS lacks the GRANULAR package)")
    return lmp


# ----------------------------------------------------------------------------------------------
# inputs


@dataclass(frozen=True)
class DemSilo:
    """The rectangular silo and its grains (lengths in d)."""
    width: float = 16.0          # W: x in [-W/2, W/2]
    thickness: float = 6.0       # T: y in [0, T]
    orifice_width: float = 4.0   # w: the slot |x - c| < w/2, through the whole thickness
    orifice_center: float = 0.0  # c
    n_grains: int = 5500         # N
    d_min: float = 0.9           # diameters uniform in [d_min, d_max]
    d_max: float = 1.1

    def __post_init__(self):
        if not (self.width > 0 and self.thickness > 0):
            raise ValueError(f"DemSilo: width and thickness must be > 0, got "
                             f"{self.width}, {self.thickness}")
        if not 0 < self.d_min <= self.d_max:
            raise ValueError(f"DemSilo: need 0 < d_min <= d_max, got {self.d_min}, {self.d_max}")
        if not 0 < self.orifice_width < self.width:
            raise ValueError(f"DemSilo: orifice_width must be in (0, width), got "
                             f"{self.orifice_width}")
        lo, hi = self.orifice_lo, self.orifice_hi
        if lo < -self.width / 2 or hi > self.width / 2:
            raise ValueError(f"DemSilo: the slot [{lo}, {hi}] leaves the silo's bottom "
                             f"[{-self.width / 2}, {self.width / 2}]")
        if self.thickness < self.d_max or self.width < 2 * self.d_max:
            raise ValueError("DemSilo: the silo must be wider and thicker than a grain")
        if int(self.n_grains) != self.n_grains or self.n_grains < 1:
            raise ValueError(f"DemSilo: n_grains must be a positive integer, got "
                             f"{self.n_grains}")

    @property
    def orifice_lo(self):
        return self.orifice_center - self.orifice_width / 2

    @property
    def orifice_hi(self):
        return self.orifice_center + self.orifice_width / 2


@dataclass(frozen=True)
class DemConstants:
    """Contact law, time step and run controls (units: d, sqrt(d/g), m = mass of a d = 1
    sphere; see the module's docstring)."""
    k_n: float = 2.0e4             # normal stiffness, m g / d
    k_t: float | None = None       # tangential stiffness itself (None: 2/7 k_n)
    restitution: float = 0.88      # normal restitution coefficient e (sets the damping)
    x_gamma_t: float = 0.0         # tangential damping / normal damping (Rycroft: gamma_t = 0)
    mu: float = 0.5                # grain-grain Coulomb friction
    mu_wall: float = 0.5           # grain-wall Coulomb friction (all walls and the bottom)
    dt: float | None = None        # time step (None: t_contact / steps_per_contact)
    steps_per_contact: float = 50.0
    gravity: float = 1.0
    skin: float = 0.3              # neighbour-list skin, d
    # pour: grains on a loose simple-cubic lattice of spacing pour_spacing, each displaced by
    # a uniform jitter of up to +-(pour_spacing - d_max)/2 per axis (no initial overlaps),
    # diameters uniform in [d_min, d_max], all at rest, rained in batches of
    # pour_batch_layers lattice layers, each placed pour_gap above the pile (see pour).
    # Settled: the kinetic energy (translational + rotational) per grain below ke_tol (m g d)
    # at two checks settle_check apart, after at least the last batch's fall time;
    # pour_max_time caps the final settling (Packing.settled says which).
    pour_spacing: float = 1.15
    pour_batch_layers: int = 4
    pour_gap: float = 0.5
    ke_tol: float = 1.0e-4
    settle_check: float = 0.5
    pour_max_time: float = 400.0
    # drain: before the slot opens, the packing is read in at rest (contact histories are not
    # carried) and re-settled with the bottom closed by the same criterion (at least
    # resettle_min_time, at most resettle_max_time; not part of the drain's wall time). Then
    # the slot opens at time 0; grains whose centre falls below remove_below are deleted every
    # remove_interval; drain_max_time caps the drain (e.g. a jammed orifice).
    resettle_min_time: float = 0.5
    resettle_max_time: float = 20.0
    remove_below: float = -1.0
    remove_interval: float = 0.1
    drain_max_time: float = 2000.0

    def __post_init__(self):
        for name in ("k_n", "steps_per_contact", "gravity", "pour_spacing", "ke_tol",
                     "settle_check", "remove_interval"):
            if not getattr(self, name) > 0:
                raise ValueError(f"DemConstants: {name} must be > 0, got {getattr(self, name)}")
        if int(self.pour_batch_layers) != self.pour_batch_layers or self.pour_batch_layers < 1:
            raise ValueError(f"DemConstants: pour_batch_layers must be a positive integer, got "
                             f"{self.pour_batch_layers}")
        if self.pour_gap < 0:
            raise ValueError(f"DemConstants: pour_gap must be >= 0, got {self.pour_gap}")
        if self.k_t is not None and not self.k_t >= 0:
            raise ValueError(f"DemConstants: k_t must be >= 0, got {self.k_t}")
        if self.dt is not None and not self.dt > 0:
            raise ValueError(f"DemConstants: dt must be > 0, got {self.dt}")
        if not 0 < self.restitution < 1:
            raise ValueError(f"DemConstants: restitution must be in (0, 1), got "
                             f"{self.restitution}")
        if self.mu < 0 or self.mu_wall < 0 or self.x_gamma_t < 0:
            raise ValueError("DemConstants: mu, mu_wall and x_gamma_t must be >= 0")
        if not self.remove_below < 0:
            raise ValueError(f"DemConstants: remove_below must be below the bottom (< 0), got "
                             f"{self.remove_below}")

    @property
    def tangential_stiffness(self):
        return 2.0 / 7.0 * self.k_n if self.k_t is None else self.k_t

    def contact_time(self, d):
        """The damped Hookean collision time of two grains of diameter d (sqrt(d/g))."""
        m_eff = 0.5 * d ** 3
        omega0 = math.sqrt(self.k_n / m_eff)
        ln_e = math.log(self.restitution)
        return math.pi * math.sqrt(1.0 + (ln_e / math.pi) ** 2) / omega0

    def time_step(self, silo: DemSilo):
        return self.dt if self.dt is not None else (self.contact_time(silo.d_min)
                                                    / self.steps_per_contact)

    @classmethod
    def of_run(cls, stored: dict) -> "DemConstants":
        """The constants a run stored (``resolved``'s dict, e.g. a reference file's
        ``constants``), the derived entries dropped."""
        return cls(**{k: v for k, v in stored.items() if k in cls.__dataclass_fields__})

    def with_stiffness(self, k_n: float) -> "DemConstants":
        """These constants at normal stiffness k_n, with k_t = 2/7 k_n and the time step
        t_contact / steps_per_contact following it."""
        return dataclasses.replace(self, k_n=k_n, k_t=None, dt=None)

    def resolved(self, silo: DemSilo) -> dict:
        """The constants as used (k_t and dt resolved), for result files."""
        out = dataclasses.asdict(self)
        out["k_t"] = self.tangential_stiffness
        out["dt"] = self.time_step(silo)
        out["t_contact_dmin"] = self.contact_time(silo.d_min)
        out["grain_density"] = GRAIN_DENSITY
        return out


# ----------------------------------------------------------------------------------------------
# outputs


@dataclass
class Packing:
    """A poured packing (ids are index + 1)."""
    positions: np.ndarray        # (N, 3) float64
    diameters: np.ndarray        # (N,) float64
    time_s: float                # wall time of the pour
    sim_time: float              # simulated time of the pour, sqrt(d/g)
    ke_per_grain: float = float("nan")   # at the end (m g d, translational + rotational)
    settled: bool = True
    steps: int = 0
    grain_steps: int = 0
    seed: int | None = None


@dataclass
class DemRun:
    """A drain. Sample s holds every grain's position at sample_times[s] (time since the slot
    opened), NaN once the grain is drained."""
    diameters: np.ndarray        # (N,) float64
    ids: np.ndarray              # (N,) int64, LAMMPS ids (index + 1)
    samples: np.ndarray          # (S, N, 3) float64, NaN after removal
    sample_times: np.ndarray     # (S,) sqrt(d/g)
    drained_times: np.ndarray    # (K,) the removal checks' times
    drained_count: np.ndarray    # (K,) grains drained by then
    removed_time: np.ndarray     # (N,) when each grain was deleted (NaN: never)
    removed_position: np.ndarray  # (N, 3) its position then (below remove_below), NaN: never
    wall_time_s: float           # wall time of the drain alone (not the re-settle)
    resettle_time_s: float       # wall time of the re-settle before the slot opened
    resettle_sim_time: float
    grain_steps: int             # sum over drain steps of grains present
    steps: int
    dt: float
    drain_fraction: float        # reached
    target_fraction: float
    constants: dict              # DemConstants.resolved
    silo: dict                   # dataclasses.asdict(DemSilo)
    extra: dict = field(default_factory=dict)

    @property
    def alive(self):
        """(N,) int8: 1 if the grain is still in the silo at the end."""
        return np.isnan(self.removed_time).astype(np.int8)


# ----------------------------------------------------------------------------------------------
# LAMMPS set-up


def _model(constants: DemConstants, mu):
    kn, kt = constants.k_n, constants.tangential_stiffness
    return (f"hooke {kn!r} {constants.restitution!r} damping coeff_restitution "
            f"tangential linear_history {kt!r} {constants.x_gamma_t!r} {mu!r}")


def _write_data(path, silo, positions, diameters, ids):
    ztop = max(float(np.max(positions[:, 2] + diameters / 2)) + 2.0, 2.0)
    pad = 1.0 + silo.d_max
    with open(path, "w") as f:
        f.write("mcspot DEM silo\n\n")
        f.write(f"{len(ids)} atoms\n1 atom types\n\n")
        f.write(f"{-silo.width / 2 - pad!r} {silo.width / 2 + pad!r} xlo xhi\n")
        f.write(f"{-pad!r} {silo.thickness + pad!r} ylo yhi\n")
        f.write(f"{-pad!r} {ztop!r} zlo zhi\n\nAtoms # sphere\n\n")
        for i, d, p in zip(ids, diameters, positions):
            f.write(f"{int(i)} 1 {float(d)!r} {GRAIN_DENSITY!r} "
                    f"{float(p[0])!r} {float(p[1])!r} {float(p[2])!r}\n")


def _setup(silo, constants, positions, diameters, ids):
    """A LAMMPS instance holding the grains at rest in the silo, its bottom closed (the plane
    z = 0, fix ``bottom``)."""
    lmp = _new_lammps()
    dt = constants.time_step(silo)
    model = _model(constants, constants.mu)
    wall = _model(constants, constants.mu_wall)
    W, T = silo.width, silo.thickness
    with tempfile.TemporaryDirectory(prefix="mcspot_dem_") as tmp:
        data = os.path.join(tmp, "grains.data")
        _write_data(data, silo, positions, diameters, ids)
        lmp.commands_string(f"""
units lj
atom_style sphere
dimension 3
boundary f f m
atom_modify map array
comm_modify vel yes
read_data {data}
""")
    lmp.commands_string(f"""
pair_style granular
pair_coeff * * {model}
neighbor {constants.skin!r} bin
neigh_modify delay 0 every 1 check yes
timestep {dt!r}
fix gravity all gravity {constants.gravity!r} vector 0 0 -1
fix integrate all nve/sphere
fix wallx all wall/gran granular {wall} xplane {-W / 2!r} {W / 2!r}
fix wally all wall/gran granular {wall} yplane 0.0 {T!r}
compute ke all ke
compute kerot all erotate/sphere
thermo 0
""")
    lmp.command(f"fix bottom all wall/gran granular {wall} zplane 0.0 NULL")
    return lmp, dt


def _open_slot(lmp, silo, constants):
    """Replace the closed bottom by two plates either side of the slot: the top faces (and
    the slot's edges) of two blocks, as the intersection of their outsides."""
    big = 2.0 + silo.d_max
    W, T = silo.width, silo.thickness
    wall = _model(constants, constants.mu_wall)
    yz = f"{-big!r} {T + big!r} {-big!r} 0.0 side out units box"
    lmp.commands_string(f"""
unfix bottom
region plate_left block {-W / 2 - big!r} {silo.orifice_lo!r} {yz}
region plate_right block {silo.orifice_hi!r} {W / 2 + big!r} {yz}
region above_plates intersect 2 plate_left plate_right
fix bottom all wall/gran/region granular {wall} region above_plates
""")


def _state(lmp):
    """ids (n,), positions (n, 3) copies, in LAMMPS's local order."""
    n = lmp.extract_setting("nlocal")
    ids = np.array(lmp.numpy.extract_atom("id")[:n], dtype=np.int64)
    x = np.array(lmp.numpy.extract_atom("x")[:n], dtype=np.float64)
    return ids, x


def _kinetic_per_grain(lmp):
    n = lmp.get_natoms()
    if n == 0:
        return 0.0
    return (lmp.extract_compute("ke", 0, 0) + lmp.extract_compute("kerot", 0, 0)) / n


class _Runner:
    """Runs LAMMPS in chunks, counting steps and grain-steps."""

    def __init__(self, lmp):
        self.lmp = lmp
        self.steps = 0
        self.grain_steps = 0
        self._fresh = True

    def run(self, nsteps):
        n = self.lmp.get_natoms()
        self.lmp.command(f"run {int(nsteps)} pre {'yes' if self._fresh else 'no'} post no")
        self._fresh = False
        self.steps += int(nsteps)
        self.grain_steps += int(nsteps) * int(n)

    def changed(self):
        self._fresh = True


def _settle(runner, dt, constants, min_time, max_time, stage, progress, t0_wall):
    """Run until the kinetic energy per grain is below ke_tol at two consecutive checks after
    min_time. Returns (sim_time, ke_per_grain, settled)."""
    chunk = max(1, round(constants.settle_check / dt))
    t, below, ke = 0.0, 0, float("nan")
    while True:
        runner.run(chunk)
        t += chunk * dt
        ke = _kinetic_per_grain(runner.lmp)
        below = below + 1 if ke < constants.ke_tol else 0
        if progress is not None:
            progress(f"{stage}: t = {t:.1f} sqrt(d/g), kinetic energy per grain "
                     f"{ke:.3g} m g d, {time.perf_counter() - t0_wall:.1f} s")
        if t >= min_time and below >= 2:
            return t, ke, True
        if t >= max_time:
            return t, ke, False


def initial_lattice(silo: DemSilo, constants: DemConstants, rng: np.random.Generator):
    """The pour's starting positions (N, 3) and diameters (N,): a simple-cubic lattice of
    spacing a = pour_spacing filling the silo's cross-section from z = a/2 up, each site
    jittered uniformly by up to +-(a - d_max)/2 per axis; diameters uniform in
    [d_min, d_max]."""
    a = constants.pour_spacing
    if a <= silo.d_max:
        raise ValueError(f"DemConstants: pour_spacing ({a}) must exceed d_max ({silo.d_max})")
    nx = int(math.floor(silo.width / a))
    ny = int(math.floor(silo.thickness / a))
    if nx < 1 or ny < 1:
        raise ValueError("DemSilo: the silo is narrower than one lattice site")
    n = int(silo.n_grains)
    layers = -(-n // (nx * ny))
    x0 = -silo.width / 2 + (silo.width - nx * a) / 2 + a / 2
    y0 = (silo.thickness - ny * a) / 2 + a / 2
    k, j, i = np.meshgrid(np.arange(layers), np.arange(ny), np.arange(nx), indexing="ij")
    sites = np.stack([x0 + a * i.ravel(), y0 + a * j.ravel(), a / 2 + a * k.ravel()], axis=1)
    sites = sites[:n]
    jitter = (a - silo.d_max) / 2
    positions = sites + rng.uniform(-jitter, jitter, size=sites.shape)
    diameters = rng.uniform(silo.d_min, silo.d_max, size=n)
    return positions, diameters


def _add_grains(lmp, positions, diameters, ids):
    """Create grains (at rest) in a running LAMMPS instance and give them their sizes."""
    n = len(ids)
    lmp.create_atoms(n, [int(i) for i in ids], [1] * n,
                     [float(v) for v in np.asarray(positions, dtype=np.float64).ravel()],
                     shrinkexceed=True)
    nlocal = lmp.extract_setting("nlocal")
    got = np.array(lmp.numpy.extract_atom("id")[:nlocal], dtype=np.int64)
    radius = lmp.numpy.extract_atom("radius")
    rmass = lmp.numpy.extract_atom("rmass")
    lookup = {int(i): k for k, i in enumerate(ids)}
    placed = 0
    for local, i in enumerate(got):
        k = lookup.get(int(i))
        if k is not None:
            radius[local] = 0.5 * diameters[k]
            rmass[local] = GRAIN_DENSITY * math.pi / 6 * diameters[k] ** 3
            placed += 1
    if placed != n:
        raise RuntimeError(f"pour: LAMMPS created {placed} of {n} grains")


def pour(silo: DemSilo, constants: DemConstants = DemConstants(), rng_seed: int = 0,
         progress=None) -> Packing:
    """Pour N grains into the closed silo in batches and let them settle.

    The grains' lattice (:func:`initial_lattice`) is cut into batches of pour_batch_layers
    layers; the first batch starts on the bottom, each next one is placed (at rest) with its
    lowest sites pour_gap above the pile's highest grain top once the batch before it has had
    time to fall (sqrt(2 (pour_gap + batch height) / g) + 0.5). Raining batches, not one tall
    column: a column of all N grains falls as a block and its compaction front wedges the
    packing between the frictional walls with locked-in contact forces many times the weight
    above them (measured: 47 contacts above 1 % of d at mid-height in the 5500-grain silo).
    After the last batch the packing settles by the kinetic-energy criterion (DemConstants).
    """
    rng = np.random.default_rng(rng_seed)
    positions, diameters = initial_lattice(silo, constants, rng)
    n = len(diameters)
    ids = np.arange(1, n + 1)
    a = constants.pour_spacing
    per_layer = int(math.floor(silo.width / a)) * int(math.floor(silo.thickness / a))
    per_batch = per_layer * constants.pour_batch_layers
    batch_height = a * constants.pour_batch_layers
    t_wait = math.sqrt(2.0 * (constants.pour_gap + batch_height) / constants.gravity) + 0.5
    t0 = time.perf_counter()
    first = slice(0, min(per_batch, n))
    lmp, dt = _setup(silo, constants, positions[first], diameters[first], ids[first])
    try:
        runner = _Runner(lmp)
        sim = 0.0
        wait = max(1, round(t_wait / dt))
        for start in range(per_batch, n, per_batch):
            runner.run(wait)
            sim += wait * dt
            nlocal = lmp.extract_setting("nlocal")
            z = np.array(lmp.numpy.extract_atom("x")[:nlocal, 2])
            rad = np.array(lmp.numpy.extract_atom("radius")[:nlocal])
            top = float(np.max(z + rad))
            b = slice(start, min(start + per_batch, n))
            layer0 = a / 2 + a * (start // per_layer)
            shifted = positions[b].copy()
            shifted[:, 2] += top + constants.pour_gap + a / 2 - layer0
            _add_grains(lmp, shifted, diameters[b], ids[b])
            runner.changed()
            if progress is not None:
                progress(f"pour: t = {sim:.1f} sqrt(d/g), {b.stop} of {n} grains in, pile top "
                         f"{top:.1f}, {time.perf_counter() - t0:.1f} s")
        settle_time, ke, settled = _settle(runner, dt, constants, t_wait,
                                           constants.pour_max_time, "pour", progress, t0)
        sim += settle_time
        got_ids, x = _state(lmp)
    finally:
        lmp.close()
    if len(got_ids) != n:
        raise RuntimeError(f"pour: LAMMPS lost grains ({len(got_ids)} of {n} left)")
    out = np.empty((n, 3))
    out[got_ids - 1] = x
    return Packing(positions=out, diameters=diameters, time_s=time.perf_counter() - t0,
                   sim_time=sim, ke_per_grain=ke, settled=settled, steps=runner.steps,
                   grain_steps=runner.grain_steps, seed=rng_seed)


def drain(silo: DemSilo, constants: DemConstants, packing: Packing, drain_fraction: float = 0.25,
          sample_interval: float = 0.5, progress=None) -> DemRun:
    """Open the slot under a packing and drain it until drain_fraction of its grains are out.

    The packing is read in at rest and re-settled with the bottom closed (contact histories
    are not carried over; not timed as the drain), then the bottom becomes two plates either
    side of the slot at time 0. Grains below remove_below are deleted every remove_interval;
    positions are sampled every sample_interval from time 0 (the first sample is the packing
    as the slot opens).
    """
    if not 0 < drain_fraction <= 1:
        raise ValueError(f"drain: drain_fraction must be in (0, 1], got {drain_fraction}")
    if not sample_interval > 0:
        raise ValueError(f"drain: sample_interval must be > 0, got {sample_interval}")
    positions = np.asarray(packing.positions, dtype=np.float64)
    diameters = np.asarray(packing.diameters, dtype=np.float64)
    n = len(diameters)
    if positions.shape != (n, 3):
        raise ValueError(f"drain: positions must be (N, 3) for N = {n} diameters, got "
                         f"{positions.shape}")
    ids = np.arange(1, n + 1)
    dt = constants.time_step(silo)
    t0 = time.perf_counter()

    # re-settle with the bottom closed, then swap the bottom for the two plates
    lmp, dt = _setup(silo, constants, positions, diameters, ids)
    try:
        runner = _Runner(lmp)
        resettle_sim, _, _ = _settle(runner, dt, constants, constants.resettle_min_time,
                                     constants.resettle_max_time, "re-settle", progress, t0)
        resettle_wall = time.perf_counter() - t0
        _open_slot(lmp, silo, constants)
        runner.changed()
        steps0, grain_steps0 = runner.steps, runner.grain_steps
        t1 = time.perf_counter()

        removed_time = np.full(n, np.nan)
        removed_pos = np.full((n, 3), np.nan)
        chunk = max(1, round(constants.remove_interval / dt))
        sample_every = max(1, round(sample_interval / (chunk * dt)))
        target = int(math.ceil(drain_fraction * n - 1e-9))
        samples, sample_times, d_times, d_count = [], [], [0.0], [0]

        def take_sample(t):
            got, x = _state(lmp)
            s = np.full((n, 3), np.nan)
            s[got - 1] = x
            samples.append(s)
            sample_times.append(t)

        take_sample(0.0)
        k, drained = 0, 0
        while drained < target:
            runner.run(chunk)
            k += 1
            t = k * chunk * dt
            got, x = _state(lmp)
            gone = x[:, 2] < constants.remove_below
            if np.any(gone):
                gid = got[gone]
                removed_time[gid - 1] = t
                removed_pos[gid - 1] = x[gone]
                lmp.command("group drained id " + " ".join(str(int(i)) for i in gid))
                lmp.command("delete_atoms group drained compress no")
                lmp.command("group drained delete")
                runner.changed()
                drained += int(gone.sum())
            d_times.append(t)
            d_count.append(drained)
            if k % sample_every == 0:
                take_sample(t)
                if progress is not None:
                    progress(f"drain: t = {t:.1f} sqrt(d/g), {drained} of {target} grains out, "
                             f"{time.perf_counter() - t1:.1f} s")
            if t >= constants.drain_max_time:
                break
        if sample_times[-1] != d_times[-1]:
            take_sample(d_times[-1])
        wall_drain = time.perf_counter() - t1
    finally:
        lmp.close()
    return DemRun(diameters=diameters, ids=ids, samples=np.stack(samples),
                  sample_times=np.array(sample_times), drained_times=np.array(d_times),
                  drained_count=np.array(d_count, dtype=np.int64), removed_time=removed_time,
                  removed_position=removed_pos, wall_time_s=wall_drain,
                  resettle_time_s=resettle_wall, resettle_sim_time=resettle_sim,
                  grain_steps=runner.grain_steps - grain_steps0,
                  steps=runner.steps - steps0, dt=dt, drain_fraction=drained / n,
                  target_fraction=drain_fraction, constants=constants.resolved(silo),
                  silo=dataclasses.asdict(silo))


# ----------------------------------------------------------------------------------------------
# measurements on a packing or a drain


def max_overlaps(positions, diameters, silo: DemSilo, closed_bottom=True):
    """The largest grain-grain and grain-wall overlaps (d) of a packing, and where.

    Returns a dict: grain_grain, grain_wall (side walls and the bottom; the bottom counts
    outside the slot only unless closed_bottom), and z_grain_grain, z_grain_wall (the height
    of the worst contact's grain centre(s))."""
    from scipy.spatial import cKDTree
    x = np.asarray(positions, dtype=np.float64)
    r = 0.5 * np.asarray(diameters, dtype=np.float64)
    tree = cKDTree(x)
    pairs = tree.query_pairs(2 * float(r.max()), output_type="ndarray")
    gg, zgg = 0.0, float("nan")
    if len(pairs):
        i, j = pairs[:, 0], pairs[:, 1]
        ov = r[i] + r[j] - np.linalg.norm(x[i] - x[j], axis=1)
        m = int(np.argmax(ov))
        if ov[m] > 0:
            gg, zgg = float(ov[m]), float(0.5 * (x[i[m], 2] + x[j[m], 2]))
    W, T = silo.width, silo.thickness
    bottom = r - x[:, 2]
    if not closed_bottom:
        in_slot = (x[:, 0] > silo.orifice_lo) & (x[:, 0] < silo.orifice_hi)
        bottom = np.where(in_slot, -np.inf, bottom)
    walls = np.stack([r - (x[:, 0] + W / 2), r - (W / 2 - x[:, 0]), r - x[:, 1],
                      r - (T - x[:, 1]), bottom], axis=1).max(axis=1)
    m = int(np.argmax(walls))
    gw = max(float(walls[m]), 0.0)
    return {"grain_grain": gg, "z_grain_grain": zgg, "grain_wall": gw,
            "z_grain_wall": float(x[m, 2]) if gw > 0 else float("nan")}


def discharge_rate(run: DemRun, skip_fraction: float = 0.2):
    """The steady discharge rate (grains per sqrt(d/g)) and its standard error: a straight-line
    fit to drained count against time over the drained counts from skip_fraction of the final
    count on (the start-up transient left out); the error is the standard error of the mean
    of the rates in 10 consecutive equal-time blocks of that stretch (batch means, so the
    correlation of the count along the run does not shrink it)."""
    t = np.asarray(run.drained_times, dtype=np.float64)
    c = np.asarray(run.drained_count, dtype=np.float64)
    if c[-1] < 10:
        raise ValueError("discharge_rate: fewer than 10 grains drained")
    use = c >= skip_fraction * c[-1]
    t, c = t[use], c[use]
    A = np.stack([t, np.ones_like(t)], axis=1)
    (rate, _), *_ = np.linalg.lstsq(A, c, rcond=None)
    # the removal checks are equally spaced in time: equal-length index blocks
    blocks = np.array_split(np.arange(len(t)), 10)
    rates = [(c[b[-1]] - c[b[0]]) / (t[b[-1]] - t[b[0]]) for b in blocks if len(b) > 1]
    sem = float(np.std(rates, ddof=1) / math.sqrt(len(rates))) if len(rates) > 1 else float("nan")
    return float(rate), sem


def beverloo_rate(silo: DemSilo, phi_bulk: float, C: float = 0.58, k: float = 1.5,
                  length=None, mean_grain_volume=None):
    """Beverloo's law for a slot, in grains per sqrt(d/g):
    W = C rho_b sqrt(g) L (w - k d)^{3/2} (mass per time) with rho_b = phi rho_grain, divided
    by the mean grain mass, i.e. C (phi / <V>) L (w - k)^{3/2} in these units; L = the slot's
    length (default the thickness T); <V> the mean grain volume (default that of diameters
    uniform in [d_min, d_max]: pi/6 (d_max^4 - d_min^4) / (4 (d_max - d_min)))."""
    L = silo.thickness if length is None else length
    if mean_grain_volume is None:
        a, b = silo.d_min, silo.d_max
        mean_grain_volume = (math.pi / 6 * (b ** 4 - a ** 4) / (4 * (b - a)) if b > a
                             else math.pi / 6 * a ** 3)
    return C * phi_bulk / mean_grain_volume * L * max(silo.orifice_width - k, 0.0) ** 1.5


# ----------------------------------------------------------------------------------------------
# the reference file


def write_dem_reference(path, run: DemRun, packing: Packing, command: str = "",
                        sample_every: int = 1, extra_attrs=None):
    """Write a DEM run's reduced result to HDF5 (temporary file, then rename).

    Layout: attrs command, units, mcspot version, silo_* and constants_* (resolved), the
    packing's and the drain's wall and simulated times, grain-steps;
    /packing/{position (N,3) f8, diameter (N,) f8}; /drain/{position (S,N,3) f4 (NaN once
    drained), time (S,), drained_time (K,), drained_count (K,), removed_time (N,),
    removed_position (N,3) f4, diameter (N,), id (N,)}. sample_every keeps every k-th sample
    (the first and the last always).
    """
    import h5py
    from mcspot._version import __version__ as version
    keep = np.arange(0, len(run.sample_times), max(1, int(sample_every)))
    if keep[-1] != len(run.sample_times) - 1:
        keep = np.append(keep, len(run.sample_times) - 1)
    tmp = f"{path}.tmp{os.getpid()}"
    comp = {"compression": "gzip", "compression_opts": 6, "shuffle": True}
    with h5py.File(tmp, "w") as f:
        f.attrs["command"] = command
        f.attrs["mcspot_version"] = version
        f.attrs["units"] = ("lengths in the mean diameter d, times in sqrt(d/g), masses in the "
                            "mass of a d = 1 sphere (grain density 6/pi)")
        for key, value in run.silo.items():
            f.attrs[f"silo_{key}"] = value
        for key, value in run.constants.items():
            if value is not None:
                f.attrs[f"constants_{key}"] = value
        f.attrs["pour_wall_time_s"] = packing.time_s
        f.attrs["pour_sim_time"] = packing.sim_time
        f.attrs["pour_steps"] = packing.steps
        f.attrs["pour_grain_steps"] = packing.grain_steps
        f.attrs["pour_ke_per_grain"] = packing.ke_per_grain
        f.attrs["pour_settled"] = bool(packing.settled)
        f.attrs["pour_seed"] = -1 if packing.seed is None else int(packing.seed)
        f.attrs["drain_wall_time_s"] = run.wall_time_s
        f.attrs["resettle_wall_time_s"] = run.resettle_time_s
        f.attrs["resettle_sim_time"] = run.resettle_sim_time
        f.attrs["drain_steps"] = run.steps
        f.attrs["drain_grain_steps"] = run.grain_steps
        f.attrs["drain_dt"] = run.dt
        f.attrs["drain_fraction"] = run.drain_fraction
        f.attrs["drain_target_fraction"] = run.target_fraction
        for key, value in (extra_attrs or {}).items():
            f.attrs[key] = value
        g = f.create_group("packing")
        g.create_dataset("position", data=np.asarray(packing.positions, dtype=np.float64), **comp)
        g.create_dataset("diameter", data=np.asarray(packing.diameters, dtype=np.float64))
        g = f.create_group("drain")
        g.create_dataset("position", data=run.samples[keep].astype(np.float32),
                         chunks=(1, len(run.ids), 3), **comp)
        g.create_dataset("time", data=run.sample_times[keep])
        g.create_dataset("drained_time", data=run.drained_times)
        g.create_dataset("drained_count", data=run.drained_count)
        g.create_dataset("removed_time", data=run.removed_time)
        g.create_dataset("removed_position", data=run.removed_position.astype(np.float32))
        g.create_dataset("diameter", data=run.diameters)
        g.create_dataset("id", data=run.ids)
    os.replace(tmp, path)


def read_dem_reference(path):
    """(Packing, DemRun, attrs) from a file written by write_dem_reference (the drain's
    positions come back as float64, NaN once drained)."""
    import h5py
    with h5py.File(path, "r") as f:
        a = dict(f.attrs)
        packing = Packing(positions=f["packing/position"][...],
                          diameters=f["packing/diameter"][...],
                          time_s=float(a["pour_wall_time_s"]), sim_time=float(a["pour_sim_time"]),
                          ke_per_grain=float(a["pour_ke_per_grain"]),
                          settled=bool(a["pour_settled"]), steps=int(a["pour_steps"]),
                          grain_steps=int(a["pour_grain_steps"]),
                          seed=None if int(a["pour_seed"]) < 0 else int(a["pour_seed"]))
        g = f["drain"]
        silo = {k[5:]: v.item() if hasattr(v, "item") else v
                for k, v in a.items() if k.startswith("silo_")}
        constants = {k[10:]: v.item() if hasattr(v, "item") else v
                     for k, v in a.items() if k.startswith("constants_")}
        run = DemRun(diameters=g["diameter"][...], ids=g["id"][...],
                     samples=g["position"][...].astype(np.float64), sample_times=g["time"][...],
                     drained_times=g["drained_time"][...], drained_count=g["drained_count"][...],
                     removed_time=g["removed_time"][...],
                     removed_position=g["removed_position"][...].astype(np.float64),
                     wall_time_s=float(a["drain_wall_time_s"]),
                     resettle_time_s=float(a["resettle_wall_time_s"]),
                     resettle_sim_time=float(a["resettle_sim_time"]),
                     grain_steps=int(a["drain_grain_steps"]), steps=int(a["drain_steps"]),
                     dt=float(a["drain_dt"]), drain_fraction=float(a["drain_fraction"]),
                     target_fraction=float(a["drain_target_fraction"]), constants=constants,
                     silo=silo)
    return packing, run, a
