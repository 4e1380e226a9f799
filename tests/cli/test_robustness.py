"""Damaged files, full disks and unwritable paths: a clear message, exit status 2, and never
a half-written result under the final name."""
import os
import resource
import signal
import subprocess
import sys

import h5py
import pytest

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def good(tmp_path_factory, run_cli, small_args):
    folder = tmp_path_factory.mktemp("robust")
    proc = run_cli("run", *small_args, "-q", "--workers", "1", "--realizations", "3",
                   "-o", "good.h5", cwd=folder)
    assert proc.returncode == 0, proc.stderr
    return folder / "good.h5"


def test_flipped_bits_in_the_data_are_detected(good, tmp_path, run_cli):
    """HDF5 reads a flipped byte inside a dataset without complaint; the Fletcher-32
    checksums that mcspot writes turn it into an error."""
    bad = tmp_path / "flipped.h5"
    bad.write_bytes(good.read_bytes())
    with h5py.File(bad, "r") as f:
        offset = f["fields/velocity_z/mean"].id.get_chunk_info(0).byte_offset
    with open(bad, "r+b") as fh:
        fh.seek(offset + 100)
        byte = fh.read(1)[0]
        fh.seek(offset + 100)
        fh.write(bytes([byte ^ 0xFF]))
    for args in (["info", str(bad)], ["compare", str(bad)], ["run", "--resume", str(bad)],
                 ["merge", str(bad), str(good), "-o", str(tmp_path / "m.h5")]):
        proc = run_cli(*args)
        assert proc.returncode == 2, (args, proc.stderr)
        assert "damaged or incomplete mcspot result file" in proc.stderr
        assert "Traceback" not in proc.stderr
    assert not (tmp_path / "m.h5").exists()


def _small_disk():
    # files may not grow past 20 kB: writes fail as on a full disk (EFBIG instead of ENOSPC)
    resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)


def test_full_disk_leaves_no_file_and_keeps_the_old_one(good, tmp_path, small_args):
    run = [sys.executable, "-m", "mcspot", "run"]
    proc = subprocess.run([*run, *small_args, "-q", "--workers", "1", "--realizations", "3",
                           "-o", "new.h5"], cwd=tmp_path, preexec_fn=_small_disk,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "new.h5: cannot write: File too large" in proc.stderr
    assert "Traceback" not in proc.stderr and os.listdir(tmp_path) == []
    # continuing a run on a full disk: the checkpoint it started from is untouched
    old = tmp_path / "old.h5"
    old.write_bytes(good.read_bytes())
    proc = subprocess.run([*run, "--resume", "old.h5", "--realizations", "5", "-q"],
                          cwd=tmp_path, preexec_fn=_small_disk, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 2 and "cannot write: File too large" in proc.stderr
    assert old.read_bytes() == good.read_bytes() and os.listdir(tmp_path) == ["old.h5"]


@pytest.mark.parametrize("path, message", [("/proc/mcspot.h5", "cannot write"),
                                           ("good.h5/inside.h5", "does not exist")])
def test_unwritable_output_fails_before_any_work(good, run_cli, small_args, path, message):
    proc = run_cli("run", *small_args, "-q", "--realizations", "100000", "-o", path,
                   cwd=good.parent, timeout=60)
    assert proc.returncode == 2 and message in proc.stderr and "Traceback" not in proc.stderr
