"""Every bad input is one ``mcspot: error:`` line and exit 2 (issue 12, item 6).

A property-based test (hypothesis) gives every key of every registered geometry values of
wrong types, extreme magnitudes, NaN and infinity, odd characters and newlines, through
``--set`` and through run files, and calls the command line in-process with
``mcspot run --check`` (validation only, so that valid extremes do not run). Each case
must be a clean ``valid:`` line and exit 0, or exactly one ``mcspot: error:`` line on
stderr and exit 2; any other exit status or any exception fails it.
"""
from __future__ import annotations

import contextlib
import io
import itertools
import os

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from mcspot import cli, config, registry

KEYS = [(kind, section, key) for kind in registry.kinds()
        for section, keys in config.schema_for(kind).items() for key in keys]

EXTREMES = ["1e300", "-1e300", "1e308", "1e-320", "5e-324", "-0.0", "0", "-1", "1",
            str(2 ** 63), str(2 ** 63 - 1), str(-2 ** 63 - 1), str(2 ** 64), "1e12", "1e-12",
            "1000000000000", "nan", "inf", "-inf", "+inf", "'nan'", "\"inf\"", "true",
            "false", "[]", "[1, 2]", "{}", "{a = 1}", "\"\"", "''", "1979-05-27",
            "0x7fffffffffffffff", "1_000", "3\n[geometry]\nwidth = 1", "3 # comment",
            "3 x = 4", "'a\nb'", "\x00", "\"\\u0000\"", "seed", "slipline", "é", "\u202e",
            "[[x]]", "=", "\"unterminated"]
ODD = st.text(alphabet=st.sampled_from(list("0123456789.eE+-_ xyz'\"[]{}=,#\n\r\t\\") +
                                       ["\x00", "é", "\u2028"]), max_size=12)
VALUES = st.one_of(st.sampled_from(EXTREMES),
                   st.integers(-2 ** 70, 2 ** 70).map(str),
                   st.floats(allow_nan=True, allow_infinity=True).map(repr),
                   ODD)


@contextlib.contextmanager
def _inside(folder):
    previous = os.getcwd()
    os.chdir(folder)
    try:
        yield
    finally:
        os.chdir(previous)


def one_case(argv, main=None) -> str:
    """Run ``mcspot ARGV`` in-process; "" if it behaved (exit 0 with one ``valid:`` line,
    or exit 2 with one ``mcspot: error:`` line), else what went wrong."""
    main = main or cli.main
    out, err = io.StringIO(), io.StringIO()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(argv)
    except BaseException as exc:        # SystemExit and KeyboardInterrupt included
        return f"{argv!r}: raised {type(exc).__name__}: {exc}"
    lines_out, lines_err = out.getvalue().splitlines(), err.getvalue().splitlines()
    if code == 0:
        if len(lines_out) == 1 and lines_out[0].startswith("valid: ") and not lines_err:
            return ""
    elif code == 2:
        if len(lines_err) == 1 and lines_err[0].startswith("mcspot: error: "):
            return ""
    return f"{argv!r}: exit {code}, stdout {lines_out!r}, stderr {lines_err!r}"


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


@settings(max_examples=300, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(where=st.sampled_from(KEYS), value=VALUES)
def test_set_values_of_every_key(folder, where, value):
    kind, section, key = where
    with _inside(folder):
        assert one_case(["run", "--check", "--set", f"geometry.kind={kind}",
                         "--set", f"{section}.{key}={value}"]) == ""


RUN_FILE_VALUES = st.one_of(VALUES, st.sampled_from(["\"a\"\n[geometry]\nkind = 1",
                                                     "1\n[nonsense]", "[1, \"a\"]"]))


@settings(max_examples=200, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(where=st.sampled_from(KEYS), value=RUN_FILE_VALUES, quick=st.booleans())
def test_run_files_with_every_key(folder, where, value, quick):
    kind, section, key = where
    path = folder / "case.toml"
    path.write_text(f"[geometry]\nkind = \"{kind}\"\n\n[{section}]\n{key} = {value}\n",
                    encoding="utf-8", errors="surrogatepass")
    with _inside(folder):
        assert one_case(["run", str(path), "--check", *(["--quick"] if quick else [])]) == ""


@pytest.mark.parametrize("kind", registry.kinds())
def test_every_default_is_valid(kind, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["run", "--check", "--set", f"geometry.kind={kind}"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 1 and out[0].startswith("valid: ") and "walk parts" in out[0]
    assert not os.listdir(tmp_path)          # --check writes nothing


def test_every_run_file_is_valid(repo, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for name in sorted(os.listdir(os.path.join(repo, "runs"))):
        if name.endswith(".toml"):
            assert cli.main(["run", os.path.join(repo, "runs", name), "--check"]) == 0, name
            assert capsys.readouterr().out.startswith("valid: ")


# --- the power of the checker: it fails on what it must catch ------------------------------

def test_checker_catches_an_exception():
    def crash(argv):
        raise KeyError("width")
    assert "raised KeyError" in one_case(["run"], crash)


def test_checker_catches_a_usage_block_and_two_lines():
    def usage(argv):
        import sys
        print("usage: mcspot run ...", file=sys.stderr)
        print("mcspot: error: bad", file=sys.stderr)
        return 2
    assert "exit 2" in one_case(["run"], usage)
    assert "exit 1" in one_case(["run"], lambda argv: 1)
    assert one_case(["run"], lambda argv: print("valid: x") or 0) == ""


def _error(argv, folder) -> str:
    err = io.StringIO()
    with _inside(folder), contextlib.redirect_stderr(err), \
            contextlib.redirect_stdout(io.StringIO()):
        assert cli.main(argv) == 2
    return err.getvalue().strip()


# --- the cases the fuzz of issue 12 found ----------------------------------------------------

@pytest.mark.parametrize("argv, expected", [
    (["--set", "geometry.kind=couette", "--set", "geometry.outer_radius=1e300"],
     "[geometry] outer_radius = 1e+300: must be 0 or between 1e-12 and 1e+12"),
    (["--set", "run.seed=9223372036854775808"], "[run] seed = 9223372036854775808: must fit"),
    (["--set", "run.first_realization=9223372036854775808"], "[run] first_realization"),
    (["--set", "run.first_realization=9223372036854775807"], "spawn keys pass 2**63 - 1"),
    (["--set", "geometry.width=1e12"], "[geometry] width = 1000000000000.0: the run would "
                                       "hold about"),
    (["--set", "continuum.refine=1000000000000"], "[continuum] refine = 1000000000000: "
                                                  "the run would hold"),
    (["--set", "geometry.kind=couette", "--set", "couette.theta_bins=1000000000000"],
     "[couette] theta_bins = 1000000000000: the run would hold"),
    (["--set", "run.spots=100000000000000"], "[run] spots = 100000000000000: the run would "
                                             "take about"),
    (["--set", "spot.step=3\n[geometry]\nwidth = 1"], "the value must be one line"),
    (["--set", "spot.step=3 \t"], None),
    (["--realizations", "abc"], "argument --realizations: invalid int value: 'abc'"),
    (["--seed", "1.5"], "argument --seed: invalid int value: '1.5'"),
    (["--executor", "mpi"], "argument --executor: invalid choice: 'mpi'"),
    (["--executor", "dask", "--scheduler", "not a url"], "--scheduler 'not a url': not a "
                                                         "dask scheduler address"),
    (["a" * 300 + ".toml"], "cannot read: File name too long"),
    (["--set", "output.path=missing/folder/out.h5"], "does not exist"),
    (["--set", "output.path=a\x00b.h5"], "no newline or NUL"),
    (["-o", "a\x00b.h5"], "cannot write"),
])
def test_listed_cases(argv, expected, folder):
    if expected is None:
        with _inside(folder):
            assert one_case(["run", "--check", *argv]) == ""
        return
    line = _error(["run", "--check", *argv], folder)
    assert line.startswith("mcspot: error: ") and expected in line, line


@pytest.mark.parametrize("argv", [[], ["nonsense"], ["run", "--nonsense"], ["info"],
                                  ["bench", "--spots", "x"], ["merge", "a.h5"]])
def test_option_errors_are_one_line(argv, folder):
    line = _error(argv, folder)
    assert line.startswith("mcspot: error: ") and "\n" not in line


def test_check_refuses_an_existing_output(folder):
    (folder / "exists.h5").write_bytes(b"")
    line = _error(["run", "--check", "-o", "exists.h5"], folder)
    assert "exists; pass --overwrite" in line
    with _inside(folder):
        assert one_case(["run", "--check", "-o", "exists.h5", "--overwrite"]) == ""


def test_a_sweep_checks_every_point(folder):
    with _inside(folder):
        assert one_case(["run", "--check", "--sweep", "spot.step=2,3", "-o", "study"]) == ""
    assert not (folder / "study").exists()
    assert "[geometry] width" in _error(["run", "--check", "--sweep", "geometry.width=60,1e12",
                                         "-o", "study"], folder)


def test_the_estimate_names_no_geometry_in_config():
    """config holds the generic part only (the layering test checks the imports)."""
    source = open(config.__file__, encoding="utf-8").read()
    for kind in registry.kinds():
        assert f'"{kind}"' not in source
    assert all(hasattr(registry.geometry_class(k), "memory_estimate") for k in registry.kinds())


def test_memory_estimate_grows_with_the_grid():
    small = config.load(assignments=["grid.spacing=4"])
    large = config.load(assignments=["grid.spacing=1"])
    a, b = config.estimate(small)[0]["grid bins"], config.estimate(large)[0]["grid bins"]
    assert 12 < b / a < 20        # four times finer in each direction: about 16 times
    both = list(itertools.chain(config.estimate(small)[0].values()))
    assert all(isinstance(n, int) and n > 0 for n in both)
