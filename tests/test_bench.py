"""The benchmark runs, reports its ratio and agrees with itself; no wall time is asserted."""

import io
import math

import pytest

from gripalign_opt.bench import main_bench, tip_set


@pytest.mark.heavy
def test_quick_bench_report_and_numbers():
    buf = io.StringIO()
    res = main_bench(quick=True, match_ks=(6, 5), out=buf)
    text = buf.getvalue()

    assert "ratio naive/fast at k = 5 (rank=False)" in text
    assert "naive == fast: True" in text
    assert "ranking cost" in text
    assert "exponents vs k" in text and "why not 4" in text
    assert "many_vertices" in text and "peak RSS" in text

    assert {"quick", "ks", "ratio", "sets_match", "scaling", "growth_k", "growth_n",
            "total_s"} <= set(res)
    assert res["quick"] is True and res["ks"] == [3, 5] and res["match_ks"] == [6]
    assert res["sets_match"] is True and res["ratio"]["sets_match"] is True
    assert res["ratio"]["rank_set_match"] is True
    r = res["ratio"]
    assert {"naive_s", "fast_s", "speedup", "ranking_s", "n_solutions"} <= set(r)
    assert r["n_solutions"]["naive"] == r["n_solutions"]["fast"] > 0
    assert math.isclose(r["speedup"], r["naive_s"] / r["fast_s"])

    # one subprocess case per k on fig11, plus the largest part at the largest k
    cases = [(c["part"], c["k"]) for c in res["scaling"]]
    assert cases == [("fig11", 3), ("fig11", 5), ("many_vertices", 5)]
    for c in res["scaling"]:
        assert "error" not in c, c
        assert c["peak_search_mb"] >= c["baseline_mb"] > 0
        assert c["ranked"] and c["peak_rank_mb"] >= c["rank_baseline_mb"] > 0
        assert c["rank_same_count"]  # rank=True keeps every solution of rank=False
        assert set(c["stats"]) == {"pairs_tested", "pairs_feasible", "B_accessible",
                                   "B_prime_accessible", "closure_checks", "solutions"}
    # the stage counts are exact: closure checks are at most the product of the stages
    fig = {c["k"]: c["stats"] for c in res["scaling"] if c["part"] == "fig11"}
    assert fig[3]["pairs_tested"] == 3 * 9 and fig[5]["pairs_tested"] == 5 * 15
    assert fig[5]["solutions"] == r["n_solutions"]["fast"]  # same k, another process
    for s in fig.values():
        assert s["solutions"] <= s["closure_checks"]
        assert s["pairs_feasible"] <= s["pairs_tested"]

    assert set(res["growth_k"]["exponents"]) >= {"search s (rank=False run)", "closure_checks"}
    assert math.isclose(res["growth_k"]["exponents"]["pairs_tested"], 2.0, rel_tol=1e-9)
    assert len(res["growth_n"]["rows"]) >= 5

    # part 4: the optimiser against the sampler, ratios from the same run
    assert "4. the optimiser against the sampler" in text and "equal quality" in text
    o = res["optimiser"]
    # k = 5 is part 2's; 6 (a match_ks) is ranked for part 4 alone, in its own process
    assert o["half_width_mm"] > 0 and [r[0] for r in o["rows"]] == [3, 5, 6]
    for k_, hs, ts, wr, *_ in o["rows"]:
        assert math.isclose(wr, o["half_width_mm"] / hs)
    from gripalign_opt import load_problem, sample_designs

    best6 = sample_designs(load_problem("fig11"), 6, progress=False).best
    assert o["rows"][2][1] == best6.certificate.half_width_mm
    assert "fig11 k=6 (rank=True, for equal quality)" in text
    eq = [k_ for k_, hs, *_ in o["rows"] if hs >= o["half_width_mm"] - 1e-9]
    assert o["equal_k"] == (eq[0] if eq else None)


def test_tip_set_rounds_to_nanometre_scale():
    class T:
        def __init__(self, x, z):
            self.x, self.z = x, z

    class D:
        def __init__(self, dx):
            self.tips = {r: T(1.0 + dx, 2.0) for r in ("A", "A_prime", "B", "B_prime")}

    class R:
        designs = (D(0.0), D(1e-12), D(1e-6))

    assert len(tip_set(R())) == 2
