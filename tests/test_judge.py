"""The judge in array form and the shortcuts the fast sampler shares with it.

Each shortcut is checked against an independent evaluation: the explicit signed minors
against the Trinkle LP, the grouped rolling bounds against the direct formula, the
vectorised theta_E against scipy's brentq on the same determinant, the lazy certificates
of the sampler against ``certify`` on the same design, and the blocked judge against an
unblocked run.
"""

import numpy as np
import pytest
from scipy.optimize import brentq

from gripalign_opt import certify, certify_many, embedded_parts, load_problem
from gripalign_opt._random import random_problem
from gripalign_opt.certificate import _closure_columns
from gripalign_opt.closure import ClosureLP, form_closure_minors, wrench_matrix
from gripalign_opt.geometry import chord_grid
from gripalign_opt.toppling import (RollingTable, _det_cols, _mode_wrenches, theta_E,
                                    theta_E_many, toppling_slacks, toppling_slacks_grid)
import gripalign_opt.sampler as S
from gripalign_opt.errors import GripAlignError

ROLES = ("A", "A_prime", "B", "B_prime")


def _key(d):
    return tuple(round(v, 9) for r in ROLES for v in (d.tips[r].x, d.tips[r].z))


def test_explicit_minors_agree_with_the_lp():
    rng = np.random.default_rng(5)
    lp = ClosureLP()
    n_fc = 0
    for _ in range(300):
        pts = rng.uniform(-1, 1, (4, 2))
        ang = rng.uniform(0, 2 * np.pi, 4)
        nrm = np.column_stack([np.cos(ang), np.sin(ang)])
        W = wrench_matrix(pts, nrm, [0.0, 0.0], 1.0)
        ok, margin = _closure_columns(*[tuple(W[:, k]) for k in range(4)])
        res = lp.solve(W)
        assert bool(ok) == res.form_closure == form_closure_minors(W)
        if ok:
            assert float(margin) == pytest.approx(res.margin, abs=1e-6)
        n_fc += bool(ok)
    assert 20 <= n_fc <= 280


def test_grouped_rolling_bounds_equal_direct_and_pruned():
    rng = np.random.default_rng(3)
    probs = [load_problem(n) for n in embedded_parts()] + [random_problem(rng) for _ in range(2)]
    for p in probs:
        th = np.linspace(0, p.theta_d + 0.05, 120)
        fr = p.friction.grid()
        tab = RollingTable(p, th, fr)
        N = 48
        dA = rng.uniform(0.5, p.vertices[:, 1].max(), N)
        dAp = np.repeat(rng.uniform(0.2, 1.5 * max(p.vertices[-1, 1], 1.0), 4), 12)
        e = np.maximum(chord_grid(p, th, np.broadcast_to(dA[:, None], (N, th.size))).edge_right, 0)
        lo, hi = tab.bounds_grouped(e, dAp)
        it = np.tile(np.arange(th.size), N)
        for prune in (True, False):
            lo2, hi2 = tab.bounds(it, e.reshape(-1), np.repeat(dAp, th.size), prune=prune)
            assert np.array_equal(lo.ravel(), lo2, equal_nan=True)
            assert np.array_equal(hi.ravel(), hi2, equal_nan=True)
        # the sampler's path (few distinct d_A', many pairs) against the direct formula
        g = toppling_slacks_grid(p, th, dA, dAp, table=True)
        d = toppling_slacks(p, np.tile(th, N), np.repeat(dA, th.size), np.repeat(dAp, th.size))
        a, b = g["s15"].ravel(), d["s15"]
        assert np.array_equal(np.isfinite(a), np.isfinite(b))
        assert np.allclose(a[np.isfinite(a)], b[np.isfinite(b)], rtol=0, atol=1e-9)


def _theta_E_brentq(p, d, fr):
    grid = np.linspace(0.0, p.theta_l * (1 - 1e-9), 1441)

    def dc(t, m):
        Wa, Wp, b = _mode_wrenches(p, np.atleast_1d(t), d, fr[m, 0], fr[m, 1])
        return _det_cols(b, Wa, Wp)

    D = dc(grid, slice(None))
    flips = np.sign(D) != np.sign(D[0])
    first = np.where(flips.any(axis=0), np.argmax(flips, axis=0), grid.size)
    k = int(first.min())
    if k == grid.size:
        return p.theta_l
    return min(brentq(lambda t: float(dc(np.array([t]), slice(j, j + 1))[0, 0]),
                      grid[k - 1], grid[k], xtol=1e-14) for j in np.flatnonzero(first == k))


@pytest.mark.parametrize("name", ["fig11", "lever", "near_theta_c"])
def test_theta_E_many_equals_brentq(name):
    p = load_problem(name)
    rng = np.random.default_rng(11)
    d = rng.uniform(0.1, 1.5 * p.vertices[:, 1].max(), 12)
    for fr in (p.friction.grid(), np.array([[0.3, 0.2]]), np.array([[0.05, 0.1], [0.6, 0.3]])):
        many = theta_E_many(p, d, fr)
        ref = np.array([_theta_E_brentq(p, x, fr) for x in d])
        assert np.allclose(many, ref, rtol=0, atol=1e-11)
        # a height's value does not depend on the batch it is computed in
        assert all(theta_E(p, x, fr) == v for x, v in zip(d[:3], many[:3]))


def test_lazy_certificates_equal_certify():
    p = load_problem("fig11")
    res = S.sample_designs(p, 4, progress=False)
    n = len(res.designs)
    assert n > 10 and isinstance(res.designs, S.RankedDesigns)
    picks = [0, n // 2, -1]
    for i in picks:
        d = res.designs[i]
        c = certify(p, d)
        lazy = d.certificate
        assert lazy.valid and c.valid
        assert lazy.margin_mm == pytest.approx(c.margin_mm, abs=1e-12)
        assert lazy.closure_margin == pytest.approx(c.closure_margin, abs=1e-12)
        assert lazy.offset_window_mm == pytest.approx(c.offset_window_mm, abs=1e-9)
        assert [x.name for x in lazy.conditions] == [x.name for x in c.conditions]
        assert lazy.to_dict()["conditions"] == c.to_dict()["conditions"]
    # the sequence behaves like a tuple: slices, iteration, the ranking arrays
    assert [_key(d) for d in res.designs[:3]] == [_key(res.designs[i]) for i in range(3)]
    assert len(list(res.designs)) == n
    hw = res.designs.half_width_mm
    assert np.all(np.diff(hw) <= 0)
    assert hw[0] == pytest.approx(res.best.certificate.half_width_mm)
    with pytest.raises(IndexError):
        res.designs[n]



@pytest.mark.heavy
@pytest.mark.parametrize("cap", [None, 0.6])
def test_half_widths_equal_the_windows_ends(cap):
    """The ranking's half-widths (both ends scanned together, the nearer one bisected)
    against min(-lo, hi) of the full window scan, on every sampled solution."""
    from gripalign_opt.offset import (DEFAULT_RESOLUTION_DEG, _half_width_arrays,
                                      _WindowEngine, _default_reach_mm)

    rng = np.random.default_rng(21)
    problems = [load_problem(n) for n in ("fig11", "lever")]
    problems += [random_problem(rng) for _ in range(2)]
    n = 0
    for p in problems:
        res = S.sample_designs(p, 4, rank=False, progress=False)
        if not res.success:
            continue
        H, O = res.designs.arrays()
        ok = np.ones(len(H), dtype=bool)
        eng = _WindowEngine(p, H, O, ok, DEFAULT_RESOLUTION_DEG, p.friction.grid())
        reach = _default_reach_mm(p) if cap is None else cap
        lo, hi = eng.windows(reach)        # what _window_arrays(p, H, O, ok, max_mm=cap) runs
        hw = _half_width_arrays(p, H, O, ok, max_mm=cap)
        assert np.array_equal(hw, np.maximum(0.0, np.minimum(-lo, hi)))
        # top=True (an argmax): the same largest half-width on the same designs, and the
        # others at most their exact half-width (this engine's caches make it cheap)
        top = eng.half_widths(reach, top=True)
        assert top.max() == hw.max()
        assert np.array_equal(np.flatnonzero(top == top.max()), np.flatnonzero(hw == hw.max()))
        assert np.all(top <= hw)
        n += len(H)
        asym = np.abs(lo + hi) > 0.1   # designs whose far end the fast scan skips
        assert asym.sum() > 0.1 * len(H) or cap is not None
    assert n > 300

@pytest.mark.parametrize("rank", [False, True])
def test_blocked_judge_gives_the_unblocked_result(monkeypatch, rank):
    p = load_problem("lever")
    whole = S.sample_designs(p, 4, rank=rank, progress=False)
    n = len(whole.designs)
    monkeypatch.setattr(S, "_JUDGE_CHUNK", 7 if not rank else -(-n // 3))
    blocked = S.sample_designs(p, 4, rank=rank, progress=False)
    assert len(blocked.designs) == n > 14
    assert [_key(d) for d in whole.designs] == [_key(d) for d in blocked.designs]
    assert np.array_equal(whole.designs.half_width_mm, blocked.designs.half_width_mm,
                          equal_nan=True)
    assert np.array_equal(whole.designs.margin_mm, blocked.designs.margin_mm)


def test_certify_many_does_not_depend_on_the_batch():
    p = load_problem("fig11")
    designs = list(S.sample_designs(p, 4, rank=False, progress=False).designs)[:40]
    together = certify_many(p, designs, window=False)
    for d, c in zip(designs[::7], together[::7]):
        alone = certify(p, d, window=False)
        assert alone.to_dict() == c.to_dict()


def test_bounded_chord_cache_gives_the_same_windows(monkeypatch):
    """The window engine empties its chord-end cache when it is full: same windows."""
    import gripalign_opt.offset as O
    p = load_problem("fig11")
    res = S.sample_designs(p, 4, progress=False)
    designs = list(res.designs)
    full = O.window_batch(p, designs)
    monkeypatch.setattr(O, "_X_CACHE_FLOATS", 1)  # 64 rows: emptied many times
    small = O.window_batch(p, designs)
    assert np.array_equal(full[0], small[0]) and np.array_equal(full[1], small[1])
    assert np.array_equal(full[1], [d.certificate.offset_window_mm[1] for d in designs])


def test_grouped_bounds_with_upper_lines_equal_the_padded_table():
    """Past theta_C some rolling bounds are upper bounds, and some edges are never visible:
    the grouped evaluation (on the visible edges' lines) equals the padded table's."""
    n_upper = 0
    for seed in (20, 64):
        rng = np.random.default_rng(seed)
        p = random_problem(rng)
        th = np.linspace(0.0, min(0.99 * p.theta_l, p.theta_C + 0.3), 90)
        tab = RollingTable(p, th, p.friction.grid())
        assert tab._sub.size < p.n          # padding on the edges never visible
        n_upper += tab._upper
        N = 40
        dA = np.random.default_rng(seed + 1).uniform(0.5, p.vertices[:, 1].max(), N)
        dAp = np.repeat(np.random.default_rng(seed + 2).uniform(0.2, 8.0, 4), 10)
        e = np.maximum(chord_grid(p, th, np.broadcast_to(dA[:, None], (N, th.size))).edge_right, 0)
        lo, hi = tab.bounds_grouped(e, dAp)
        lo2, hi2 = tab.bounds(np.tile(np.arange(th.size), N), e.reshape(-1),
                              np.repeat(dAp, th.size), prune=False)
        assert np.array_equal(lo.ravel(), lo2, equal_nan=True)
        assert np.array_equal(hi.ravel(), hi2, equal_nan=True)
        assert np.isfinite(hi).any()        # some upper bound is finite: the lines were used
    assert n_upper == 2


def _two_call_table(p, theta, fr):
    """The rolling table as it was built before the one-pass builder: ``_rolling_pieces``
    at d_A' = 0 and 1, lines ``r0 + d (r1 - r0)`` masked by the kinds at 0."""
    from gripalign_opt.toppling import _BAD, _LOWER, _UPPER, _poles_in_box, _rolling_pieces

    direct = theta >= p.theta_C
    tt = theta[~direct]
    sub = np.flatnonzero(np.any(np.sin(tt[:, None] + p.psi[None, :]) > 1e-12, axis=0))
    r0, k0 = _rolling_pieces(p, tt, 0.0, fr, edges=sub)
    r1, k1 = _rolling_pieces(p, tt, 1.0, fr, edges=sub)
    T, M, Es, P = r0.shape
    shape = (T, p.n, M * P)
    lo0, lo1 = np.full(shape, -np.inf), np.zeros(shape)
    hi0, hi1 = np.full(shape, np.inf), np.zeros(shape)
    bad = np.ones((T, p.n), dtype=bool)
    with np.errstate(invalid="ignore"):
        # (T, M, Es, P) -> (T, Es, P, M): the table's order, piece outer, friction inner
        c0 = r0.transpose(0, 2, 3, 1).reshape(T, Es, P * M)
        c1 = (r1 - r0).transpose(0, 2, 3, 1).reshape(T, Es, P * M)
        kind = k0.transpose(0, 2, 3, 1).reshape(T, Es, P * M)
        lo0[:, sub] = np.where(kind == _LOWER, c0, -np.inf)
        lo1[:, sub] = np.where(kind == _LOWER, c1, 0.0)
        hi0[:, sub] = np.where(kind == _UPPER, c0, np.inf)
        hi1[:, sub] = np.where(kind == _UPPER, c1, 0.0)
    bad[:, sub] = np.any(kind == _BAD, axis=-1)
    bad |= _poles_in_box(p, tt, fr[:, 0], fr[:, 1])[:, None]
    d = direct.copy()
    d[~direct] = ~np.all(k0 == k1, axis=(1, 2, 3))
    return lo0, lo1, hi0, hi1, bad, d


def test_one_pass_table_equals_two_calls_of_the_pieces():
    """The one-pass builder gives the table of two direct evaluations bit for bit, on
    grids before and past theta_C (where some angles are evaluated directly)."""
    rng = np.random.default_rng(13)
    probs = [load_problem(n) for n in embedded_parts()] + [random_problem(rng) for _ in range(6)]
    n_direct = 0
    for p in probs:
        for th in (np.linspace(0.0, p.theta_d, 90),
                   np.linspace(0.0, min(0.99 * p.theta_l, p.theta_C + 0.3), 90)):
            for fr in (p.friction.grid(), np.array([[0.3, 0.2]])):
                tab = RollingTable(p, th, fr)
                ref = _two_call_table(p, th, fr)
                got = (tab.lo0, tab.lo1, tab.hi0, tab.hi1, tab.bad, tab.direct)
                for a, b in zip(got, ref):
                    assert np.array_equal(a, b, equal_nan=True)
                n_direct += int(tab.direct.sum())
    assert n_direct > 0


def test_engine_rows_and_both_ways_match_the_full_scans():
    """The window engine asked about some designs only (the polish's round) gives the
    numbers of the full scans for those designs, and its verdict at +-j offsets is
    offset_response's."""
    from gripalign_opt.offset import _engine, half_width_batch, offset_response, window_batch

    p = load_problem("fig11")
    ds = list(S.sample_designs(p, 4, rank=False, progress=False).designs)
    rows = np.arange(0, len(ds), 3)
    eng = _engine(p, ds)
    hw = eng.half_widths(2.0, rows)
    lo, hi = eng.windows(2.0, rows)
    full_hw = half_width_batch(p, ds, max_mm=2.0)
    full_lo, full_hi = window_batch(p, ds, max_mm=2.0)
    assert np.array_equal(hw[rows], full_hw[rows]) and np.all(hw[np.setdiff1d(
        np.arange(len(ds)), rows)] == 0)
    assert np.array_equal(lo[rows], full_lo[rows]) and np.array_equal(hi[rows], full_hi[rows])
    both = _engine(p, ds).aligned_both_ways(60)
    expect = [offset_response(p, d, 0.3).aligned and offset_response(p, d, -0.3).aligned
              for d in ds]
    assert list(both) == expect and 0 < sum(expect) < len(ds)


def test_cached_path_two_gives_the_uncached_windows():
    """Path 2 of the continuation is cached by what it depends on (not per design): the
    windows equal those of an engine that computes it for every design, and
    offset_response (one design, nothing cached) agrees at each window's top end.  Part 10
    of the random race at k = 6: there, leaving F's height or F2's combination out of the
    cache's key changes 66 or 44 window ends."""
    from gripalign_opt._random import random_problem
    from gripalign_opt.offset import LATTICE_MM, _engine, offset_response

    rng = np.random.default_rng(20261213)
    for _ in range(11):
        p = random_problem(rng)
    ds = list(S.sample_designs(p, 6, rank=False, progress=False).designs)
    cached = _engine(p, ds)
    lo, hi = cached.windows(3.0)
    assert cached._p2c is not None and cached._p2c.n > 0   # path 2 was asked for
    plain = _engine(p, ds)
    plain._p2c = None
    assert all(np.array_equal(a, b) for a, b in zip((lo, hi), plain.windows(3.0)))
    ends = [(d, h) for d, h in zip(ds, hi) if 0 < h < 3.0][::20]
    assert len(ends) >= 5
    for d, h in ends:
        assert offset_response(p, d, h).aligned
        assert not offset_response(p, d, h + LATTICE_MM).aligned


@pytest.mark.parametrize("cap", [0, 2_000, 10**9], ids=["sorted", "dense-then-sorted", "dense"])
def test_engine_cache_forms_return_what_was_computed(monkeypatch, cap):
    """The window engine's cache, in its dense form, its sorted form and switching from
    one to the other when the dense block outgrows its budget: every look-up returns the
    value computed for its (id, offset), and each key is computed once, in one batch."""
    import gripalign_opt.offset as O

    monkeypatch.setattr(O, "_DENSE_BYTES", cap)
    rng = np.random.default_rng(5)
    c = O._Cache(2, n_ids=7)
    seen: set[tuple[int, int]] = set()
    dense_used = False
    for reach in (5, 12, 40, 90, 30):       # the offsets asked spread, then shrink
        ids = rng.integers(0, 7, 300)
        js = rng.integers(-reach, reach + 1, 300)

        def compute(sel):
            keys = list(zip(ids[sel].tolist(), js[sel].tolist()))
            assert len(set(keys)) == len(keys) and not seen & set(keys)
            seen.update(keys)
            return np.column_stack([ids[sel] * 1000.0 + js[sel], -js[sel] * 0.5])
        got = c.get_at(ids, js, compute)
        assert np.array_equal(got, np.column_stack([ids * 1000.0 + js, -js * 0.5]))
        dense_used |= c._vals is not None
        assert c.n == len(seen)
    assert dense_used == (cap > 0)
    assert (c._n_ids is None) == (cap < 10**9)     # the middle budget ends sorted


def test_path_two_cache_keeps_where_path_one_ended():
    """Path 2 starts where path 1 ended, so that index is part of its cache key.  Part 11
    of the random race at k = 6 has designs that share F's height, F2's combination and
    the offset but leave path 1 at different points: the outcomes and final angles of
    every design at 0.75, 1.5 and 2.25 mm equal those of an engine that computes path 2
    for every design.  (Dropping the index from the key changes 14 final angles here.)"""
    from gripalign_opt._random import random_problem
    from gripalign_opt.offset import _engine

    rng = np.random.default_rng(20261213)
    for _ in range(12):
        p = random_problem(rng)
    ds = list(S.sample_designs(p, 6, rank=False, progress=False).designs)
    rows = np.repeat(np.arange(len(ds)), 3)
    js = np.tile(np.array([150, 300, 450]), len(ds))
    cached = _engine(p, ds)
    code, final, _ = cached.evaluate(rows, js)
    assert cached._p2c is not None and cached._p2c.n > 0
    plain = _engine(p, ds)
    plain._p2c = None
    code0, final0, _ = plain.evaluate(rows, js)
    assert np.array_equal(code, code0) and np.array_equal(final, final0)


def test_cached_path_points_give_the_uncached_outcomes():
    """The engine caches the continuation's path points by the path's tips, its stride
    and the point's offset (a point's record depends on the next point too, which those
    fix): the outcomes and final angles of every design at offsets on and off the path
    strides of 0.05, 0.1 and 0.2 mm (0.05 to 3.45 mm) equal those of an engine that computes every path's
    points.  (Part 4 of the random race at k = 6: leaving the stride out of the key changes
    150 outcomes here.)"""
    from gripalign_opt._random import random_problem
    from gripalign_opt.offset import _engine

    rng = np.random.default_rng(20261213)
    for _ in range(5):
        p = random_problem(rng)
    ds = list(S.sample_designs(p, 6, rank=False, progress=False).designs)
    offsets = np.concatenate([np.arange(10, 700, 10), [37, 163, 333, 517]])
    rows = np.repeat(np.arange(len(ds)), offsets.size)
    js = np.tile(offsets, len(ds))
    cached = _engine(p, ds)
    code, final, _ = cached.evaluate(rows, js)
    assert cached._e1[0].n + cached._e1[1].n > 0 and cached._e2.n > 0
    plain = _engine(p, ds)
    plain._e1 = plain._e2 = None
    code0, final0, _ = plain.evaluate(rows, js)
    assert np.array_equal(code, code0) and np.array_equal(final, final0, equal_nan=True)
    assert len(set(code0.tolist())) >= 4


def test_half_width_progress_counts_two_units_per_design():
    from gripalign_opt.offset import _engine

    p = load_problem("fig11")
    ds = list(S.sample_designs(p, 4, rank=False, progress=False).designs)
    units: list[float] = []
    hw = _engine(p, ds).half_widths(3.0, progress=units.append)
    assert np.array_equal(hw, _engine(p, ds).half_widths(3.0))
    assert sum(units) == pytest.approx(2 * len(ds)) and len(units) > 4


def test_ranking_in_worker_threads_is_the_ranking(monkeypatch):
    """Over worker threads sharing one engine (each a chunk of designs by A' height), the
    half-widths and the ranked order are those of one thread; the progress units add up."""
    import gripalign_opt.offset as OF

    p = load_problem("lever")
    one = S.sample_designs(p, 5, progress=False, workers=1)
    n = len(one.designs)
    monkeypatch.setattr(OF, "_PARALLEL_MIN", n // 3)   # three groups
    three = S.sample_designs(p, 5, progress=False, workers=3)
    assert n > 500
    assert np.array_equal(one.designs.half_width_mm, three.designs.half_width_mm)
    assert np.array_equal(one.designs.tip_indices(), three.designs.tip_indices())
    H, O = one.designs.arrays()
    units: list[float] = []
    hw = OF._half_width_arrays(p, H, O, np.ones(n, dtype=bool), workers=3,
                               progress=units.append)
    assert np.array_equal(np.sort(hw)[::-1], one.designs.half_width_mm)
    assert sum(units) == pytest.approx(2 * n)


def test_a_stopped_worker_stops_the_others(monkeypatch):
    """A worker that fails (as Ctrl-C does in the waiting thread) stops the other worker at
    its next block of the shared engine: the error comes out, the other worker ends by the
    stop (not by finishing its ranking), and no thread is left running."""
    import threading

    import gripalign_opt.offset as OF

    p = load_problem("lever")
    H, O = S.sample_designs(p, 5, rank=False, progress=False).designs.arrays()
    monkeypatch.setattr(OF, "_PARALLEL_MIN", len(H) // 2)
    monkeypatch.setattr(OF, "_EVAL_ROWS", 32)   # a few hundred blocks per worker
    calls, stopped = [], []
    real_evaluate, real_check = OF._WindowEngine._evaluate, OF._WindowEngine._check_stop

    def evaluate(self, rows, js):
        calls.append(threading.get_ident())
        if len(calls) == 20:
            raise KeyboardInterrupt
        return real_evaluate(self, rows, js)

    def check(self):
        try:
            real_check(self)
        except OF._Stopped:
            stopped.append(threading.get_ident())
            raise
    monkeypatch.setattr(OF._WindowEngine, "_evaluate", evaluate)
    monkeypatch.setattr(OF._WindowEngine, "_check_stop", check)
    before = threading.active_count()
    with pytest.raises(KeyboardInterrupt):
        OF._half_width_arrays(p, H, O, np.ones(len(H), dtype=bool), workers=2)
    assert threading.active_count() == before
    assert len(set(calls)) == 2 and len(stopped) == 1 and stopped[0] != calls[19]


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "2"])
def test_sampler_workers_must_be_a_positive_integer(bad):
    with pytest.raises(GripAlignError, match="workers"):
        S.sample_designs(load_problem("fig11"), 3, workers=bad, progress=False)


def test_speculative_bisection_is_the_bisection(monkeypatch):
    """On a few designs the engine asks for every lattice point inside a bisection's
    interval at once and replays the bisection on those verdicts: the same answers as
    bisecting call by call, for intervals of 2 to 10 lattice steps around window ends."""
    from gripalign_opt import offset as OF

    p = load_problem("fig11")
    ds = list(S.sample_designs(p, 4, rank=False, progress=False).designs)
    lo, hi = OF._engine(p, ds).windows(3.0)
    keep = np.flatnonzero((lo < 0) & (-lo < 3.0) & (0 < hi) & (hi < 3.0))[:24]
    ds, lo, hi = [ds[i] for i in keep], lo[keep], hi[keep]
    rows = np.arange(len(ds))
    rng = np.random.default_rng(5)
    moved = 0
    for sign, end in ((-1, -lo), (1, hi)):
        e = np.round(end / OF.LATTICE_MM).astype(int)   # the last aligned lattice index
        gap = rng.integers(2, 11, rows.size)
        a = np.maximum(e - rng.integers(0, gap), 0)
        b = a + gap
        monkeypatch.setattr(OF, "_SPECULATE_KEYS", 0)
        plain = OF._engine(p, ds)._bisect(rows, sign, a, b)
        monkeypatch.setattr(OF, "_SPECULATE_KEYS", 10**6)
        spec = OF._engine(p, ds)._bisect(rows, sign, a, b)
        assert np.array_equal(plain, spec)
        moved += int(np.sum((plain > a) & (plain < b - 1)))
    assert moved >= 10   # answers strictly inside the intervals: the replay has teeth


def test_distinct_rows_equal_numpys_unique_rows():
    """The window engine's and the judge's distinct rows (per-column ids) are the rows and
    the inverse of ``np.unique(axis=0)``, on floats with repeats and on integer ids."""
    from gripalign_opt._distinct import distinct_rows, unique_rows

    rng = np.random.default_rng(17)
    for n in (0, 1, 7, 5000):
        a = rng.choice(rng.uniform(-3.0, 50.0, 40), n)
        b = rng.integers(0, 9, n)
        c = rng.choice(np.array([0.5, 1e-12, 3.25, 1e6]), n)
        M = np.column_stack([a, b, c])
        first, inv = distinct_rows(a, b, c)
        u, ref = np.unique(M, axis=0, return_inverse=True)
        assert np.array_equal(M[first], u)
        assert np.array_equal(inv, ref.reshape(-1))
        assert np.array_equal(M[first][inv], M)
        rows, inv2 = unique_rows(a, b, c)
        assert np.array_equal(rows, u) and np.array_equal(inv2, ref.reshape(-1))


@pytest.mark.parametrize("form", ["dense", "switching", "bounded"])
def test_a_cache_shared_by_threads_returns_what_was_computed(monkeypatch, form):
    """Threads sharing one engine cache (look-ups and insertions under its lock, the
    misses computed outside it, the dense block growing or turning sorted meanwhile,
    the bounded form emptied meanwhile): every value returned is the closed form of its
    (id, offset)."""
    import threading
    import time

    import gripalign_opt.offset as O

    if form == "switching":
        monkeypatch.setattr(O, "_DENSE_BYTES", 40_000)
    c = O._Cache(2, limit=150) if form == "bounded" else O._Cache(2, n_ids=50)
    errors: list[str] = []

    def f(ids, js):
        return np.column_stack([ids * 1000.0 + js, np.sin(ids + 0.01 * js)])

    def work(seed):
        rng = np.random.default_rng(seed)
        for _ in range(60):
            ids = rng.integers(0, 50, 200)
            js = rng.integers(-300, 300, 200)

            def compute(sel):
                time.sleep(0.0005)   # let the other threads in while the misses compute
                return f(ids[sel], js[sel])
            got = c.get_at(ids, js, compute, col=None if seed % 2 else 1)
            want = f(ids, js) if seed % 2 else f(ids, js)[:, 1]
            if not np.array_equal(got, want):
                errors.append(f"thread {seed}")
    threads = [threading.Thread(target=work, args=(s,)) for s in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    assert (c._n_ids is None) == (form != "dense")


def test_a_big_sparse_dense_block_turns_sorted(monkeypatch):
    """A dense block past ``_SPARSE_BYTES`` with under ``_MIN_FILL`` of its cells filled
    (each id asked at a few offsets) moves to the sorted form, with the same values."""
    import gripalign_opt.offset as O

    monkeypatch.setattr(O, "_SPARSE_BYTES", 10_000)
    c = O._Cache(1, n_ids=100)
    ids = np.arange(100)
    for j in range(0, 400, 20):   # 20 offsets, each id at one of them
        sel = ids[(ids % 20) == j // 20]
        got = c.get(sel, np.full(sel.size, j), lambda i, d: (i + d)[:, None], 0)
        assert np.array_equal(got, sel + j * O.LATTICE_MM)
    assert c._n_ids is None and c.n == 100


def test_the_search_in_threads_and_blocks_is_the_search(monkeypatch):
    """The fast search's closure test in small blocks on two threads gives the solutions
    of one block in one thread, in the same order, and the same stage counts; the judge
    that takes the search's closure margins gives those it computes itself."""
    p = load_problem("lever")
    one = S.sample_designs(p, 5, rank=False, progress=False, workers=1)
    monkeypatch.setattr(S, "_CLOSURE_BLOCK", 37)
    monkeypatch.setattr(S, "_JUDGE_CHUNK", 101)
    two = S.sample_designs(p, 5, rank=False, progress=False, workers=2)
    assert len(one.designs) > 500
    assert np.array_equal(one.designs.tip_indices(), two.designs.tip_indices())
    assert one.stats.closure_checks == two.stats.closure_checks
    assert np.array_equal(one.designs.closure_margin, two.designs.closure_margin)
    pts = S.sample_points(p, 5)
    sols = one.designs.tip_indices()
    P, E, W = S._solution_arrays(pts, sols)
    fr = p.friction.grid()
    from gripalign_opt.certificate import _closure_arrays, _judge
    ok, margin = _closure_arrays(p, P, E)
    v = _judge(p, P, E, W, resolution_deg=S.DEFAULT_RESOLUTION_DEG, friction=fr,
               known={"closure": (ok, margin)})
    w = _judge(p, P, E, W, resolution_deg=S.DEFAULT_RESOLUTION_DEG, friction=fr)
    assert np.array_equal(v.closure_margin, w.closure_margin) and v.valid.all()


def test_search_memo_gives_closure_only_for_its_own_run_of_solutions():
    p = load_problem("fig11")
    pts = S.sample_points(p, 4)
    th = S.theta_grid(p.theta_d, S.DEFAULT_RESOLUTION_DEG)
    fr = p.friction.grid()
    sols, *_, memo = S._fast(p, pts, th, fr, None)
    assert "closure" in memo.known(sols[3:9], th, fr, 3)
    assert "closure" not in memo.known(sols[3:9], th, fr, 4)
    assert "closure" not in memo.known(sols[3:9], th, fr)


def test_rank_order_is_numpys_lexsort():
    """The ranking's order (stable sorts, the half-widths by lattice index) is
    ``np.lexsort`` of (half-width, margin_mm, closure_margin) descending, with ties,
    half-widths off the lattice and NaN."""
    rng = np.random.default_rng(11)
    for n in (0, 1, 2, 300, 5000):
        hw = np.round(rng.integers(0, 40, n) * 0.005, 9)
        mm = rng.choice([0.02, 0.5, 1.0], n)
        cm = rng.choice([0.1, 0.2], n)
        for h in (hw, hw + 1e-4, np.where(rng.random(n) < 0.2, np.nan, hw),
                  np.where(rng.random(n) < 0.2, 200.0, hw)):
            assert np.array_equal(S._rank_order(h, mm, cm), np.lexsort((-cm, -mm, -h)))


def test_sorted_unique_is_numpys_unique():
    from gripalign_opt._distinct import sorted_unique

    rng = np.random.default_rng(4)
    cases = [rng.choice(rng.uniform(-5, 5, 30), 5000), rng.uniform(0, 1, 3000),
             np.tile([1.0, np.nan, 2.0], 2000), rng.integers(0, 5, 4000),
             np.array([3.0, 1.0]), np.zeros(0), rng.choice([0.5, 1e-12, 3.25], (800, 4))]
    for x in cases:
        u, inv = sorted_unique(x)
        u2, inv2 = np.unique(x, return_inverse=True)
        assert np.array_equal(u, u2, equal_nan=True)
        assert np.array_equal(inv, inv2.reshape(-1)) and inv.dtype == np.int64


def test_rolling_table_envelopes_are_built_once_for_threads():
    """Threads asking a new problem's rolling table at once get one table and one set of
    envelopes (the others wait for it), equal to those built in one thread."""
    import threading

    from gripalign_opt.toppling import _TABLES, rolling_table

    p = load_problem("lever")
    th = np.linspace(0.0, p.theta_d, 40)
    fr = p.friction.grid()
    got: list = []

    def ask():
        tab = rolling_table(p, th, fr)
        got.append((tab, tab._envelopes()))
    threads = [threading.Thread(target=ask) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len({id(t) for t, _ in got}) == 1 and len({id(e) for _, e in got}) == 1
    _TABLES.clear()
    alone = RollingTable(p, th, fr)._envelopes()
    for a, b in zip(got[0][1], alone):
        assert np.array_equal(a.c0, b.c0) and np.array_equal(a.c1, b.c1)
        assert np.array_equal(a.count, b.count)


def test_misses_read_dense_and_written_after_the_block_turned_sorted():
    """The race of two threads: a call reads its misses from the dense block (found in
    the order they come, not sorted), another thread turns the block sorted, then the
    first call stores its results: the sorted keys stay sorted and every look-up after
    gives the value computed for its key."""
    import gripalign_opt.offset as O

    c = O._Cache(1, n_ids=20)
    ids = np.array([7, 3, 19, 3, 0, 11])
    js = np.array([5, -2, 8, -2, 1, 5])
    c.get_at(np.array([2]), np.array([0]), lambda sel: np.array([[2000.0]]))
    _, miss, first, inv = c._read(ids, js, None)
    sel = miss[first]
    assert list(ids[sel]) != sorted(ids[sel])       # the unsorted order of the race
    c._to_sorted()
    c._write(ids[sel], js[sel], (ids[sel] * 1000.0 + js[sel])[:, None])
    assert np.all(np.diff(c.keys) > 0)
    q_ids, q_js = np.array([0, 2, 3, 7, 11, 19]), np.array([1, 0, -2, 5, 5, 8])
    got = c.get_at(q_ids, q_js, lambda sel: pytest.fail("all were stored"), 0)
    assert np.array_equal(got, q_ids * 1000.0 + q_js)


def test_thread_map_raises_the_first_error_without_waiting_for_earlier_items():
    """An error in a later item comes out while an earlier one still runs: ``on_error``
    tells the running item to stop, and the map returns in order otherwise."""
    import threading
    import time

    from gripalign_opt._threads import thread_map

    stop = threading.Event()
    ended_by_stop = []

    def fn(x):
        if x == 1:
            raise ValueError("item 1")
        ended_by_stop.append(stop.wait(10.0))
        return x

    t0 = time.perf_counter()
    with pytest.raises(ValueError, match="item 1"):
        thread_map(fn, [0, 1], 2, on_error=stop.set)
    assert time.perf_counter() - t0 < 5.0 and ended_by_stop == [True]
    assert thread_map(lambda x: x * x, range(7), 3) == [x * x for x in range(7)]
