"""Geometric functions against brute force."""

import math

import numpy as np
import pytest

from gripalign_opt import load_problem
from gripalign_opt._random import random_problem
from gripalign_opt.geometry import (chord, com_position, radius_function, rotated_vertices,
                                    theta_T, theta_T_many, vertex_functions, visible_edges)

FIG11 = np.array([[0, 0], [51.2, 0], [64.1, 57.2], [37.5, 96.2], [-32.2, 44.6]])


def _rot(t):
    return np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])


def _inside(poly, pts):
    """Brute-force point-in-convex-polygon (CCW) test."""
    a = poly
    e = np.roll(poly, -1, axis=0) - poly
    rel = pts[:, None, :] - a[None, :, :]
    cross = e[None, :, 0] * rel[..., 1] - e[None, :, 1] * rel[..., 0]
    return np.all(cross >= -1e-9, axis=1)


def test_fig11_critical_angles_closed_form():
    p = load_problem("fig11")
    assert np.allclose(p.vertices, FIG11)
    assert math.degrees(p.theta_C) == pytest.approx(90 - math.degrees(math.atan2(42.3, 21.9)))
    assert math.degrees(p.theta_l) == pytest.approx(180 - math.degrees(math.atan2(44.6, -32.2)))
    assert math.degrees(p.theta_C) == pytest.approx(27.37, abs=0.01)
    assert math.degrees(p.theta_l) == pytest.approx(54.17, abs=0.01)


@pytest.mark.parametrize("seed", range(10))
def test_rotated_vertices_match_rotation_matrix(seed):
    rng = np.random.default_rng(seed)
    p = random_problem(rng)
    th = rng.uniform(-1, 2, 7)
    V = rotated_vertices(p, th)
    for k, t in enumerate(th):
        assert np.allclose(V[k], p.vertices @ _rot(t).T)
        assert np.allclose(vertex_functions(p, t)[0], (p.vertices @ _rot(t).T)[:, 1])
        assert np.allclose(com_position(p, t)[0], _rot(t) @ p.com)


def test_radius_function_peaks_at_theta_C():
    p = load_problem("fig11")
    th = np.linspace(0, p.theta_l, 20001)
    R = radius_function(p, th)
    assert th[np.argmax(R)] == pytest.approx(p.theta_C, abs=1e-4)
    assert R.max() == pytest.approx(p.rho, rel=1e-9)
    assert com_position(p, p.theta_C)[0, 0] == pytest.approx(0, abs=1e-9)
    assert vertex_functions(p, p.theta_l)[0, -1] == pytest.approx(0, abs=1e-9)  # e_n on table


@pytest.mark.parametrize("seed", range(12))
def test_chord_against_brute_force(seed):
    rng = np.random.default_rng(100 + seed)
    p = random_problem(rng)
    for _ in range(5):
        t = rng.uniform(0, p.theta_d)
        poly = p.vertices @ _rot(t).T
        h = rng.uniform(0.01, poly[:, 1].max() - 0.01)
        ch = chord(p, t, h)
        # bisection on the half-plane containment along the horizontal line
        inner = poly[:, 0].min() + (poly[:, 0].max() - poly[:, 0].min()) * np.linspace(0, 1, 4001)
        pts = np.c_[inner, np.full_like(inner, h)]
        ins = _inside(poly, pts)
        assert ins.any()
        xs = inner[ins]
        step = inner[1] - inner[0]
        assert ch.x_right[0] == pytest.approx(xs.max(), abs=step)
        assert ch.x_left[0] == pytest.approx(xs.min(), abs=step)
        # the reported edge and w give back the point
        for x, e, w in ((ch.x_right[0], ch.edge_right[0], ch.w_right[0]),
                        (ch.x_left[0], ch.edge_left[0], ch.w_left[0])):
            a, b = poly[e], poly[(e + 1) % p.n]
            q = a + w * (b - a) / np.linalg.norm(b - a)
            assert q == pytest.approx([x, h], abs=1e-9)
        assert visible_edges(p, t)[0, ch.edge_right[0]]
        assert not visible_edges(p, t)[0, ch.edge_left[0]]


def _chord_ends_all_edges(P, h, lengths):
    """Reference: the chord ends with every edge's line evaluated, then the edge picked by
    the plain conditions (right: rising edge, za < h <= zb; left: falling, zb <= h < za)."""
    a, b = P, np.roll(P, -1, axis=-2)
    za, zb = a[..., 1], b[..., 1]
    hh = h[..., None]
    dz = zb - za
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (hh - za) / dz
    x = a[..., 0] + s * (b[..., 0] - a[..., 0])
    out = {}
    for side, mask in (("right", (dz > 0) & (za < hh) & (hh <= zb)),
                       ("left", (dz < 0) & (zb <= hh) & (hh < za))):
        any_ = mask.any(axis=-1)
        e = np.where(any_, np.argmax(mask, axis=-1), -1)
        ee = np.maximum(e, 0)[..., None]
        out[side] = (np.where(any_, np.take_along_axis(x, ee, -1)[..., 0], np.nan), e,
                     np.where(any_, np.take_along_axis(s, ee, -1)[..., 0] * lengths[ee[..., 0]],
                              np.nan))
    return out


def test_one_chord_end_equals_all_edges_bit_for_bit():
    """The chord end from the chosen edge only (every chord of the package) gives the
    numbers of evaluating every edge and picking one, heights at vertices, above and below
    the part and NaN included, for rotated vertices shared by all heights and given per
    height."""
    from gripalign_opt.geometry import _chord_end, _chord_from

    rng = np.random.default_rng(7)
    for _ in range(8):
        p = random_problem(rng)
        th = np.linspace(0.0, p.theta_d, 37)
        V = rotated_vertices(p, th)                                   # (T, n, 2)
        top = float(V[..., 1].max())
        h = rng.uniform(-1.0, top + 1.0, (9, th.size))
        h[0] = V[:, 2, 1]                                              # exactly at a vertex
        h[1, :3] = np.nan
        for P in (V[None], np.broadcast_to(V, (9,) + V.shape).copy()):
            ref = _chord_ends_all_edges(P, h, p.lengths)
            ch = _chord_from(p, P, h)
            for side, got in (("right", (ch.x_right, ch.edge_right, ch.w_right)),
                              ("left", (ch.x_left, ch.edge_left, ch.w_left))):
                x, e = _chord_end(P, h, side)
                for a, b in zip((x, e, *got), ref[side][:2] + ref[side]):
                    assert np.array_equal(a, b, equal_nan=True)


def test_chord_misses_above_the_part():
    p = load_problem("fig11")
    ch = chord(p, 0.0, 200.0)
    assert np.isnan(ch.x_right[0]) and ch.edge_right[0] == -1


@pytest.mark.parametrize("name,d", [("fig11", 4.0), ("fig11", 20.0), ("tall_thin", 10.0),
                                    ("many_vertices", 8.0)])
def test_theta_T_com_above_A_prime(name, d):
    p = load_problem(name)
    tT = theta_T(p, d)
    if tT >= p.theta_l:
        # COM never passes A': check on a grid that it stays right of A'
        th = np.linspace(0, p.theta_l * 0.999, 400)
        xa = d / np.tan(p.omega + th)
        assert np.all(com_position(p, th)[:, 0] > xa)
        return
    xa = d / math.tan(p.omega + tT)
    assert com_position(p, tT)[0, 0] == pytest.approx(xa, abs=1e-7)
    assert chord(p, tT, d).x_left[0] == pytest.approx(xa, abs=1e-7)  # A' on e_n there


@pytest.mark.parametrize("name", ["fig11", "lever", "tall_thin"])
def test_theta_T_many_is_brentq_on_eq_1(name):
    """The vectorised bisection against scipy's brentq on the scalar eq. (1), in the
    first bracketing interval of the same 721-angle scan, over heights where the COM
    passes A' early, late and never."""
    from scipy.optimize import brentq

    p = load_problem(name)
    rho, eta, om = p.rho, p.eta, p.omega
    d = np.linspace(-2.0, 2.0 * p.char_length, 150)
    grid = np.linspace(0.0, p.theta_l * (1 - 1e-9), 721)
    got = theta_T_many(p, d)
    roots = 0
    for di, g in zip(d, got):
        def f(t, di=di):
            return rho * math.cos(eta + t) - di / math.tan(om + t)
        v = np.array([f(t) for t in grid])
        if v[0] <= 0:
            assert g == 0.0
            continue
        k = np.flatnonzero(v <= 0)
        if not k.size:
            assert g == p.theta_l
            continue
        roots += 1
        assert g == pytest.approx(brentq(f, grid[k[0] - 1], grid[k[0]], xtol=1e-13), abs=2e-13)
    assert roots >= 5   # fig11: 7 of these heights give a root


def test_importing_the_package_leaves_scipy_optimize_out():
    """Every process imports the package, the optimiser's helper at its boot;
    scipy.optimize alone cost 0.2 s there."""
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", "import sys, gripalign_opt; "
                          "print(sorted(m for m in sys.modules if m.startswith('scipy')))"],
                         capture_output=True, text=True, check=True).stdout
    assert "scipy.optimize" not in out, out
