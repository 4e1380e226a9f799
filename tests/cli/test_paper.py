"""``mcspot paper``: the seed paper in one command (issue 12, item 5).

The quick paper runs once per module (about a minute or two on 2 cores); a second run skips
its complete results and resumes an incomplete one bit for bit."""
import os
import re
import shutil
import time

import numpy as np
import pytest

from mcspot import paper
from mcspot.cli import main
from mcspot.io.results import read_result

ITEMS = [item.name for item in paper.ITEMS]


@pytest.fixture(scope="module")
def quick_paper(tmp_path_factory, run_cli):
    folder = str(tmp_path_factory.mktemp("paper") / "out")
    start = time.monotonic()
    done = run_cli("paper", "--quick", "-q", "-o", folder, timeout=900)
    return folder, done, time.monotonic() - start


def _sections(text: str) -> dict[str, str]:
    """The report's item sections by the image they link (one per item)."""
    out = {}
    for part in text.split("\n## ")[1:]:
        names = re.findall(r"!\[([^\]]+)\]\(", part)
        out[names[0] if names else part.splitlines()[0]] = part
    return out


@pytest.mark.slow
def test_quick_paper_report_has_every_figure_number_and_verdict(quick_paper):
    import matplotlib.image as mpimg
    folder, done, _ = quick_paper
    assert done.returncode == 0, done.stderr[-3000:]
    report = os.path.join(folder, "report.md")
    assert os.path.isfile(report)
    assert done.stdout.rstrip().endswith(f"wrote {report}")
    text = open(report, encoding="utf-8").read()
    assert "mcspot 0.1.0" in text.splitlines()[2] and "QUICK" in text
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert len(images) == len(ITEMS)
    for rel in images:
        path = os.path.join(folder, rel)
        assert os.path.isfile(path), rel
        img = mpimg.imread(path)
        assert img.ndim == 3 and img.shape[0] > 100
        colours = np.unique(img.reshape(-1, img.shape[-1]), axis=0)
        assert len(colours) > 1, f"{rel}: blank"
    sections = _sections(text)
    assert sorted(sections) == sorted(ITEMS)
    for name, part in sections.items():
        assert "> Seed, " in part, name                     # the seed's statement
        rows = [line for line in part.splitlines()
                if line.startswith("| ") and "---" not in line and "quantity" not in line
                and "field |" not in line]
        assert rows, name
        assert re.search(r"\d\.\d", " ".join(rows)), name
        assert "nan" not in part.lower().replace("nanometre", ""), name
        assert "not measured" not in part, name
        verdicts = [line for line in part.splitlines() if line.startswith("Verdict: ")]
        assert len(verdicts) == 1, name
        assert re.search(r"AGREE|DISAGREE|NOT COMPARED", verdicts[0]), name
    # the numbers the issue names are there
    assert "decay length" in sections["couette"] and "minor principal stress" in text
    assert "2/L = 0.66667" in sections["linear_split_bottom"]
    for name in ("split_bottom", "split_bottom_slipline"):
        assert "R_c / R_s at the surface" in sections[name] and "torque min." in sections[name]
    assert sections["split_bottom_sweep"].count("H/R_s = ") == len(paper.ITEMS[-1].sweep[2])


@pytest.mark.slow
def test_second_paper_run_skips_complete_results_and_resumes_an_incomplete_one(
        quick_paper, run_cli, repo, same_ensemble):
    folder, first, first_seconds = quick_paper
    assert first.returncode == 0, first.stderr[-3000:]
    # couette.h5 cut back to two of its four realizations (as a stopped run leaves it),
    # linear_split_bottom.h5 lost
    couette = os.path.join(folder, "couette.h5")
    shutil.copy(couette, couette + ".full")
    cut = run_cli("run", os.path.join(repo, "runs", "couette.toml"), "--quick", "-q",
                  "--realizations", "2", "--no-figure", "-o", couette, "--overwrite")
    assert cut.returncode == 0, cut.stderr[-2000:]
    assert read_result(couette).attrs["realizations"] == 2
    os.remove(os.path.join(folder, "linear_split_bottom.h5"))
    start = time.monotonic()
    again = run_cli("paper", "--quick", "-q", "-o", folder, timeout=900)
    seconds = time.monotonic() - start
    assert again.returncode == 0, again.stderr[-3000:]
    out = again.stdout
    for name in ("couette_slipline", "split_bottom", "split_bottom_slipline",
                 "split_bottom_sweep"):
        assert re.search(rf"\] {name}: complete \(.*\), skipped", out), out
    assert re.search(r"\] couette: .*\(resuming at 2 of 4 realizations\)", out), out
    assert re.search(r"\] couette: done in", out)
    assert re.search(r"\] linear_split_bottom: done in", out)
    assert seconds < 0.7 * first_seconds, (seconds, first_seconds)
    # the resumed file is the one a run never stopped would have written
    resumed, full = read_result(couette), read_result(couette + ".full")
    assert resumed.attrs["complete"] and resumed.attrs["realizations"] == 4
    same_ensemble(resumed, full)
    assert os.path.isfile(os.path.join(folder, "linear_split_bottom.h5"))
    assert out.rstrip().endswith("report.md")


def test_paper_refuses_a_file_as_its_folder_and_bad_workers(tmp_path, capsys):
    target = tmp_path / "a_file"
    target.write_text("not a folder")
    assert main(["paper", "--quick", "-o", str(target)]) == 2
    assert "not a folder" in capsys.readouterr().err
    assert main(["paper", "--quick", "--workers", "-1", "-o", str(tmp_path / "p")]) == 2
    assert not (tmp_path / "p").exists()


def test_paper_refuses_a_sweep_folder_of_other_files(tmp_path, capsys):
    """Other files in FOLDER are fine; a folder where the sweep goes that holds other files
    but no sweep index is refused before any run."""
    folder = tmp_path / "p"
    (folder / "split_bottom_sweep").mkdir(parents=True)
    (folder / "split_bottom_sweep" / "stray.txt").write_text("x")
    assert main(["paper", "--quick", "-o", str(folder)]) == 2
    assert "no sweep index" in capsys.readouterr().err
    assert not (folder / "report.md").exists()
