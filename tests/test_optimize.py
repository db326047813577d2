"""The robust-design optimiser: NLP pieces against brute force, the LP against a grid, the
optimum against the sampler, and the judge."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gripalign_opt import (GripAlignError, certify, compare, load_problem, optimize_design,
                           pareto_front, sample_designs)
from gripalign_opt.closure import signed_minors
from gripalign_opt.design import Design
from gripalign_opt.lp import PositionClosureLP, closure_data
from gripalign_opt.nlp import COPIES, Branch, HeightsNLP, _binding, _lines
from gripalign_opt.geometry import chord, rotated_vertices
from gripalign_opt.toppling import toppling_slacks_grid


@pytest.fixture(scope="module")
def opt11(fig11_optimum):
    return fig11_optimum


@pytest.fixture(scope="module")
def opt11_nlp(fig11):
    """The NLP's own design, before the certified polish."""
    return optimize_design(fig11, polish=False)


# ------------------------------------------------------------------ smooth pieces
def test_soft_chord_end_bounds_the_exact_one(fig11):
    """min - ln(m)/beta <= smin <= min, against the brute-force chord (geometry.chord)."""
    import casadi as cs
    from gripalign_opt.nlp import _lse

    beta = 200.0
    th = np.radians([0.0, 7.0, 19.0, 25.0])
    V = rotated_vertices(fig11, th)
    X0, K = _lines(V, "right")
    h = cs.MX.sym("h")
    for g, t in enumerate(th):
        f = cs.Function("f", [h], [-_lse(-beta * (cs.DM(X0[g]).T + cs.DM(K[g]).T * h)) / beta])
        m = int((X0[g] < 1e3).sum())
        for hh in np.linspace(1.0, V[g, :, 1].max() - 1.0, 25):
            exact = float(chord(fig11, t, hh).x_right[0])
            soft = float(f(hh))
            assert exact - math.log(m) / beta - 1e-9 <= soft <= exact + 1e-9


def test_binding_lines_are_the_envelope():
    """The kept lines are exactly those that are the max somewhere on [0, w] (dense brute
    force: every winner is kept, every kept line comes within 1e-6 of the max)."""
    rng = np.random.default_rng(3)
    for _ in range(300):
        K = int(rng.integers(1, 40))
        c0, c1 = rng.normal(0, 3, K), rng.normal(0, 2, K)
        c1[rng.random(K) < 0.2] = 0.0                 # ties in slope happen
        w = float(rng.uniform(0.1, 20))
        keep = _binding(c0, c1, w)
        u = np.linspace(0, w, 20001)
        y = c0[:, None] + c1[:, None] * u
        winners = np.unique(np.argmax(y, axis=0))
        assert np.all(keep[winners])
        gap = (y.max(axis=0)[None, :] - y).min(axis=1)
        assert np.all(gap[keep] < 1e-6)


def test_binding_on_batches_of_few_lines_with_ties():
    """Rows of 0-3 lines (the one- and two-line rows take a vectorised path), with equal
    slopes and equal lines: every winner of a dense brute force is kept, every kept line
    reaches the max, equal lines are kept once, and a row's mask does not depend on the
    batch it is in."""
    rng = np.random.default_rng(5)
    c0 = rng.integers(-2, 3, (400, 3)).astype(float)
    c1 = rng.integers(-1, 2, (400, 3)).astype(float)
    c0[rng.random(c0.shape) < 0.35] = -np.inf            # absent lines
    w = 2.0
    keep = _binding(c0, c1, w)
    u = np.linspace(0, w, 2001)
    for r in range(c0.shape[0]):
        fin = np.flatnonzero(np.isfinite(c0[r]))
        assert np.array_equal(keep[r], _binding(c0[r:r + 1], c1[r:r + 1], w)[0])
        assert not keep[r, np.isinf(c0[r])].any()
        if not fin.size:
            continue
        y = c0[r, fin, None] + c1[r, fin, None] * u
        top = y.max(axis=0)
        kept = keep[r, fin]
        # every point of [0, w] has a kept line at the max
        assert np.all(np.isclose(y[kept].max(axis=0), top))
        # every kept line reaches the max somewhere
        assert np.all((top[None, :] - y[kept]).min(axis=1) < 1e-9)
        # equal lines: one of them
        lines = {(c0[r, i], c1[r, i]) for i in fin[kept]}
        assert len(lines) == kept.sum()


def test_toppling_rows_match_the_exact_slacks(fig11):
    """On the NLP's grid, the branch rows at the iterate hold iff (15)-(16) hold there.

    The independent side is toppling_slacks_grid (chord edges + rolling bounds)."""
    nlp = HeightsNLP(fig11, margin_mm=1e-9)
    rng = np.random.default_rng(0)
    agree = 0
    for _ in range(60):
        hA = float(rng.uniform(40, 97))
        hp = float(rng.uniform(0.5, 30))
        last = np.full(COPIES.size, nlp.th_c.size - 1)      # every angle of the grid
        rows, need = nlp._topple_rows(np.full(COPIES.size, hA), hp - 1, hp + 1,
                                      np.full(COPIES.size, hp), last)
        j = COPIES.size // 2
        val = rows[0, j] * hA + rows[1, j] * hp + rows[2, j]
        rows_ok = bool(np.all(val >= -1e-9))
        tr = toppling_slacks_grid(fig11, nlp.th_T, np.array([hA]), np.array([hp]))
        exact_ok = bool(min(tr["s15"].min(), tr["s16"].min()) > 1e-6)
        near = abs(min(tr["s15"].min(), tr["s16"].min())) < 1e-6
        assert rows_ok == exact_ok or near, (hA, hp)
        agree += rows_ok == exact_ok
    assert agree >= 55


# ------------------------------------------------------------------ the LP
def _grid_best(problem, br, pts, wr, n=61):
    """Brute force: the closed-form margin (signed minors) on a grid of w_B x w_B'."""
    V = rotated_vertices(problem, problem.theta_d)[0]
    ev = np.roll(V, -1, axis=0) - V
    L = problem.lengths
    best = 0.0
    c, s = math.cos(problem.theta_d), math.sin(problem.theta_d)
    com = np.array([c * problem.com[0] - s * problem.com[1], s * problem.com[0] + c * problem.com[1]])
    for wb in np.linspace(*wr[0], n):
        for wbp in np.linspace(*wr[1], n):
            P = {"A": pts["A"], "A_prime": pts["A_prime"],
                 "B": V[br.e_B] + wb * ev[br.e_B] / L[br.e_B],
                 "B_prime": V[br.e_B_prime] + wbp * ev[br.e_B_prime] / L[br.e_B_prime]}
            E = {"A": br.e_A, "A_prime": problem.n - 1, "B": br.e_B, "B_prime": br.e_B_prime}
            cols = []
            for r in ("A", "A_prime", "B", "B_prime"):
                e = E[r]
                nrm = np.array([-ev[e, 1], ev[e, 0]]) / L[e]
                q = P[r] - com
                cols.append([nrm[0], nrm[1], (q[0] * nrm[1] - q[1] * nrm[0]) / problem.char_length])
            lam = signed_minors(np.array(cols).T)
            tot = lam.sum()
            if tot != 0 and np.all(lam / tot > 0):
                best = max(best, float((lam / tot).min()))
    return best


def test_position_lp_is_exact_over_positions(fig11):
    """The LP's optimum is at least the best of a 61 x 61 grid, and no more than the grid's
    best plus what a grid step can hide; its point really has that margin."""
    d = Design.from_heights(fig11, 93.5, 1.5, 30.0, 95.0)
    br = Branch(d.tips["A"].edge - 1, d.tips["B"].edge - 1, d.tips["B_prime"].edge - 1)
    pts = {r: np.array([d.tips[r].x, d.tips[r].z]) for r in ("A", "A_prime")}
    eps = fig11.clearance
    L = fig11.lengths
    wr = np.array([[eps, L[br.e_B] - eps], [eps, L[br.e_B_prime] - eps]])
    edges = {"A": br.e_A, "A_prime": fig11.n - 1, "B": br.e_B, "B_prime": br.e_B_prime}
    res = PositionClosureLP().solve(*closure_data(fig11, edges, pts), wr)
    assert res.success
    grid = _grid_best(fig11, br, pts, wr)
    assert res.margin >= grid - 1e-7
    assert res.margin <= grid + 0.01
    at = _grid_best(fig11, br, pts, np.array([[res.w_B] * 2, [res.w_B_prime] * 2]), n=1)
    assert at == pytest.approx(res.margin, abs=1e-6)


# ------------------------------------------------------------------ the optimum
def _stall_half_width(problem, designs):
    """Half-widths (mm) under the offset rule the NLP models: the jaws stall at the first
    fixturing contact for every delta (offset_response(..., continuation=False)).  The
    certificate's rule follows the part as P lifts for delta > 0, which the NLP does not
    model (formulations/robust_design.md)."""
    from gripalign_opt.offset import window_batch
    lo, hi = window_batch(problem, designs, continuation=False)
    return np.minimum(-lo, hi)


@pytest.fixture(scope="module")
def loose11(fig11, opt11_nlp):
    """The NLP's optimum without the catch rows (``Branch.catch=False``: the stall rule's
    model alone) on the returned design's branch, from the optimiser's first start there."""
    from dataclasses import replace

    from gripalign_opt.optimize import _edges_at_theta_d, _fixture_start, _nlp_for, _toppling_starts

    nlp, _ = _nlp_for(fig11, opt11_nlp.stats.theta_grid, opt11_nlp.stats.margin_mm)
    br = replace(opt11_nlp.branch, catch=False)
    starts, _ = _toppling_starts(fig11, nlp, _edges_at_theta_d(fig11)[0])
    hA, hAp = starts[br.e_A][0]
    x0, _, _ = _fixture_start(nlp, np.array([hA, hAp, 0.0, 0.0]), br)
    sol = nlp.solve(x0, br)
    assert sol.success
    return Design.from_heights(fig11, *sol.heights), sol


def test_fixture_ranges_are_those_of_the_whole_grid(fig11, opt11_nlp):
    """_fixture_ranges asks rows_hold about a band of heights around the NLP's first; its
    ranges are the runs of the whole 161-height grid (rows_hold on every height at once),
    for the NLP's design and for neighbours at other half-widths (empty and long runs)."""
    from gripalign_opt.optimize import _RANGE_BAND, _fixture_ranges, _height_range, _nlp_for

    nlp, _ = _nlp_for(fig11, opt11_nlp.stats.theta_grid, opt11_nlp.stats.margin_mm)
    br, x = opt11_nlp.branch, opt11_nlp.nlp_solution.heights
    runs = []
    for s in (0.0, 0.5 * opt11_nlp.s_nlp_mm, opt11_nlp.s_nlp_mm, 2.0):
        got = _fixture_ranges(nlp, x, s, br)
        for j, idx, e in ((0, 2, br.e_B), (1, 3, br.e_B_prime)):
            h = np.linspace(*_height_range(fig11, e), 161)
            X = np.repeat(x[:, None], h.size, axis=1)
            X[idx] = h
            ok = nlp.rows_hold(X, s, br)
            k = int(np.argmin(np.abs(h - x[idx])))
            run = np.flatnonzero(ok)
            if ok[k]:   # the run of ok that holds k
                edges = np.flatnonzero(np.diff(np.r_[False, ok, False].astype(int)))
                lo, hi = next((a, b - 1) for a, b in edges.reshape(-1, 2) if a <= k < b)
                want = (h[lo], h[hi])
                runs.append(hi - lo + 1)
            else:
                want = (x[idx], x[idx])
                runs.append(0)
            assert tuple(got[j]) == want, (s, j, run)
    assert 0 in runs and max(runs) > 2 * _RANGE_BAND + 1, runs   # all three stages taken


def test_fig11_optimum_is_certified_and_beats_the_sampler(fig11, opt11, opt11_nlp, loose11):
    assert opt11.success and opt11.design.certificate.valid
    # an independent re-judgement at half the theta step
    c = certify(fig11, opt11.design, resolution_deg=0.025)
    assert c.valid
    assert abs(c.half_width_mm - opt11.half_width_mm) <= 0.011
    # the NLP's claim holds up in the exact judge of the rule it models (to the lattice),
    # with the catch rows (the design returned) and without them
    hw = _stall_half_width(fig11, [opt11_nlp.design])[0]
    assert hw >= opt11_nlp.s_nlp_mm - 0.011
    d_loose, sol_loose = loose11
    hw = _stall_half_width(fig11, [d_loose])[0]
    assert hw >= sol_loose.s - 0.011
    for k in (5, 10):
        res = sample_designs(fig11, k, rank=False, progress=False)
        assert hw >= _stall_half_width(fig11, res.designs).max()
    assert hw > 1.4   # the sampler's best at k = 40 is 1.395 mm (same rule)
    # the claim: the certified window (the polish judges by it) beats the sampler's best
    # certified one at k = 5 and 10
    for k in (5, 10):
        best = sample_designs(fig11, k, progress=False).best
        assert opt11.half_width_mm >= best.certificate.half_width_mm
    assert opt11.half_width_mm >= opt11_nlp.half_width_mm   # the polish only improves
    # and beats the sampler's best at k = 80, [-1.415, +1.650] mm (5.38 M solutions, 4 min
    # and 5 GB: too heavy for the suite; formulations/robust_design.md, "Measured")
    assert opt11.half_width_mm >= 1.415


def test_polish_ends_where_no_step_improves(fig11, opt11):
    """The polish stops at a local optimum of its own pattern search: from the design it
    returns, no move of any step widens the certified window (with at most 3 improving
    rounds per step it used to stop early: polishing its fig11 design again gained
    0.025 mm)."""
    from gripalign_opt.optimize import POLISH_ROUNDS, POLISH_STEPS_MM, _search

    d = opt11.design
    _, rounds, hw, _ = _search(fig11, d, d.certificate.offset_window_mm, POLISH_STEPS_MM,
                               POLISH_ROUNDS)
    assert rounds == 0 and hw == opt11.half_width_mm


def test_optimum_is_as_wide_as_the_best_sampled_at_k_80(fig11, opt11):
    """The sampler's best fig11 design at k = 80 (its heights from `sample_designs(fig11,
    80)`, 93 s and 4 GB, too long for the suite), judged here by the certificate, is no
    wider than the optimiser's; with a 0.2 mm coarse step the polish stopped one lattice
    step short (1.430 against 1.435 mm)."""
    d80 = Design.from_heights(fig11, 93.40512102, 1.44439783, 49.25955989, 101.23675739)
    c80 = certify(fig11, d80)
    assert c80.valid and c80.half_width_mm == pytest.approx(1.435)
    assert opt11.half_width_mm >= c80.half_width_mm - 1e-9


def test_optimum_beats_nearby_designs(fig11, opt11_nlp):
    """No design on a small grid around the NLP optimum's heights has a wider window (by
    the rule the NLP models)."""
    h = np.array(list(opt11_nlp.design.heights.values()))
    rng = np.random.default_rng(5)
    designs = []
    for _ in range(12):
        x = h + rng.normal(0, [0.3, 0.3, 2.0, 2.0])
        try:
            designs.append(Design.from_heights(fig11, *x))
        except GripAlignError:
            pass
    from gripalign_opt import certify_many
    valid = [d for d, c in zip(designs, certify_many(fig11, designs, window=False)) if c.valid]
    # judged by the rule the NLP maximises (see _stall_half_width)
    best = _stall_half_width(fig11, [opt11_nlp.design])[0]
    assert np.all(_stall_half_width(fig11, valid) <= best + 0.011)


def test_no_design_when_theta_d_is_past_theta_C(fig11):
    q = fig11.with_theta_d(math.degrees(fig11.theta_C) + 1.0)
    res = optimize_design(q)
    assert not res.success and res.design is None
    assert "theta_C" in res.message
    assert not sample_designs(q, 4, rank=False, progress=False).success


def test_bad_input_is_a_one_line_error(fig11):
    with pytest.raises(GripAlignError, match="problem"):
        optimize_design("fig11")
    with pytest.raises(GripAlignError, match="n_theta"):
        optimize_design(fig11, n_theta=3)
    with pytest.raises(GripAlignError, match="margin_mm"):
        optimize_design(fig11, margin_mm=0)
    for bad in (0, 2.5, True):
        with pytest.raises(GripAlignError, match="seed_k"):
            optimize_design(fig11, seed_k=bad)
    for bad in (0, -1.0, True, "2"):
        with pytest.raises(GripAlignError, match="target_mm"):
            optimize_design(fig11, target_mm=bad)


def test_target_stops_the_search_once_reached(monkeypatch):
    """A target below what the NLP's design reaches: no polish, no second start, and the
    design is still certified in full (its window can exceed the target).  near_theta_c:
    on fig11 the first NLP design that promises a small target is held short of the
    pocket below 0 (offset_response.md item 5), which the NLP does not model, so the
    search rightly goes on there."""
    import gripalign_opt.optimize as om

    def never(*args, **kwargs):
        raise AssertionError("the search went on past the target")

    monkeypatch.setattr(om, "_search", never)
    monkeypatch.setattr(om, "_sampler_seed", never)
    p = load_problem("near_theta_c")
    res = optimize_design(p, target_mm=0.1)
    assert res.success and res.stats.polish_rounds == 0 and res.stats.start == "NLP"
    c = certify(p, res.design)
    assert c.valid and c.half_width_mm >= 0.1
    assert c.offset_window_mm == res.design.certificate.offset_window_mm


def test_pareto_front_is_certified_and_non_dominated(fig11, opt11):
    pf = pareto_front(fig11, opt11, n=4)
    assert len(pf.designs) >= 1
    for d, w, cm in zip(pf.designs, pf.half_width_mm, pf.closure_margin):
        c = certify(fig11, d)
        assert c.valid and c.half_width_mm == pytest.approx(w) and c.closure_margin == pytest.approx(cm)
    for i in range(len(pf.designs)):
        for j in range(len(pf.designs)):
            if i != j:
                assert not (pf.half_width_mm[j] >= pf.half_width_mm[i]
                            and pf.closure_margin[j] > pf.closure_margin[i])
    assert pf.closure_margin.max() >= opt11.design.certificate.closure_margin - 1e-9


def test_compare_table(fig11, opt11):
    cmp_ = compare(fig11, ks=(3,), result=opt11, progress=False)
    assert [r.method for r in cmp_.rows] == ["optimise", "sample"]
    opt, smp = cmp_.rows
    assert opt.half_width_mm == opt11.half_width_mm and opt.time_s == opt11.stats.time_s
    assert opt.half_width_mm >= smp.half_width_mm
    with pytest.raises(GripAlignError, match="result"):
        compare(load_problem("lever"), ks=(3,), result=opt11)
    t = cmp_.table()
    assert "optimised / sampled k=3" in t and "half-width" in t


# ------------------------------------------------------------------ against the sampler
def _sampler_vs_optimizer(problem, k):
    s = sample_designs(problem, k, progress=False)
    o = optimize_design(problem)
    return s, o


@pytest.mark.parametrize("name", ["fig11", "lever", "tall_thin", "near_theta_c"])
def test_embedded_parts_agree_with_the_sampler_at_k20(name):
    p = load_problem(name)
    s = sample_designs(p, 20, rank=False, progress=False)
    # whether a design exists is settled before the polish (it only widens a found design)
    o = optimize_design(p, polish=False)
    if s.success:
        assert o.success, o.message
    if not o.success:
        assert not s.success
    if o.success:
        assert o.design.certificate.valid


def _sampled_best(p, k, floor_mm, cap_mm):
    """The largest half-width (mm) of the sampler's solutions at ``k`` among those of at
    least ``floor_mm``, scanned to ``cap_mm`` (0 if none): a window that holds
    [-floor, floor] is aligned at both ends, so only those designs are scanned."""
    from gripalign_opt.offset import LATTICE_MM, _engine_arrays

    eng = _engine_arrays(p, *sample_designs(p, k, rank=False, progress=False).designs.arrays())
    rows = np.flatnonzero(eng.aligned_both_ways(int(round(floor_mm / LATTICE_MM))))
    return float(np.max(eng.half_widths(cap_mm, rows), initial=0.0))


@pytest.mark.heavy
def test_many_vertices_at_least_the_sampler_at_k20():
    """The 12-vertex part, the one whose windows below 0 the squeeze check cut (before it
    the sampler's best at k = 20 was an island of > 2 mm that the simulation ejected from
    -0.4 mm): the optimiser is at least the sampler's best at k = 20.  Only the sampled
    designs aligned at +-0.8 mm are scanned."""
    p = load_problem("many_vertices")
    o = optimize_design(p)
    assert o.success and o.design.certificate.valid
    # a design wider than 0.8 mm is aligned at +-0.8 mm: only those are scanned, and only
    # to just past the optimiser's half-width (a wider one would fail the claim either way)
    s_hw = _sampled_best(p, 20, 0.8, o.half_width_mm + 0.05)
    assert s_hw > 0.8   # the sampler comes close: the claim has teeth
    assert o.half_width_mm >= s_hw - 0.02, (o.half_width_mm, s_hw)


@pytest.mark.heavy
def test_second_start_reaches_a_basin_the_nlp_misses():
    """Part 16 of seed 7: the NLP's polished design has 1.2 mm and the sampler at k = 3 no
    better start, while the sampler at k = 20 (not a start of the optimiser) has >= 3 mm;
    the second start at k = 10 (``SEED_K``) must bring the optimiser to it."""
    from gripalign_opt._random import random_problem
    from gripalign_opt.offset import LATTICE_MM

    rng = np.random.default_rng(7)
    for _ in range(17):
        p = random_problem(rng)
    cap = RACE_CAP_MM
    s_hw = _sampled_best(p, 20, cap, cap + LATTICE_MM)
    assert s_hw >= cap   # the claim has teeth: the NLP's own start gives 1.2 mm here
    o = optimize_design(p, target_mm=cap)
    assert o.success and o.design.certificate.valid
    assert o.stats.start == "sampler k=10", o.stats.start
    assert o.half_width_mm >= cap - 0.02, o.half_width_mm


#: The race compares half-widths up to this (mm): beyond it both designs are very robust,
#: and scanning windows of 10-20 mm (some random parts have them) would dominate the suite.
RACE_CAP_MM = 3.0
RACE_SEED, RACE_PARTS = 20261213, 30


@pytest.mark.parametrize("i", range(RACE_PARTS))
def test_random_part_race(i):
    """Fixed seed, 30 random parts, one test each (so xdist spreads them): the optimiser
    finds a design whenever the sampler at k = 6 does, and its window is at least the best
    sampled one (to 0.02 mm: two window lattice steps), half-widths capped at RACE_CAP_MM
    (the optimiser asked for the sampler's best, and no more)."""
    from gripalign_opt._random import random_part_race

    _, s_ok, s_hw, o_ok, o_hw, msg = random_part_race(RACE_SEED, i, k=6, cap_mm=RACE_CAP_MM)
    if s_ok:
        assert o_ok, f"part {i}: the sampler found designs, the optimiser: {msg}"
    if not o_ok:
        assert not s_ok
    if s_ok and o_ok:
        assert o_hw >= s_hw - 0.02, f"part {i}: optimised {o_hw} mm, sampled {s_hw} mm"


@pytest.mark.parametrize("i", [1, 3, 17, 28])
def test_random_part_race_on_small_parts(i):
    """Four parts of the race scaled by 1/5 (char_length 9-10 mm; the judge and the
    optimiser work on copies scaled up by 5): the optimiser at least the sampler at k = 6,
    to two lattice steps of the part at full size.  All 30 passed when measured; these
    are the three closest and part 1, where the NLP found nothing while the copy got the
    defaults scaled by 5 (0.1 mm of margin)."""
    from gripalign_opt._random import random_part_race

    _, s_ok, s_hw, o_ok, o_hw, msg = random_part_race(RACE_SEED, i, k=6, cap_mm=0.2 * RACE_CAP_MM,
                                                       scale=0.2)
    if s_ok:
        assert o_ok, f"part {i}: the sampler found designs, the optimiser: {msg}"
    if s_ok and o_ok:
        assert o_hw >= s_hw - 0.004, f"part {i}: optimised {o_hw} mm, sampled {s_hw} mm"


def test_random_race_has_teeth():
    """Most parts of the race have sampled designs, so the race compares designs."""
    from gripalign_opt._random import random_problem

    rng = np.random.default_rng(RACE_SEED)
    found = sum(sample_designs(random_problem(rng), 6, rank=False, progress=False).success
                for _ in range(RACE_PARTS))
    assert found >= 20


class _RecordingBar:
    """A stand-in for a tqdm bar that records what it is told."""

    def __init__(self, total):
        self.total, self.n, self.stages, self.closed = total, 0, [], False

    def update(self, k=1):
        self.n += k

    def set_postfix_str(self, s, refresh=True):
        self.stages.append(s)

    def refresh(self):
        pass

    def close(self):
        self.closed = True


def test_progress_bar_counts_every_step_and_changes_nothing(capsys, monkeypatch):
    """progress=True draws a bar on stderr (tqdm); a step per NLP solve and per phase
    after it, ending full and closed; the result is the same as without it."""
    import gripalign_opt.optimize as optimize
    p = load_problem("fig11")
    quiet = optimize_design(p, polish=False, seed_k=None, progress=False)
    assert capsys.readouterr().err == ""
    loud = optimize_design(p, polish=False, seed_k=None, progress=True)
    err = capsys.readouterr().err
    assert "optimise" in err and "NLP (A, B, B' on e" in err and "certificate" in err
    assert loud.design.heights == quiet.design.heights
    assert loud.design.certificate.offset_window_mm == quiet.design.certificate.offset_window_mm

    bars = []
    monkeypatch.setattr(optimize, "progress_bar", lambda progress, total, **kw: bars.append(
        _RecordingBar(total)) or bars[-1])
    res = optimize_design(p, polish=False, seed_k=None, progress=True)
    (bar,) = bars
    assert bar.closed and bar.n == bar.total == res.stats.starts + 3
    assert sum(s.startswith("NLP (") for s in bar.stages) == res.stats.starts
    assert [s for s in bar.stages if not s.startswith("NLP")] == ["certificate", "polish",
                                                                 "second start"]


def test_progress_bar_shows_on_a_terminal_only(monkeypatch, capsys):
    """progress=None follows whether stderr is a terminal; False never draws; the
    alignability map steps its bar once per angle and closes it."""
    import io
    import sys

    import gripalign_opt.tradeoffs as tradeoffs
    from gripalign_opt._progress import progress_bar

    assert progress_bar(False, 3, "x") is None
    monkeypatch.setattr(sys, "stderr", io.StringIO())      # not a terminal
    assert progress_bar(None, 3, "x") is None
    bar = progress_bar(True, 3, "x")
    bar.update(3)
    bar.close()
    assert bar.n == 3

    bars = []
    monkeypatch.setattr(tradeoffs, "progress_bar", lambda progress, total, desc, unit:
                        bars.append(_RecordingBar(total)) or bars[-1])
    m = tradeoffs.alignability_map(load_problem("fig11"), theta_d_deg=[20.0], progress=True)
    (b,) = bars
    assert b.total == 1 and b.n == 1 and b.closed and m.half_width_mm.size == 1


def test_the_closure_lp_is_built_beside_the_first_nlp_compile():
    """A fresh process: building the first NLP starts the closure LP (cvxpy's import) on a
    thread, and the optimiser's own _lp() then returns that one LP."""
    import subprocess
    import sys

    from gripalign_opt._threads import default_workers
    if default_workers() < 2:
        pytest.skip("one core: the LP is built in the caller")

    code = ("import threading, gripalign_opt.optimize as o, gripalign_opt as g\n"
            "assert o._LP is None\n"
            "o._nlp_for(g.load_problem('fig11'), 29, 0.02)\n"
            "[t.join() for t in threading.enumerate() if t.name == 'gripalign-lp']\n"
            "lp = o._LP\n"
            "assert lp is not None and o._lp() is lp\n"
            "print('ok')\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"


def test_a_small_part_is_optimised_on_the_models_copy():
    """fig11 at a quarter of its size (14 mm) is below offset.MODEL_LENGTH_MM: the optimiser
    works on its copy scaled by 3 and returns a design of the small part itself, certified
    there, in the part's lengths, at least as wide as the sampler's best at k = 6 on the
    small part (the oracle, its own ranking) to a lattice step."""
    from gripalign_opt.offset import LATTICE_MM, _model_scale

    p = load_problem("fig11").scaled(0.25)
    assert _model_scale(p) == 3
    o = optimize_design(p, margin_mm=0.01)
    assert o.success and o.design.problem is p
    c = certify(p, o.design)
    assert c.valid and c.offset_window_mm == o.offset_window_mm
    assert o.stats.margin_mm == pytest.approx(0.01 * 2 ** o.stats.refinements)
    # the NLP's figures are the part's, not the copy's (3x): fig11's tips are below 102 mm
    assert np.all(o.nlp_solution.heights < 0.25 * 110) and o.s_nlp_mm < 0.25 * 2.0
    s = sample_designs(p, 6, progress=False)
    assert s.success
    assert o.half_width_mm >= s.best.certificate.half_width_mm - LATTICE_MM, \
        (o.half_width_mm, s.best.certificate.half_width_mm)
