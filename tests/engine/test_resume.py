"""Checkpoints and resume: a run stopped by a signal continues to the same bits, and a run
never replaces an existing result unless asked."""
import os
import re
import signal
import subprocess
import sys
import time

import pytest

from mcspot.io.results import read_result


def _start(args, cwd):
    return subprocess.Popen([sys.executable, "-m", "mcspot", "run", *args], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_progress(proc, total):
    """Read the progress bar until at least one realization is done."""
    deadline, seen = time.time() + 60, ""
    while time.time() < deadline and not re.search(rf"\b[1-9]\d*/{total}", seen):
        seen += os.read(proc.stderr.fileno(), 4096).decode(errors="replace")
    assert proc.poll() is None, seen


@pytest.mark.slow
@pytest.mark.parametrize("sig, workers", [(signal.SIGTERM, "2"), (signal.SIGINT, "1")])
def test_signalled_run_resumes_to_the_uninterrupted_bits(tmp_path, small_args, run_cli,
                                                         same_ensemble, sig, workers):
    proc = _start([*small_args, "--realizations", "100000", "--workers", workers,
                   "-o", "part.h5"], tmp_path)
    _wait_for_progress(proc, 100000)
    time.sleep(0.3)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "--resume part.h5" in err, err
    part = read_result(tmp_path / "part.h5")
    done = int(part.attrs["realizations"])
    assert 1 <= done < 100000 and not part.attrs["complete"]
    target = str(done + 7)
    resumed = run_cli("run", "--resume", "part.h5", "--realizations", target, "-q",
                      "--no-figure", "--workers", "2", cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stderr
    assert f"resuming part.h5: {done} realizations done" in resumed.stdout
    whole = run_cli("run", *small_args, "--realizations", target, "--workers", "1",
                    "-o", "whole.h5", cwd=tmp_path)
    assert whole.returncode == 0, whole.stderr
    a, b = read_result(tmp_path / "part.h5"), read_result(tmp_path / "whole.h5")
    assert a.attrs["complete"] and a.attrs["realizations_requested"] == int(target)
    same_ensemble(a, b)


@pytest.mark.slow
def test_killed_run_leaves_a_checkpoint_that_resumes(tmp_path, small_args, run_cli,
                                                     same_ensemble):
    """SIGKILL gives the program no chance to save: what is on disk is the last checkpoint
    (written after every realization here), a valid file that resumes to the same bits."""
    proc = _start([*small_args, "--realizations", "100000", "--workers", "1",
                   "--set", "output.checkpoint_seconds=0", "-o", "part.h5"], tmp_path)
    _wait_for_progress(proc, 100000)
    time.sleep(0.5)
    proc.kill()
    proc.communicate(timeout=60)
    part = read_result(tmp_path / "part.h5")
    done = int(part.attrs["realizations"])
    assert done >= 1 and not part.attrs["complete"]
    target = str(done + 3)
    assert run_cli("run", "--resume", "part.h5", "--realizations", target, "-q", "--no-figure",
                   cwd=tmp_path).returncode == 0
    assert run_cli("run", *small_args, "--realizations", target, "--workers", "1", "-o",
                   "whole.h5", cwd=tmp_path).returncode == 0
    same_ensemble(read_result(tmp_path / "part.h5"), read_result(tmp_path / "whole.h5"))


@pytest.mark.slow
def test_existing_result_is_kept_unless_overwrite(tmp_path, small_args, run_cli):
    args = [*small_args, "--realizations", "3", "--workers", "1", "-o", "out.h5"]
    assert run_cli("run", *args, cwd=tmp_path).returncode == 0
    before = (tmp_path / "out.h5").read_bytes()
    again = run_cli("run", *args, "--seed", "4", cwd=tmp_path)
    assert again.returncode == 2 and "Traceback" not in again.stderr
    assert "out.h5: exists; pass --overwrite" in again.stderr
    assert (tmp_path / "out.h5").read_bytes() == before
    replaced = run_cli("run", *args, "--seed", "4", "--overwrite", cwd=tmp_path)
    assert replaced.returncode == 0, replaced.stderr
    assert read_result(tmp_path / "out.h5").attrs["seed"] == 4


@pytest.mark.slow
def test_resume_refuses_other_settings_and_other_files(tmp_path, small_args, run_cli):
    assert run_cli("run", *small_args, "--realizations", "3", "--workers", "1", "-o", "a.h5",
                   cwd=tmp_path).returncode == 0
    for extra, message in ((["--seed", "5"], "takes its settings from the file"),
                           (["--set", "spot.step=3"], "takes its settings from the file"),
                           (["--realizations", "2"], "already holds 3 realizations")):
        proc = run_cli("run", "--resume", "a.h5", *extra, cwd=tmp_path)
        assert proc.returncode == 2 and message in proc.stderr, proc.stderr
        assert "Traceback" not in proc.stderr
    (tmp_path / "text.h5").write_text("not a result\n")
    proc = run_cli("run", "--resume", "text.h5", cwd=tmp_path)
    assert proc.returncode == 2 and "not an HDF5 file" in proc.stderr


def test_complete_run_extends_to_more_realizations(small_cfg, tmp_path, same_ensemble):
    from helpers import pooled_run
    pooled_run(small_cfg.replace(run={"realizations": 4}), tmp_path / "grow.h5")
    pooled_run(small_cfg.replace(run={"realizations": 6}), tmp_path / "grow.h5", resume=True)
    pooled_run(small_cfg.replace(run={"realizations": 6}), tmp_path / "once.h5")
    same_ensemble(read_result(tmp_path / "grow.h5"), read_result(tmp_path / "once.h5"))


@pytest.mark.slow
def test_failed_realization_on_the_command_line(tmp_path, small_args, run_cli, same_ensemble):
    """Realization 4 kills its worker every time: exit 3 naming it, realizations 0-3 kept,
    and once the cause is gone --resume finishes the run to the undisturbed bits."""
    env = {**os.environ, "MCSPOT_FAULT": "4:exit"}
    args = [*small_args, "-q", "--realizations", "9"]
    failed = run_cli("run", *args, "--workers", "2", "-o", "run.h5", cwd=tmp_path, env=env)
    assert failed.returncode == 3, failed.stderr
    assert "mcspot: error: realization 4 (seed 3, spawn key (4,)) failed: its worker process " \
           "died" in failed.stderr and "Traceback" not in failed.stderr
    saved = read_result(tmp_path / "run.h5")
    assert saved.attrs["realizations"] == 4 and not saved.attrs["complete"]
    assert (saved.run["failed_realization"], saved.run["failed_seed"]) == (4, 3)
    info = run_cli("info", "run.h5", cwd=tmp_path)
    assert "4 of 9 realizations (INCOMPLETE run)" in info.stdout
    assert "FAILED: realization 4 (seed 3" in info.stdout
    assert run_cli("run", "--resume", "run.h5", "-q", "--workers", "2",
                   cwd=tmp_path).returncode == 0
    assert run_cli("run", *args, "--workers", "1", "-o", "whole.h5", cwd=tmp_path).returncode == 0
    same_ensemble(read_result(tmp_path / "run.h5"), read_result(tmp_path / "whole.h5"))
