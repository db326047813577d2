"""The sampler against certify, naive against fast, and the paper's convention."""

import numpy as np
import pytest

from gripalign_opt import certify, load_problem
from gripalign_opt._random import random_problem
from gripalign_opt.offset import theta_grid
from gripalign_opt.sampler import (_candidate_ok, _design, _TopplingFunction, sample_designs,
                                   sample_points)

ROLES = ("A", "A_prime", "B", "B_prime")


def _key(d):
    return tuple(round(v, 9) for r in ROLES for v in (d.tips[r].x, d.tips[r].z))


def test_sampling_convention():
    p = load_problem("fig11")
    k = 4
    pts = sample_points(p, k)
    eps, L = p.clearance, p.lengths
    for role, P in pts.items():
        for x, z, e, w in zip(P.x, P.z, P.edge, P.w):
            m = np.flatnonzero(np.isclose(eps + (L[e] - 2 * eps) * (np.arange(k) + 1) / (k + 1), w))
            assert m.size == 1, (role, w)
    assert set(pts["A_prime"].edge) == {p.n - 1}
    assert set(pts["A"].edge) == {0, 1, 2}       # visible at theta_d = 25 deg
    assert set(pts["B_prime"].edge) == {3, 4}


@pytest.mark.parametrize("name", ["fig11", "lever", "tall_thin", "many_vertices", "near_theta_c"])
def test_naive_and_fast_agree_on_embedded_parts(name):
    p = load_problem(name)
    a = sample_designs(p, 5, implementation="naive", rank=False, progress=False)
    b = sample_designs(p, 5, rank=False, progress=False)
    assert {_key(d) for d in a.designs} == {_key(d) for d in b.designs}
    sa, sb = a.stats.to_dict(), b.stats.to_dict()
    for k in ("pairs_tested", "pairs_feasible", "B_accessible", "B_prime_accessible",
              "closure_checks", "solutions"):
        assert sa[k] == sb[k]


@pytest.mark.heavy
def test_naive_and_fast_agree_on_random_parts():
    rng = np.random.default_rng(42)
    n_with = 0
    for _ in range(50):
        p = random_problem(rng)
        a = sample_designs(p, 4, implementation="naive", rank=False, progress=False)
        b = sample_designs(p, 4, rank=False, progress=False)
        assert {_key(d) for d in a.designs} == {_key(d) for d in b.designs}
        n_with += bool(b.designs)
    assert n_with >= 5


def test_sampler_verdict_equals_certify_on_500_candidates():
    rng = np.random.default_rng(7)
    probs = [load_problem(n) for n in ("fig11", "lever", "tall_thin", "many_vertices",
                                       "near_theta_c")]
    n_ok = n_bad = 0
    for p in probs:
        pts = sample_points(p, 6)
        theta = theta_grid(p.theta_d, 0.05)
        fr = p.friction.grid()
        sols = sample_designs(p, 6, rank=False, progress=False).designs
        # half of the draws from the solutions, half uniformly (mostly rejects)
        index = {(_key(d)): d for d in sols}
        tops = {}
        for j in range(100):
            if j % 2 == 0 and sols:
                d = sols[int(rng.integers(len(sols)))]
                idx = [int(np.flatnonzero(np.isclose(pts[r].x, d.tips[r].x)
                                          & np.isclose(pts[r].z, d.tips[r].z))[0]) for r in ROLES]
            else:
                idx = [int(rng.integers(len(pts[r]))) for r in ROLES]
            a, ap, b, bp = idx
            if ap not in tops:  # one toppling function per A' height, as the paper builds
                tops[ap] = _TopplingFunction(p, pts["A_prime"].z[ap], theta, fr)
            verdict = _candidate_ok(p, pts, a, ap, b, bp, theta, fr, top=tops[ap])
            d = _design(p, pts, a, ap, b, bp, "test")
            assert certify(p, d, window=False).valid == verdict
            assert (_key(d) in index) == verdict
            n_ok += verdict
            n_bad += not verdict
    assert n_ok >= 100 and n_bad >= 100


def test_every_solution_is_certified_and_ranked():
    p = load_problem("fig11")
    res = sample_designs(p, 5, progress=False)
    assert res.success and res.status == "solved"
    hw = [d.certificate.half_width_mm for d in res.designs]
    assert all(d.certificate.valid for d in res.designs)
    assert hw == sorted(hw, reverse=True)
    assert res.best.certificate.half_width_mm > 0
    assert res.to_dict()["stats"]["solutions"] == len(res.designs)
    # the arrays without designs: those of the designs, in rank order
    H, O = res.designs.arrays()
    assert np.array_equal(H, [d.arrays()[0] for d in res.designs])
    assert np.array_equal(O, [d.arrays()[1] for d in res.designs])


def test_no_solution_names_the_stage():
    """Past theta_C the part falls away from A for mu_s = 0: no toppling pair survives."""
    p = load_problem("fig11")
    hard = load_problem(dict(p.to_dict(), theta_d_deg=30.0))
    res = sample_designs(hard, 3, rank=False, progress=False)
    assert not res.success and res.status == "no solution"
    assert res.stats.emptied_at == "toppling pairs"
    assert res.stats.pairs_feasible == 0 and res.stats.pairs_tested > 0
    assert res.message.startswith("no solution: none of the")


def test_bad_k():
    from gripalign_opt import GripAlignError
    with pytest.raises(GripAlignError, match="^k:"):
        sample_designs(load_problem("fig11"), 0)


def test_ctrl_c_during_ranking_keeps_the_certified_solutions(monkeypatch):
    import gripalign_opt.sampler as S
    real = S._judge_solutions
    calls = []

    def interrupted(problem, pts, sols, **kw):
        calls.append(kw.get("window"))
        if kw.get("window"):
            raise KeyboardInterrupt
        return real(problem, pts, sols, **kw)

    monkeypatch.setattr(S, "_judge_solutions", interrupted)
    res = sample_designs(load_problem("fig11"), 3, progress=False)
    assert calls == [True, False]
    assert res.status == "interrupted" and res.stats.interrupted
    assert res.designs and all(d.certificate.valid for d in res.designs)
    assert all(d.certificate.offset_window_mm is None for d in res.designs)
    assert "interrupted" in res.message


def test_ctrl_c_during_search_returns_cleanly(monkeypatch):
    import gripalign_opt.sampler as S

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(S, "_fast", boom)
    res = sample_designs(load_problem("fig11"), 3, progress=False)
    assert res.status == "interrupted" and not res.success and res.designs == ()
