"""Rolling function, theta_E and the pushing phase against brute-force mechanics."""

import math

import numpy as np
import pytest

from gripalign_opt import load_problem
from gripalign_opt._random import random_problem
from gripalign_opt.geometry import chord, com_position
from gripalign_opt.problem import Friction, Problem
from gripalign_opt.toppling import (pushing_slack, rolling_bounds, rolling_function,
                                    rolling_multipliers, theta_E, toppling_slacks)


def _intersect(p, u, q, v):
    s, _ = np.linalg.solve(np.array([[u[0], -v[0]], [u[1], -v[1]]]), q - p)
    return p + s * u


def _moment(point, force, about):
    r = point - about
    return r[0] * force[1] - r[1] * force[0]


def _triangle(p, theta, dAp, mu_s, mu_t):
    """P0, P1, P2 of Fig. 5 built from line intersections; the A' slip by finite difference."""
    phi = p.omega + theta
    q = np.array([dAp / math.tan(phi), dAp])
    # distance of the A' contact from P along e_n, and its change with theta
    s = lambda t: dAp / math.sin(p.omega + t)
    moving_away = s(theta + 1e-6) > s(theta - 1e-6)
    n_ang = phi - math.pi / 2
    beta = n_ang + (1 if moving_away else -1) * math.atan(mu_t)
    ua = np.array([math.cos(beta), math.sin(beta)])
    up = np.array([-math.sin(math.atan(mu_s)), math.cos(math.atan(mu_s))])
    t = com_position(p, theta)[0, 0]
    vert = np.array([0.0, 1.0])
    P0 = _intersect(np.zeros(2), up, q, ua)
    P1 = _intersect(np.zeros(2), up, np.array([t, 0.0]), vert)
    P2 = _intersect(q, ua, np.array([t, 0.0]), vert)
    return P0, P1, P2


def _cases():
    rng = np.random.default_rng(7)
    probs = [load_problem(n) for n in ("fig11", "tall_thin", "many_vertices", "near_theta_c")]
    probs += [random_problem(rng) for _ in range(25)]
    out = []
    for p in probs:
        for _ in range(8):
            th = rng.uniform(0.01, 0.97) * min(p.theta_C, p.theta_l)
            dAp = rng.uniform(0.5, 0.9 * max(p.vertices[-1, 1], 1.0))
            mu_s = math.tan(rng.uniform(0.5, 1.0) * p.friction.alpha_s_max + 1e-3)
            mu_t = math.tan(rng.uniform(*p.friction.alpha_t))
            out.append((p, th, dAp, mu_s, mu_t))
    return out


def test_rolling_function_is_the_triangle_construction():
    """Just above H_i* the f_l line passes above P0, P1, P2; just below it does not."""
    checked = 0
    for p, th, dAp, mu_s, mu_t in _cases():
        H = rolling_function(p, th, dAp, mu_s=mu_s, mu_t=mu_t)[0]
        hi = rolling_bounds(p, th, dAp, np.array([[mu_s, mu_t]]), cone="left").hi[0]
        P = _triangle(p, th, dAp, mu_s, mu_t)
        for i in range(p.n):
            if not np.isfinite(H[i]) or H[i] <= 0 or np.isfinite(hi[i]):
                continue
            xi = th + p.psi[i]
            g = xi + math.pi / 2 + math.atan(mu_t)
            f = np.array([math.cos(g), math.sin(g)])
            Vi = p.vertices[i] @ np.array([[math.cos(th), math.sin(th)],
                                           [-math.sin(th), math.cos(th)]])
            d = 1e-6 * max(1.0, abs(H[i]))

            def point(h):
                return np.array([Vi[0] + (h - Vi[1]) / math.tan(xi), h])

            above = [_moment(point(H[i] + d), f, Pk) for Pk in P]
            below = [_moment(point(H[i] - d), f, Pk) for Pk in P]
            assert min(above) > 0, (p.name, th, i)
            assert min(below) < 0, (p.name, th, i)
            checked += 1
    assert checked > 200


def test_rolling_bounds_match_the_force_balance():
    """A 3x3 force/moment balance: all magnitudes positive exactly inside the bounds."""
    rng = np.random.default_rng(3)
    n_in = n_out = 0
    for p, th, dAp, mu_s, mu_t in _cases():
        for side in (1.0, -1.0):
            for _ in range(3):
                h = rng.uniform(0.5, 1.05 * p.vertices[:, 1].max())
                e = chord(p, th, h).edge_right[0]
                if e < 0:
                    continue
                rb = rolling_bounds(p, th, dAp, np.array([[mu_s, mu_t]]), cone="both",
                                    worst=False)
                lam = rolling_multipliers(p, th, dAp, h, mu_s, mu_t, side)
                # per-side bounds: recompute with only this side via 'left' or the difference
                lo_l = rolling_bounds(p, th, dAp, np.array([[mu_s, mu_t]]), cone="left").lo[0, e]
                lo_b, hi_b = rb.lo[0, 0, e], rb.hi[0, 0, e]
                if side > 0:
                    inside = lo_l < h < rolling_bounds(p, th, dAp, np.array([[mu_s, mu_t]]),
                                                       cone="left").hi[0, e]
                    if min(abs(h - lo_l), 1.0) < 1e-7:
                        continue
                    assert inside == bool(np.all(lam > 0))
                    n_in += inside
                    n_out += not inside
                else:
                    # both sides positive inside the two-sided bounds
                    if lo_b < h < hi_b:
                        assert np.all(lam > 0)
    assert n_in > 20 and n_out > 20


def test_paper_equations_2_to_9_with_corrected_z_p2():
    p = load_problem("fig11")
    for th_deg, dAp, a_s, a_t in [(10, 5, 10, 5), (20, 9, 8, 3), (3, 2, 10, 1)]:
        th = math.radians(th_deg)
        mu_s, mu_t = math.tan(math.radians(a_s)), math.tan(math.radians(a_t))
        P0, P1, P2 = _triangle(p, th, dAp, mu_s, mu_t)
        phi, t = p.omega + th, p.rho * math.cos(p.eta + th)
        al_t, al_s = math.radians(a_t), math.radians(a_s)
        z_p2 = dAp + (dAp / math.tan(phi) - t) / math.tan(phi + al_t)   # corrected eq. 7
        assert P2 == pytest.approx([t, z_p2])
        assert P1 == pytest.approx([t, -t / mu_s])                        # eqs. 4-5
        r01 = (z_p2 + t / mu_s) * math.sin(phi + al_t) / math.sin(phi + al_t - al_s)  # eq. 9
        assert np.linalg.norm(P0 - P1) == pytest.approx(r01)
        assert P0 == pytest.approx([t - r01 * math.sin(al_s), -t / mu_s + r01 * math.cos(al_s)])
        printed = (dAp - t) / math.tan(phi) + dAp                          # eq. 7 as printed
        assert abs(printed - z_p2) > 1.0


def test_theta_E_three_lines_meet():
    p = load_problem("fig11")
    mu_s, mu_t = math.tan(math.radians(10)), math.tan(math.radians(5))
    dAp = 4.55
    tE = theta_E(p, dAp, np.array([[mu_s, mu_t]]))
    assert p.theta_C < tE < p.theta_l
    P0, P1, P2 = _triangle(p, tE, dAp, mu_s, mu_t)
    assert np.linalg.norm(P0 - P1) < 1e-6 and np.linalg.norm(P0 - P2) < 1e-6
    # corrected eq. 14 vanishes there
    phi, t, at = p.omega + tE, p.rho * math.cos(p.eta + tE), math.atan(mu_t)
    eq14 = (dAp + t / mu_s) * math.tan(phi) * math.tan(phi + at) - t * math.tan(phi) + dAp
    assert eq14 == pytest.approx(0, abs=1e-6)


@pytest.mark.parametrize("name", ["fig11", "tall_thin", "many_vertices", "near_theta_c", "lever"])
def test_theta_E_worst_case_is_theta_C(name):
    """mu_s = 0 lies in every box [0, mu_s_max]; with it the part falls once the COM passes P."""
    p = load_problem(name)
    assert theta_E(p, 0.5 * max(p.vertices[-1, 1], 1)) == pytest.approx(p.theta_C, abs=1e-9)


@pytest.mark.parametrize("w,mu_s,mu_t", [(20, 0.5, 0.2), (30, 0.3, 0.0), (12, 0.8, 0.5),
                                          (50, 0.15, 0.1)])
def test_pushing_block_closed_form(w, mu_s, mu_t):
    """h* = w mu_t + (w/2)(1 - mu_s mu_t)/mu_s for a block pushed on its vertical side."""
    blk = Problem("block", [[0, 0], [w, 0], [w, 3 * w], [0, 3 * w]], [w / 2, 1.5 * w], 0.3,
                  Friction(mu_s, mu_t, mu_t))
    h_star = w * mu_t + (w / 2) * (1 - mu_s * mu_t) / mu_s
    for h in (0.1 * h_star, 0.5 * h_star, 0.9 * h_star):
        assert float(pushing_slack(blk, h, np.array([[mu_s, mu_t]]))) == pytest.approx(h_star - h)


def test_pushing_worst_case_is_a_corner():
    rng = np.random.default_rng(11)
    for _ in range(20):
        p = random_problem(rng)
        h = rng.uniform(0.5, max(p.vertices[-1, 1], 1.0))
        fine = pushing_slack(p, h, p.friction.grid(15))
        corners = pushing_slack(p, h, p.friction.corners())
        assert fine == pytest.approx(corners, rel=1e-9, abs=1e-9) or fine >= corners


def test_pushing_force_balance_brute_force():
    """Just below h* the sliding force system puts the table reaction inside e1."""
    p = load_problem("fig11")
    mu_s, mu_t = p.friction.mu_s_max, p.friction.mu_t_min
    fr = np.array([[mu_s, mu_t]])
    for h in (5.0, 30.0, 60.0):
        slack = float(pushing_slack(p, h, fr))
        assert slack > 0
    blk = Problem("block", [[0, 0], [20, 0], [20, 60], [0, 60]], [10, 30], 0.3,
                  Friction(0.5, 0.2, 0.2))
    fr = np.array([[0.5, 0.2]])
    h_star = 22.0
    for h, tips in ((h_star - 0.01, False), (h_star + 0.01, True)):
        # tipping-mode friction points down (contact slides up): force (1, -mu_t)
        d = np.array([1.0, -0.2]) / math.hypot(1, 0.2)
        f = 0.5 / (d[0] + 0.5 * d[1])
        N = 1 - f * d[1]
        x_c = (10 * 1 - f * (0 * d[1] - h * d[0])) / N   # table reaction point from moments
        assert (x_c > 20) == tips
        assert (float(pushing_slack(blk, h, fr)) < 0) == tips


def test_friction_grid_is_fine_enough():
    """Worst-case rolling bounds on the 5x5 grid equal those of a 21x21 grid."""
    for name in ("fig11", "lever", "tall_thin", "many_vertices", "near_theta_c"):
        p = load_problem(name)
        th = np.linspace(0, p.theta_d, 80)
        for dAp in np.linspace(1, 0.9 * max(p.vertices[-1, 1], 1.2), 4):
            a = rolling_bounds(p, th, dAp).lo
            b = rolling_bounds(p, th, dAp, p.friction.grid(21)).lo
            both = np.isfinite(a) & np.isfinite(b)
            assert np.array_equal(np.isfinite(a), np.isfinite(b))
            assert np.all(np.abs(a[both] - b[both]) < 1e-3)


def test_pole_inside_the_friction_box_is_unsafe():
    """An acute pivot (omega = 26 deg): for some friction in the box the A' and P force lines
    are parallel, P0 runs off to infinity and the rolling bound is unbounded."""
    p = Problem.from_spec({"vertices": [[0, 0], [105.16, 0], [62.76, 31.07]],
                           "com": [59.06, 8.9], "theta_d_deg": 5.0,
                           "alpha_s_max_deg": 25.0, "alpha_t_deg": [3.5, 16.6]})
    th = np.array([math.radians(1.0)])
    dense = rolling_bounds(p, th, 2.0, p.friction.grid(201), worst=False).lo[0, :, 1]
    assert np.nanmax(dense[np.isfinite(dense)]) > 100        # blows up inside the box
    assert np.isinf(rolling_bounds(p, th, 2.0).lo[0, 1])


def test_paper_critical_friction_rule_can_underestimate():
    """Sec. IV-C's rule (mu_s max; mu_t min if psi_i > omega else max) is not always the worst."""
    p = load_problem("tall_thin")
    th = np.linspace(0.01, p.theta_d, 40)
    worst = rolling_bounds(p, th, 8.0, p.friction.grid(11), cone="left").lo
    found = False
    for i in range(p.n):
        mt = p.friction.mu_t_min if p.psi[i] > p.omega else p.friction.mu_t_max
        rule = rolling_bounds(p, th, 8.0, np.array([[p.friction.mu_s_max, mt]]), cone="left").lo
        ok = np.isfinite(worst[:, i]) & np.isfinite(rule[:, i])
        found |= bool(np.any(worst[ok, i] - rule[ok, i] > 1e-3))
        assert np.all(worst[ok, i] >= rule[ok, i] - 1e-9)
    assert found


def test_toppling_slacks_fig12():
    """At theta = 0 the Fig. 12 toppling tip sits below v4 = (37.5, 96.2) by 96.2 - d_A."""
    from gripalign_opt import example_design
    d = example_design("fig12")
    s = toppling_slacks(d.problem, np.array([0.0]), d.heights["d_A"], d.heights["d_A_prime"])
    assert s["s16"][0] == pytest.approx(96.2 - d.heights["d_A"])
    assert s["edge"][0] == 2  # e3


def test_rolling_table_equals_direct_evaluation():
    """The affine-in-d_A' table (with its pruned envelopes) gives the direct numbers."""
    from gripalign_opt import embedded_parts
    from gripalign_opt.toppling import toppling_slacks_grid
    rng = np.random.default_rng(21)
    probs = [load_problem(n) for n in embedded_parts()] + [random_problem(rng) for _ in range(10)]
    for p in probs:
        th = np.linspace(0, p.theta_d + 0.05, 200)
        N = 40
        dA = rng.uniform(0.5, p.vertices[:, 1].max(), N)
        dAp = rng.uniform(0.2, 1.5 * max(p.vertices[-1, 1], 1.0), N)
        g = toppling_slacks_grid(p, th, dA, dAp, table=True)
        d = toppling_slacks(p, np.tile(th, N), np.repeat(dA, th.size), np.repeat(dAp, th.size))
        for key in ("s15", "s16", "edge"):
            a, b = g[key].ravel(), d[key]
            assert np.array_equal(np.isfinite(a), np.isfinite(b))
            fin = np.isfinite(a)
            assert np.allclose(a[fin], b[fin], rtol=0, atol=1e-9)


def _envelope_brute(a0: np.ndarray, a1: np.ndarray, H: float) -> np.ndarray:
    """Lines (one row) that are the strict max on some open piece of [0, H]: the upper
    envelope's breakpoints are among the pairwise crossings, so the max between two
    consecutive candidate points is attained by the line that is max at their middle."""
    fin = np.isfinite(a0)
    idx = np.flatnonzero(fin)
    pts = [0.0, H]
    for i in idx:
        for j in idx:
            if a1[i] != a1[j]:
                x = (a0[j] - a0[i]) / (a1[i] - a1[j])
                if 0.0 < x < H:
                    pts.append(x)
    pts = np.unique(pts)
    mids = 0.5 * (pts[1:] + pts[:-1])
    y = np.where(fin[:, None], a0[:, None] + a1[:, None] * mids, -np.inf)
    top = y.max(axis=0)
    on = np.zeros(a0.size, dtype=bool)
    for m in range(mids.size):
        best = np.flatnonzero(y[:, m] >= top[m] - 1e-12)
        # several equal lines: any one of them is the envelope there
        if not any(on[best]):
            on[best[0]] = True
    return on


@pytest.mark.parametrize("seed", range(6))
def test_envelope_keeps_every_line_that_is_ever_the_max(seed):
    """The envelope walk against all pairwise crossings (brute force): the max of the kept
    lines equals the max of all lines everywhere, with few lines kept; ties through one
    point, duplicates, near-parallel lines, absent lines and skipped rows included."""
    from gripalign_opt.toppling import _envelope
    rng = np.random.default_rng(seed)
    T, E, K, H = 7, 3, 40, 25.0
    c0 = rng.normal(0, 5, (T, E, K))
    c1 = rng.normal(0, 1, (T, E, K))
    c1[0, 0, :20] = rng.normal(0, 1, 20)
    c0[0, 0, :20] = 3.0 - 4.0 * c1[0, 0, :20]          # 20 lines through (4, 3)
    c0[1, 0, 5:15], c1[1, 0, 5:15] = c0[1, 0, 5], c1[1, 0, 5]   # duplicates
    c1[2, 1] = 0.5 + 1e-13 * rng.normal(size=K)           # near-parallel
    c0[3, 2, rng.random(K) < 0.5] = -np.inf               # absent
    c0[4, 1] = -np.inf
    skip = np.zeros((T, E), dtype=bool)
    skip[5, 0] = True
    for upper in (True, False):
        sg = 1.0 if upper else -1.0
        b0, b1 = sg * c0, c1 * sg
        k0, k1 = _envelope(b0, c1 * sg, H, upper=upper, skip=skip)
        hs = np.concatenate([np.linspace(0, H, 501), [4.0]])
        for t in range(T):
            for e in range(E):
                kept = np.isfinite(k0[t, e])
                if skip[t, e] or not np.isfinite(c0[t, e]).any():
                    assert not kept.any()
                    continue
                full = (sg * (b0[t, e][:, None] + b1[t, e][:, None] * hs))
                full = np.where(np.isfinite(b0[t, e])[:, None], full, -np.inf).max(axis=0)
                got = (sg * (k0[t, e][kept][:, None] + k1[t, e][kept][:, None] * hs)).max(axis=0)
                assert np.allclose(got, full, rtol=0, atol=1e-9)
                need = _envelope_brute(c0[t, e], c1[t, e], H)
                assert kept.sum() >= need.sum()
                assert kept.sum() <= need.sum() + 3        # ties at a breakpoint only
