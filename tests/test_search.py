"""Search modes: quick (one start), grid (the default) and thorough (every basin near the best cost)."""

import subprocess
import sys

import numpy as np
import pytest

import brdffit

pytestmark = pytest.mark.slow


def test_thorough_reports_both_basins_of_aluminium_under_blinn():
    ms = [brdffit.synthesize("aluminium", pattern="hemisphere", samples=200, seed=s) for s in range(12)]
    rs = brdffit.fit_many(ms, "blinn", search="thorough", uncertainty="model")
    two = [r for r in rs if len(r.basins) > 1]
    assert two, [len(r.basins) for r in rs]
    for r in rs:
        assert r.search == "thorough" and sum(b["is_fit"] for b in r.basins) == 1
        assert all(b["cost"] >= r.basins[0]["cost"] for b in r.basins)  # best first
        assert "thorough search:" in r.summary()
    ns = sorted(b["params"]["n"] for b in two[0].basins)
    assert ns[0] < 10 and ns[-1] > 50  # the dielectric-like and the metal-like basin
    j = two[0].to_json()
    assert j["search"] == "thorough" and len(j["basins"]) == len(two[0].basins)


def test_quick_reaches_the_grid_optimum_on_a_single_basin_problem():
    m = brdffit.synthesize("mgo", pattern="hemisphere", samples=400, seed=3)
    grid, quick = (brdffit.fit_many([m], "blinn", search=s, uncertainty="model")[0] for s in ("grid", "quick"))
    assert quick.search == "quick" and grid.search == "grid"
    for k in grid.params:
        assert quick.params[k] == pytest.approx(grid.params[k], rel=1e-6)


def test_an_unknown_search_is_refused_in_words_and_by_the_command_line(tmp_path):
    m = brdffit.synthesize("mgo", pattern="in-plane", seed=1)
    with pytest.raises(ValueError, match="unknown search 'fast'; choose one of: grid, quick, thorough"):
        brdffit.fit_many([m], "blinn", search="fast")
    path = tmp_path / "m.csv"
    brdffit.save(m, path)
    p = subprocess.run([sys.executable, "-m", "brdffit._cli", "fit", str(path), "--model", "blinn", "--search", "fast"],
                       capture_output=True, text=True)
    assert p.returncode == 2 and "invalid choice: 'fast'" in p.stderr


def test_later_noise_passes_continue_from_the_previous_optimum():
    ms = [brdffit.synthesize("mgo", pattern="hemisphere", samples=1000, seed=s).replace(sigma=None) for s in range(8, 12)]
    rs = brdffit.fit_many(ms, "blinn", uncertainty="model")
    later = [(m, r) for m, r in zip(ms, rs) if r.noise.passes > 1]  # the others settled after one weighted pass
    assert later and all("continuing from the previous optimum" in r.message for _, r in later)
    m, r = later[0]
    truth = {k: float(v) for k, v in m.metadata.items() if k in ("kd", "ks", "c3", "n")}
    for k, v in truth.items():
        assert abs(r.params[k] - v) < 4 * r.stderr[k], (k, r.params[k], v, r.stderr[k])


def test_a_search_again_that_ends_in_a_worse_basin_leaves_the_continuation_s_optimum(monkeypatch):
    # aluminium under blinn: the new weights of pass 1 moved n by more than its error, and the search from the grid
    # then continued into a basin whose cost under those weights is 19 % above the continuation's (n 4.5 against 138)
    m = brdffit.synthesize("aluminium", pattern="hemisphere", samples=200, seed=36, params={"c3": 0.3009777795517212},
                           model="blinn").replace(sigma=None)
    r = brdffit.fit(m, "blinn", visual=False, uncertainty="model")
    assert "pass 1 searched again" in r.message and "the continuation's optimum stood" in r.message
    from brdffit._judge import _noise_passes

    # the same fit never searching again: the search must not leave the fit less likely than that
    monkeypatch.setattr(_noise_passes, "_moved", lambda spec, before, after, ns: np.zeros(len(after), dtype=bool))
    kept = brdffit.fit(m, "blinn", visual=False, uncertainty="model")
    assert r.aic <= kept.aic + 1e-6 * abs(kept.aic), (r.aic, kept.aic)
    assert r.params["n"] > 50  # the continuation's basin (the search's ended at n = 4.5, AIC 27 higher)


def test_a_fit_started_at_given_values_continues_to_the_searched_optimum():
    """fit_many(start=...) continues from the values given (select restarts a failed candidate from the best
    preset's optimum): from near the optimum, and with a nonlinear parameter left out (started mid-range), it
    reaches the optimum the search finds; so does a member continued in its family's program."""
    m = brdffit.synthesize("mgo", model="blinn", pattern="in-plane", noise=0.01, seed=6)
    searched = brdffit.fit_many([m], "blinn", uncertainty="model")[0]
    near = {k: v * 1.05 for k, v in searched.params.items()}
    for start in (near, {"c3": 0.3, "kd": 0.5, "unused": 1.0}):
        continued = brdffit.fit_many([m], "blinn", uncertainty="model", start=start)[0]
        assert continued.converged, continued.message
        for name, value in searched.params.items():
            assert continued.params[name] == pytest.approx(value, rel=1e-6), (name, start)
    family = brdffit.family_of([brdffit.model("blinn"), brdffit.model("phong")])
    in_family = brdffit.fit_many([m], "blinn", uncertainty="model", start=near, family=family)[0]
    assert in_family.converged and "searched" not in in_family.message, in_family.message
    for name, value in searched.params.items():  # the family's program continues from the member's start
        assert in_family.params[name] == pytest.approx(value, rel=1e-6), name
