"""Every run file, at its smoke settings (``mcspot run --quick``): the run succeeds, every
figure it says it wrote exists and shows something, and its datasets are pinned.

The checksums were taken before the package was reorganised into layers (issue "One
geometry, one place"): the same settings and seed must give the same result file, every
dataset and every attribute bit for bit, but for the time stamp and the timings. A change
that alters results on purpose re-takes them and says why in its commit. Re-taken since:
the split-bottom files (velocity_z's description and /analysis drain_velocity, issue
"Honest fields" item 3; every dataset unchanged), and split_bottom_inner.toml added; the
linear-cell files (the new [linear] drift key in the stored configuration, and the
continuum's centre-plane slope /analysis slope_continuum, issue 12 item 4; every dataset
unchanged), and linear_split_bottom_normalised.toml added; the silo and linear-cell files
(issue 12 item 1: the face-crossing tally's /faces fields; the linear cell's velocity_x and
velocity_z are now the means of their faces; the silo's fields and every other dataset
unchanged); the Couette and split-bottom files (issue 12 item 1: velocity_r, and the
split-bottom cell's velocity_z, from face crossings; the face fields added under /faces);
the split-bottom files again for the closed variant's settings in their stored configuration ([geometry]
vertical_flux, [closed]; issue 12 item 3), and split_bottom_closed.toml added; every file
once more when these landed together (schema 2; the silo's tally off by default
([flow] face_tally) and its smoke run of 6 realizations x 10000 spots); the Couette and
split-bottom files for the birth-death spots' settings in their stored configuration
([fluidity], [compare] exclude_split; issue 13; every dataset unchanged), and
couette_fluidity.toml and split_bottom_fluidity.toml added; the three silo files for the
Mohr-Coulomb drift's settings in their stored configuration ([flow] drift, [material]
friction_angle, wall_friction_angle, state; issue 15; only the config_json attribute
changed, every dataset and every other attribute unchanged); silo3d.toml and
silo3d_small.toml added (issue 14); hopper.toml and hopper_slipline.toml added (issue 15;
hopper_slipline.toml re-pinned when the wedge solver took the box solver's cross-diffusion
stencil: its continuum moved by at most 5e-14 relative, the Monte Carlo not at all);
silo_disks.toml added (issue 14, the 2D silo with grains; the 3D silo's files unchanged by
its planar setting); the three grain files when the final packing's bulk came to end below
the lowest column top instead of the highest grain (only the bulk statistics changed: the
/analysis and /run attributes of the bulk fraction, g(r)'s peak, the contact number and the
hexatic order); and again for [relaxation] mobile in their stored configuration (only the
config_json attribute changed); fourteen files
(couette_fluidity, hopper, hopper_slipline, linear_split_bottom_normalised, silo,
silo_tracers, silo_tracers_scale, silo3d, silo3d_small, silo_disks and the four
split_bottom files other than split_bottom_closed) when the runs came to be made with
OpenBLAS's Haswell kernels (below; they had been
taken on a machine whose OpenBLAS chose its SkylakeX kernels, which round differently from
the Haswell and Zen kernels: the continuum at 1e-14 relative, and through it the analysis
attributes and, where the walk reads a solved quantity, the fields at the same level; the
NGF Newton iteration's undamping, committed with it, moved none of them);
and the three grain files when [relaxation] mobile = "shell_first" became the default
(issue 14: the moved ball held while its shell relaxes, then one iteration for all; every
grain dataset moves).

OpenBLAS picks its kernels by the CPU it finds, and its kernels round differently, so the
quick runs force one set (``OPENBLAS_CORETYPE=Haswell``: any x86-64 CPU with AVX2 runs
them) and a pin holds on every such machine. Re-take a pin the same way:
``OPENBLAS_CORETYPE=Haswell mcspot run runs/X.toml --quick -q --workers 1 -o f.h5``, then
``result_digest("f.h5")``.
"""
from __future__ import annotations

import glob
import hashlib
import os
import re
from concurrent.futures import ThreadPoolExecutor

import h5py
import numpy as np
import pytest
from matplotlib import image

PINNED = {
    "silo.toml": "c18316eda9843f03085da378e5c9d833027d4e4f3519e713890cf6861043df42",
    "silo_tracers.toml": "a9bf160f36ccc859afac28f7b7471c54f30f1e576633765b1167adfd46934fe6",
    "silo_tracers_scale.toml": "614cf57ca7b521a49dfbab8c5af946943c9161523caab446b9c016b3584c28bd",
    "silo3d.toml": "53c4cf996693fd236cf8cd58eec171ed7d1989894e716d9b4d558ccc2038edf2",
    "silo3d_small.toml": "760f94efca32e2c9c2c289e9b02c66862b809a5ef90d1f0065304d5b5ac515a5",
    "silo_disks.toml": "abae72da9c4644e17b23ee7a348d94e44c015e827bdf12d2447d5045941eb41c",
    "hopper.toml": "14a4ecab10989749919e39c3910466efc9ea753af07e0f402dcbdc1e3e6d04a9",
    "hopper_slipline.toml": "05a9fa3cf66b176fb3bebb398e8a07d9cb6edbbf1985f91f27460f244b73f8d4",
    "couette.toml": "ebe51d419794941354c3f7df8498a9238eb05717ca3cc706ebde6dd7ed37a74a",
    "couette_fluidity.toml": "a683683697479df35b0dc878469a168861e2157c044db7ac5682c25e706ea70a",
    "couette_slipline.toml": "021ca4d53290253d47959c500fff6984db8c1c7da67e9f8207cda0a314480981",
    "couette_tracers.toml": "8bc625ac84cf551339552cb332006c6309fff582a09e6878edb85f9b6bc62c63",
    "linear_split_bottom.toml": "bd0c88cc010a74d46d8825946e92bcd16d63ed6c47a02c494161de38b34ab79a",
    "linear_split_bottom_normalised.toml":
        "5ffc6cddff53c149da086dac00efb1b015bc98ca7774dcf6ffa250ef76a29bdc",
    "linear_tracers.toml": "47861bc5d9b73d4b5ce6774f5a4daf5550a1a0855ad92d0dc2619d1308f12011",
    "split_bottom.toml": "fb685b2d041a76d46bbd36ca823166fc5850bb4eb55a5f7bbce7b36d654facb6",
    "split_bottom_closed.toml": "5fa83f48dade071dc5278d6f6bfb1ade5728d9da1d3689bd82052fa88c990c94",
    "split_bottom_fluidity.toml":
        "13cda62f13a8261b0796cdd1103af589e6fca7ba94382f687e357e48f03e3071",
    "split_bottom_inner.toml": "05c4ff3be83defbe55448c65d4e688e80bce4f201220056477266b6ddb975c2e",
    "split_bottom_slipline.toml":
        "b0371293ab6bf169e2edc92d7392e54fd7bbc5c03a06f6fd44298c7ecc1305bd",
}
# attributes that change from run to run
EXEMPT = {"created", "compute_seconds", "wall_seconds", "figure_of_merit"}


def result_digest(path) -> str:
    """SHA-256 over every dataset (name, dtype, shape, bytes) and every attribute but the
    EXEMPT ones, in HDF5's name order."""
    h = hashlib.sha256()
    with h5py.File(path) as f:
        def dataset(name, obj):
            h.update(name.encode())
            if isinstance(obj, h5py.Dataset):
                a = obj[()]
                h.update(str(a.dtype).encode())
                h.update(str(a.shape).encode())
                h.update(np.ascontiguousarray(a).tobytes())

        def attributes(name, obj):
            for key in sorted(obj.attrs):
                if key not in EXEMPT:
                    h.update(f"{name}@{key}={obj.attrs[key]!r}".encode())
        f.visititems(dataset)
        attributes("/", f)
        f.visititems(attributes)
    return h.hexdigest()


RUN_FILES = sorted(os.path.basename(p) for p in glob.glob(os.path.join(
    os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "runs",
    "*.toml")))


def test_every_run_file_has_smoke_settings_and_a_pin():
    assert RUN_FILES and set(RUN_FILES) == set(PINNED)
    for name in RUN_FILES:
        text = open(os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(
            os.path.abspath(__file__)))), "runs", name)).read()
        assert "[smoke." in text, name


@pytest.fixture(scope="module")
def quick_runs(run_cli, repo, tmp_path_factory):
    """Each run file run once with --quick, figures on: name -> (process, output file); two
    at a time (each on one worker: the machine's two cores)."""
    folder = tmp_path_factory.mktemp("quick")
    env = dict(os.environ, OPENBLAS_CORETYPE="Haswell")   # the kernels the pins were taken with

    def quick(name):
        path = folder / name.replace(".toml", ".h5")
        return name, (run_cli("run", f"{repo}/runs/{name}", "--quick", "-o", str(path), "-q",
                              "--workers", "1", env=env), path)
    with ThreadPoolExecutor(max_workers=2) as pool:
        return dict(pool.map(quick, RUN_FILES))


@pytest.mark.slow
@pytest.mark.parametrize("name", RUN_FILES)
def test_run_file_datasets_are_pinned(name, quick_runs):
    p, out = quick_runs[name]
    assert p.returncode == 0, p.stderr
    assert result_digest(out) == PINNED[name]


@pytest.mark.slow
@pytest.mark.parametrize("name", RUN_FILES)
def test_every_figure_a_run_says_it_wrote_exists_and_shows_something(name, quick_runs):
    p, out = quick_runs[name]
    assert p.returncode == 0, p.stderr
    written = re.findall(r"^wrote (.+)$", p.stdout, flags=re.M)
    figures = [w for w in written if w.endswith(".png")]
    assert str(out) in written and figures, p.stdout
    if "tracers" in name and name.startswith("silo"):
        assert len(figures) == 3, figures          # velocity, layers, trajectories
    for path in figures:
        pixels = image.imread(path)
        height, width = pixels.shape[:2]
        assert width >= 600 and height >= 300, (path, pixels.shape)
        # each pixel's colour as one integer (np.unique over rows sorts far more slowly)
        levels = np.rint(np.asarray(pixels, dtype=float) * 255).astype(np.uint32)
        packed = np.zeros(levels.shape[:2], dtype=np.uint32)
        for channel in range(levels.shape[-1]):
            packed = (packed << 8) | levels[..., channel]
        colours, counts = np.unique(packed, return_counts=True)
        assert len(colours) > 1, path
        # more than the axes' frame: at least 2 % of the pixels differ from the background
        assert 1 - counts.max() / counts.sum() > 0.02, path
