"""mcspot bench reports what it measured, consistently; it asserts no timing (the numbers
are for people, measured side by side, see README)."""
import json
import math

import pytest


@pytest.mark.slow
def test_bench_json_is_complete_and_consistent(run_cli):
    proc = run_cli("bench", "--json", "--spots", "3000", "--repeats", "1", "--realizations",
                   "2", "--dask")
    assert proc.returncode == 0, proc.stderr
    r = json.loads(proc.stdout)
    walks = {(w["geometry"], w["rule"], w["variant"]): w for w in r["walks"]}
    mcp = "MCP field"
    assert set(walks) == {("silo", "seed", ""), ("silo", "seed", mcp),
                          ("silo", "slipline", mcp + ", 16 parts per step"),
                          ("couette", "seed", ""), ("couette", "slipline", ""),
                          ("couette", "fluidity", ""), ("linear_split_bottom", "seed", ""),
                          ("split_bottom", "seed", ""), ("split_bottom", "fluidity", ""),
                          ("hopper", "seed", "Jenike's radial MCP field"),
                          ("hopper", "slipline", "Jenike's radial MCP field, 16 parts per step")}
    assert walks[("split_bottom", "fluidity", "")]["unit"] == "spot-steps"
    assert walks[("silo", "seed", "")]["unit"] == "spot-steps"
    assert walks[("couette", "slipline", "")]["unit"] == "walk parts"
    assert walks[("silo", "slipline", mcp + ", 16 parts per step")]["unit"] == "walk parts"
    for walk in walks.values():
        rates = walk["spot_steps_per_second"]
        assert set(rates) == {"numba", "numpy", "rng_bound"}
        assert all(math.isfinite(v) and v > 0 for v in rates.values())
        assert math.isclose(walk["numba_over_numpy"], rates["numba"] / rates["numpy"])
        assert math.isclose(walk["rng_bound_over_numba"], rates["rng_bound"] / rates["numba"])
    assert [t["geometry"] for t in r["tracers"]] == ["silo"]
    t = r["tracers"][0]
    assert t["tracers"] > 5000 and all(t["updates_per_second"][k] > 0 for k in ("numba", "numpy"))
    assert math.isclose(t["numba_over_numpy"],
                        t["updates_per_second"]["numba"] / t["updates_per_second"]["numpy"])
    for kind in ("processes", "dask"):
        s = r["scaling"][kind]
        one, two = s["realizations_per_second"]["1"], s["realizations_per_second"]["2"]
        assert one > 0 and two > 0 and math.isclose(s["speedup"], two / one)
    assert len(r["load_average_1min"]) == 2
    (solve,) = r["continuum"]
    assert solve["cells"] > 30000 and solve["iterations"] >= 1 and solve["seconds"] > 0


def test_bench_rejects_bad_counts(run_cli):
    proc = run_cli("bench", "--repeats", "0")
    assert proc.returncode == 2 and "--repeats 0: must be an integer >= 1" in proc.stderr
