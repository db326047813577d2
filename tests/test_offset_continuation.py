"""The offset response after the first fixturing contact for delta > 0 (P lifts off).

Kinematics and forces of the three-tip path against a brute-force solve (signed distances
to the posed polygon, root finding, a 3x3 balance), and the outcomes the simulation found
(formulations/simulation.md, item 1 and 5).
"""

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from gripalign_opt import (Design, example_design, load_design, load_problem,
                           offset_response, offset_window)
from gripalign_opt import offset as O

DATA = Path(__file__).parent / "data"


def _posed(problem, theta, lift):
    c, s = math.cos(theta), math.sin(theta)
    R = np.array([[c, -s], [s, c]])
    return problem.vertices @ R.T + np.array([0.0, lift])


def _signed_distance(V, q):
    """Distance from the points q (..., 2) to the convex CCW polygon V, negative inside."""
    q = np.asarray(q, dtype=float)[..., None, :]
    a, e = V, np.roll(V, -1, axis=0) - V
    t = np.clip(((q - a) * e).sum(-1) / (e * e).sum(-1), 0.0, 1.0)
    dist = np.linalg.norm(q - (a + t[..., None] * e), axis=-1).min(-1)
    inside = (e[:, 0] * (q - a)[..., 1] - e[:, 1] * (q - a)[..., 0] >= 0).all(-1)
    return np.where(inside, -dist, dist)


def _jaw_x(V, z, side):
    """x where a tip at height z, coming from ``side``, touches the polygon V."""
    xs = np.linspace(V[:, 0].min() - 1, V[:, 0].max() + 1, 4001)
    sd = _signed_distance(V, np.stack([xs, np.full_like(xs, z)], -1))
    ins = np.flatnonzero(sd < 0)
    i = ins[-1] if side == "right" else ins[0]
    j = i + 1 if side == "right" else i - 1
    return brentq(lambda x: float(_signed_distance(V, np.array([x, z]))), xs[i], xs[j],
                  xtol=1e-12)


def _edge_at(V, q):
    """Index of the edge of V through the boundary point q."""
    d = []
    for a, b in zip(V, np.roll(V, -1, axis=0)):
        e = b - a
        t = np.clip(np.dot(q - a, e) / np.dot(e, e), 0.0, 1.0)
        d.append(np.linalg.norm(q - (a + t * e)))
    return int(np.argmin(d))


def _brute_pose(problem, design, delta, lift, theta_guess):
    """theta at which A and B (right jaw) both touch the part lifted by ``lift`` mm, the
    tips at their heights + delta: a root of B's signed distance, the jaw placed by A."""
    h = design.heights
    x_ab = design.offsets["x_AB"]

    def g(th):
        V = _posed(problem, th, lift)
        xa = _jaw_x(V, h["d_A"] + delta, "right")
        return float(_signed_distance(V, np.array([xa + x_ab, h["d_B"] + delta])))
    d = math.radians(0.5)
    return brentq(g, theta_guess - d, theta_guess + d, xtol=1e-12)


def _code_path(problem, design, delta):
    theta = O._response_theta(problem, O.DEFAULT_RESOLUTION_DEG)
    (dA, dAp, dB, dBp), (xAB, _) = design.arrays()
    s, _, ok = O._path_s(np.array([delta]))
    sk = s[0][ok[0]]
    th = O._contact(problem, dA + sk, dB + sk, np.full(sk.size, xAB), "right", theta)[1]
    return sk, th


def test_path_kinematics_match_a_brute_force_solve():
    """Fig. 12 at delta = +0.5: B meets first; along the path with P lifted by delta - s
    the angle where A and B both touch equals an independent root solve."""
    d = example_design("fig12")
    p = d.problem
    delta = 0.5
    sk, th = _code_path(p, d, delta)
    assert sk[0] == delta and sk[-1] == 0.0 and np.all(np.diff(sk) < 0)
    for s, t in zip(sk, th):
        tb = _brute_pose(p, d, delta, delta - s, t)
        assert math.degrees(t) == pytest.approx(math.degrees(tb), abs=2e-3)
    # the path starts at the first contact (P on the table) and ends in the pocket
    assert math.degrees(th[0]) == pytest.approx(offset_response(p, d, delta).theta_1_deg,
                                                abs=1e-9)
    assert math.degrees(th[-1]) == pytest.approx(p.theta_d_deg, abs=2e-3)


def _brute_forces(problem, design, delta, s, ds, theta, thetan, mu):
    """Normal forces (part weights) at A, A', B on the path point s, by a 3x3 solve with
    contact points, normals and sliding directions from the brute-force geometry."""
    h = design.heights
    x_ab = design.offsets["x_AB"]
    out = []
    for th, ss in ((theta, s), (thetan, s - ds)):
        V = _posed(problem, th, delta - ss)
        za, zap, zb = h["d_A"] + delta, h["d_A_prime"] + delta, h["d_B"] + delta
        xa = _jaw_x(V, za, "right")
        xap = _jaw_x(V, zap, "left")
        out.append((V, [np.array([xa, za]), np.array([xap, zap]), np.array([xa + x_ab, zb])],
                    th, delta - ss))
    (V, pts, th, lift), (Vn, ptsn, thn, liftn) = out
    cols = []
    for q, qn in zip(pts, ptsn):
        e = _edge_at(V, q)
        u = V[(e + 1) % len(V)] - V[e]
        u /= np.linalg.norm(u)
        n_in = np.array([-u[1], u[0]])
        # body coordinates of the contact: undo lift and rotation
        c, si = math.cos(th), math.sin(th)
        cn, sn = math.cos(thn), math.sin(thn)
        b0 = np.array([[c, si], [-si, c]]) @ (q - [0, lift])
        b1 = np.array([[cn, sn], [-sn, cn]]) @ (qn - [0, liftn])
        ub = np.array([[c, si], [-si, c]]) @ u
        f = n_in + mu * np.sign(np.dot(b1 - b0, ub)) * u
        r = q - [0, lift]                       # moment arm about P
        cols.append([f[0], f[1], r[0] * f[1] - r[1] * f[0]])
    c, si = math.cos(th), math.sin(th)
    com = np.array([[c, -si], [si, c]]) @ problem.com
    return np.linalg.solve(np.array(cols).T, [0.0, 1.0, com[0]])


@pytest.mark.parametrize("mu", [0.0, 0.08])
def test_path_forces_match_a_brute_force_balance(mu):
    d = example_design("fig12")
    p = d.problem
    delta = 0.5
    sk, th = _code_path(p, d, delta)
    K = sk.size
    (dA, dAp, dB, _), _ = d.arrays()
    forces = []
    O._path_check(p, th[None], sk[None], np.ones((1, K), bool), np.array([delta]),
                  np.array([[dA], [dAp], [dB]]), np.array([[True], [False], [True]]),
                  np.array([mu]), forces=forces)
    lam = forces[0][:, 0, :]
    for k in (0, 4, 8):
        tb = _brute_pose(p, d, delta, delta - sk[k], th[k])
        tn = _brute_pose(p, d, delta, delta - sk[k] + 0.01, th[k + 1])
        ref = _brute_forces(p, d, delta, sk[k], 0.01, tb, tn, mu)
        np.testing.assert_allclose(lam[:, k], ref, rtol=2e-3, atol=2e-3)
    # Fig. 12: A would have to pull -- the simulation sees A leave as B touches (then
    # B' catches the part and it rises into the pocket)
    assert np.all(lam[0, :-1] < 0) and np.all(lam[1:, :-1] > 0)


@pytest.mark.parametrize("delta", [0.25, 0.5])
def test_fig12_rises_into_the_raised_pocket(delta):
    """The simulation: strict success at +0.25 / +0.5 with P lifted by delta (both engines);
    the old rule stopped the part at theta_1 (aligned only within tol, P on the table)."""
    d = example_design("fig12")
    r = offset_response(d.problem, d, delta)
    assert r.aligned and r.strict
    assert r.first_contact == "B" and r.theta_1_deg < d.problem.theta_d_deg - 0.3
    assert r.final_theta_deg == pytest.approx(d.problem.theta_d_deg, abs=0.01)
    assert r.lift_mm == pytest.approx(delta)


def test_below_zero_the_part_must_settle():
    """Fig. 12's design at -0.5 mm: B' meets the part first (23.73 deg); in the
    frictionless balance of A, A', B' and P, A' would have to pull, so A' leaves and the
    part turns on until B catches it at B's first contact, 25.67 deg, within tol (item 5,
    delta < 0; the simulation at mu_t = 0.08 stalls there on A, B, B').  It has to drop
    into the pocket when lifted: settled, not strict."""
    d = example_design("fig12")
    r = offset_response(d.problem, d, -0.5)
    assert r.aligned and r.alignment == "settled" and not r.strict and r.lift_mm == 0.0
    assert r.first_contact == "B_prime"
    assert r.final_theta_deg == pytest.approx(25.672, abs=0.01)
    assert r.final_theta_deg > r.theta_1_deg + 1.0
    assert offset_response(d.problem, d, 0.0).strict


def _brute_caught_forces(problem, design, delta, theta):
    """The frictionless forces (part weights) of A, B', B and P on the table with the
    part at ``theta``, each jaw pushing ``jaw_force_weights``: contact points and inward
    normals from the posed polygon, the part's force and moment balance about P and the
    right jaw's push, solved as one 4x4 system."""
    h = design.heights
    V = _posed(problem, theta, 0.0)
    cols, rows_right = [], []
    for name, side in (("d_A", "right"), ("d_B_prime", "left"), ("d_B", "right")):
        z = h[name] + delta
        q = np.array([_jaw_x(V, z, side), z])
        i = _edge_at(V, q)
        e = V[(i + 1) % len(V)] - V[i]
        n = np.array([-e[1], e[0]]) / np.linalg.norm(e)     # inward: the polygon is CCW
        cols.append([n[0], n[1], q[0] * n[1] - q[1] * n[0]])
        rows_right.append(n[0] if side == "right" else 0.0)
    c, s = math.cos(theta), math.sin(theta)
    com = np.array([[c, -s], [s, c]]) @ np.asarray(problem.com, dtype=float)
    M = np.zeros((4, 4))
    M[:3, :3] = np.array(cols).T
    M[:3, 3] = [0.0, 1.0, 0.0]                   # the table's push at P, the origin
    M[3, :3] = rows_right
    rhs = np.array([0.0, 1.0, com[0], -problem.jaw_force_weights])  # the weight; the jaw
    return np.linalg.solve(M, rhs)


def test_below_zero_a_caught_part_must_stay_on_the_table():
    """tall_thin, the design the optimiser found before this check (model window then
    [-8.04, +9.98] mm): below 0 B' meets the part at theta_d, A' leaves and B catches it
    at B's first contact.  From -3 mm B catches it at 13.91 deg (one edge of the part),
    where in the frictionless balance of A, B', B and P the table would have to pull:
    closing squeezes the part up (offset_response.md item 5, delta < 0; the simulation
    ejects it without tip friction, tests/test_sim.py).  The balance is checked by brute
    force at the catch, A and B touching the part on the table."""
    from gripalign_opt.design import Design

    p = load_problem("tall_thin")
    d = Design.from_heights(p, 50.783, 8.045, 12.053, 36.625)
    for delta, guess, squeezed in ((-2.0, 13.43, False), (-5.0, 13.91, True)):
        model = offset_response(p, d, delta)
        assert model.first_contact == "B_prime"
        th = _brute_pose(p, d, delta, 0.0, math.radians(guess))
        lam = _brute_caught_forces(p, d, delta, th)
        assert (lam[:3] > 0).all() and bool(lam[3] < 0) is squeezed, (delta, lam)
        if squeezed:
            assert model.outcome == "squeezed up off the table", model
        else:
            assert model.aligned and model.alignment == "settled", model
            assert model.final_theta_deg == pytest.approx(math.degrees(th), abs=0.01)


def test_optimised_fig11_design_kicked_over_at_1_25():
    """The simulation (50 of 50): B touches at 23.9 deg, A leaves, the part is flipped to
    58 deg.  The model: A leaves as B touches, and B' cannot reach the part at that
    height (checked here by brute force: B' misses the part up to theta_d + tol)."""
    d = load_design(DATA / "optimized_fig11_design.json")
    p = d.problem
    r = offset_response(p, d, 1.25)
    assert not r.aligned
    assert r.outcome == "A leaves after first contact" and r.first_contact == "B"
    h, x = d.heights, d.offsets["x_A_prime_B_prime"]
    top = math.radians(p.theta_d_deg + math.degrees(p.orientation_tolerance))
    for th in np.linspace(math.radians(r.theta_1_deg), top, 9):
        V = _posed(p, th, 0.0)
        xap = _jaw_x(V, h["d_A_prime"] + 1.25, "left")
        assert _signed_distance(V, np.array([xap + x, h["d_B_prime"] + 1.25])) > 0


def test_window_matches_a_fine_scan_with_the_continuation():
    """The window engine (cached, on the lattice) against offset_response on a 0.01 mm
    scan, for a design whose upper end is set by the continuation."""
    d = load_design(DATA / "optimized_fig11_design.json")
    lo, hi = offset_window(d.problem, d)
    ds = np.arange(0.0, hi + 0.3, 0.01)
    al = np.array([offset_response(d.problem, d, x).aligned for x in ds])
    assert al[ds < hi - 0.011].all() and not al[ds > hi + 0.011].any()
    assert offset_response(d.problem, d, hi + 0.02).outcome == "A leaves after first contact"


def test_top_end_matches_a_fine_scan_where_the_jaws_are_too_weak():
    """The window engine against offset_response on a 0.01 mm scan below the top end of a
    design whose top end is the jaws' work check (offset_response.md item 5c): the
    engine's cached path points give the reference's verdicts."""
    from gripalign_opt.design import Design

    p = load_problem("tall_thin")
    d = Design.from_heights(p, 52.899, 5.345, 12.053, 44.791)
    _, hi = offset_window(p, d)
    ds = np.arange(hi - 1.0, hi + 0.3, 0.01)
    al = np.array([offset_response(p, d, x).aligned for x in ds])
    assert al[ds < hi - 0.011].all() and not al[ds > hi + 0.011].any(), hi
    assert offset_response(p, d, hi + 0.02).outcome == "too weak to lift it into the pocket"


@pytest.mark.parametrize("name, heights, why", [
    ("many_vertices", (39.982, 0.939, 30.015, 33.064), "held short of the pocket when lifted"),
    ("tall_thin", (57.762, 14.242, 21.06, 34.504), "A' leaves after first contact"),
    ("tall_thin", (50.783, 8.045, 12.053, 36.625), "squeezed up off the table"),
    ("tall_thin", (58.8178, 17.0327, 18.5015, 33.1033), "held short of the pocket when lifted")])
def test_low_end_matches_a_fine_scan_with_the_below_zero_checks(name, heights, why):
    """The window engine against offset_response on a 0.01 mm scan below 0, for designs
    whose low end is set by the held-short check, the tip-leaving check, the caught
    stall's balance and its drop along path 2 (offset_response.md item 5, delta < 0): the
    engine's cached drop points and stall balances give the single-design reference's
    verdicts, and aligned offsets form an interval."""
    from gripalign_opt import load_problem
    from gripalign_opt.design import Design

    p = load_problem(name)
    d = Design.from_heights(p, *heights)
    lo, _ = offset_window(p, d)
    ds = np.arange(0.0, lo - 0.3, -0.01)
    al = np.array([offset_response(p, d, x).aligned for x in ds])
    assert al[ds > lo + 0.011].all() and not al[ds < lo - 0.011].any(), lo
    assert offset_response(p, d, lo - 0.02).outcome == why


def _lp_held(n, u, q, t, right, S, mu):
    """Three tips hold the lifted part at rest: an LP feasibility (scipy's HiGHS) over the
    forces f_c = lam_c n_c + tau_c u_c, |tau_c| <= mu lam_c."""
    from scipy.optimize import linprog
    A = np.zeros((4, 6))
    for c in range(3):
        for j, f in enumerate((n[c], u[c])):
            col = c + 3 * j
            A[:, col] = [f[0], f[1], q[c][0] * f[1] - q[c][1] * f[0], f[0] if right[c] else 0]
    cone = np.zeros((6, 6))       # tau - mu lam <= 0, -tau - mu lam <= 0
    for c in range(3):
        cone[2 * c, [c, c + 3]] = [-mu, 1.0]
        cone[2 * c + 1, [c, c + 3]] = [-mu, -1.0]
    res = linprog(np.zeros(6), A_ub=cone, b_ub=np.zeros(6), A_eq=A, b_eq=[0, 1, t, -S],
                  bounds=[(0, None)] * 3 + [(None, None)] * 3, method="highs")
    return res.status == 0


def test_three_tips_hold_the_lifted_part_where_an_lp_says():
    """offset._held (the vertices of a 2D polygon) and its fallback (bases of the cone
    edges) against an LP, on random three-tip frames, friction values and jaw forces
    (offset_response.md, item 5, lifted)."""
    rng = np.random.default_rng(7)
    E = 600
    ang = rng.uniform(0, 2 * np.pi, (3, E))
    n = np.stack([np.cos(ang), np.sin(ang)], -1)
    u = np.stack([n[..., 1], -n[..., 0]], -1)
    q = rng.uniform(-30, 30, (3, E, 2))
    t = rng.uniform(-20, 20, E)
    right = np.stack([np.ones(E, bool), np.zeros(E, bool), rng.random(E) < 0.5])
    S = rng.uniform(0.5, 20.0)
    mu = rng.uniform(0.0, 0.6, E)
    want = np.array([_lp_held(n[:, e], u[:, e], q[:, e], t[e], right[:, e], S, mu[e])
                     for e in range(E)])
    assert want.sum() > 40 and (~want).sum() > 200, want.sum()
    for held in (O._held, O._held_by_bases):    # the fast way and its fallback
        got = held(n, u, q, t, right, S, mu)
        assert np.array_equal(got, want), (held, np.flatnonzero(got != want))


# the optimum of fig11 with d_A' 0.05 mm lower: A leaves on path 1 at mu_t = 0 from
# +1.22 mm up, where B' passes over the part at that shift (formulations/offset_response.md,
# item 5d'')
_LOWERED = (93.49992, 1.45102, 22.89228, 101.53848)


def _two_tip_residual(problem, design, delta, s, th):
    """Frictionless balance of B and A' alone with the part lifted by delta - s: the
    determinant of their wrenches and the weight's, from the brute-force geometry (0 where
    the two tips hold the part), and the two normal forces by the force rows."""
    h = design.heights
    V = _posed(problem, th, delta - s)
    pts = [np.array([_jaw_x(V, h["d_B"] + delta, "right"), h["d_B"] + delta]),
           np.array([_jaw_x(V, h["d_A_prime"] + delta, "left"), h["d_A_prime"] + delta])]
    cols = []
    for q in pts:
        e = _edge_at(V, q)
        u = V[(e + 1) % len(V)] - V[e]
        n_in = np.array([-u[1], u[0]]) / np.linalg.norm(u)
        r = q - [0, delta - s]
        cols.append([n_in[0], n_in[1], r[0] * n_in[1] - r[1] * n_in[0]])
    c, si = math.cos(th), math.sin(th)
    com = np.array([[c, -si], [si, c]]) @ problem.com
    M = np.array(cols + [[0.0, 1.0, com[0]]]).T
    lam = np.linalg.solve(M[:2, :2], [0.0, 1.0])
    return float(np.linalg.det(M)), lam, pts


def test_two_tip_path_catch_matches_a_brute_force_walk():
    """After A leaves (mu_t = 0) the part is held by B and A' alone: walked by brute force
    (a root of the balance every 0.005 mm of shift, contacts from polygon distances), B'
    meets it where the model's two-tip path says, within one path step's interpolation."""
    p = load_problem("fig11")
    d = Design.from_heights(p, *_LOWERED)
    delta = 1.40
    (dA, dAp, dB, dBp), off = d.arrays()
    # where A's force crosses 0 on path 1 at mu_t = 0, by the brute-force balance
    sk, th = _code_path(p, d, delta)
    lam_a = [_brute_forces(p, d, delta, s, sk[i] - sk[i + 1], th[i], th[i + 1], 0.0)[0]
             for i, s in enumerate(sk[:-1])]
    i = next(i for i, v in enumerate(lam_a) if v < 0)
    f = lam_a[i - 1] / (lam_a[i - 1] - lam_a[i])
    s0 = sk[i - 1] + f * (sk[i] - sk[i - 1])
    th0 = th[i - 1] + f * (th[i] - th[i - 1])
    caught, s_c = O._two_tip_catch(p, np.array([s0]), np.array([th0]), np.array([False]),
                                   np.array([[dA, dAp, dB, dBp]]), np.array([True]),
                                   off[None, :])
    assert caught[0]
    x_bp = d.offsets["x_A_prime_B_prime"]
    s, t = s0, th0
    while True:
        s -= 0.005
        t = brentq(lambda a: _two_tip_residual(p, d, delta, s, a)[0],
                   t - math.radians(0.3), t + math.radians(0.5), xtol=1e-12)
        _, lam, pts = _two_tip_residual(p, d, delta, s, t)
        assert np.all(lam > 0)
        V = _posed(p, t, delta - s)
        # A off the part: its tip, placed by B on the right jaw, outside the polygon
        assert _signed_distance(V, pts[0] - [d.offsets["x_AB"], dB - dA]) > 0
        if _signed_distance(V, pts[1] + [x_bp, dBp - dAp]) <= 0:
            break
    assert s_c[0] == pytest.approx(s, abs=0.01)
    assert math.degrees(t) < p.theta_d_deg + math.degrees(p.orientation_tolerance)


@pytest.mark.parametrize("delta", [1.25, 1.40, 1.55])
def test_after_a_leaves_the_two_tip_path_carries_the_part_into_the_pocket(delta, monkeypatch):
    """Where B' passes over the part at the shift A left, the two-tip path lifts it into
    B''s reach; both engines reach the pocket there (tests/test_sim.py, the jaw-mate
    cases).  Without that path the verdict is 5d's: A leaves after the first contact."""
    p = load_problem("fig11")
    d = Design.from_heights(p, *_LOWERED)
    r = offset_response(p, d, delta)
    assert r.aligned and r.alignment == "strict", r
    monkeypatch.setattr(O, "_two_tip_rescue", lambda *a: np.zeros(a[1].size, dtype=bool))
    assert offset_response(p, d, delta).outcome == "A leaves after first contact"
