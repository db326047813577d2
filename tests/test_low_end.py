"""The low end of the offset window against an independent brute force of B''s early
contact.

A' and B' ride on one jaw.  A' pushes the part, so it touches the part at its height
throughout the toppling, and B''s gap at angle theta with the gripper shifted by delta is

    c(theta, delta) = xL(theta, d_B' + delta) - xL(theta, d_A' + delta) - X,
    X = xL(theta_d, d_B') - xL(theta_d, d_A')      (all tips touch at theta_d, delta = 0),

xL(theta, h) the left end of the part's chord at height h in the pose theta.  An offset
delta < 0 can only be aligned if B' has not met the part before theta_d - tol, so
c(theta, delta) >= 0 on [0, theta_d - tol]: every window's low end lies within the offsets
that pass this, and where the certificate says B' jammed early just below the low end, the
two must agree.  The geometry here is numpy on the part's vertices, not the package's.
"""

import itertools
import math

import numpy as np
import pytest

from gripalign_opt import Design, certify, offset_response, sample_designs
from gripalign_opt.closure import form_closure_minors

LATTICE = 0.005   # mm, the offset lattice of DESIGN.md


def _left_end(vertices: np.ndarray, theta: float, h: np.ndarray) -> np.ndarray:
    """Left end x of the chord at heights ``h`` of the convex part rotated ccw by
    ``theta`` about the origin (its pivot); NaN off the part."""
    c, s = math.cos(theta), math.sin(theta)
    P = vertices @ np.array([[c, s], [-s, c]])
    top, bot = int(np.argmax(P[:, 1])), int(np.argmin(P[:, 1]))
    chain = [top]
    while chain[-1] != bot:             # ccw from the top vertex: down the left side
        chain.append((chain[-1] + 1) % len(P))
    z, x = P[chain][::-1, 1], P[chain][::-1, 0]
    return np.interp(h, z, x, left=np.nan, right=np.nan)


def _b_prime_steps(problem, d_Ap: np.ndarray, d_Bp: np.ndarray, *, n_theta: int = 81,
                   max_steps: int = 700) -> np.ndarray:
    """Lattice steps below 0 that B''s gap passes before it first fails (capped)."""
    V = np.asarray(problem.vertices, dtype=float)
    X = _left_end(V, problem.theta_d, d_Bp) - _left_end(V, problem.theta_d, d_Ap)
    delta = -LATTICE * np.arange(1, max_steps + 1)
    first_bad = np.full(d_Ap.size, max_steps + 1)
    for th in np.linspace(0.0, problem.theta_d - problem.orientation_tolerance, n_theta):
        gap = (_left_end(V, th, d_Bp[:, None] + delta) - _left_end(V, th, d_Ap[:, None] + delta)
               - X[:, None])
        bad = gap < -1e-9           # NaN: B' above the part, no contact
        first_bad = np.minimum(first_bad, np.where(bad.any(axis=1), bad.argmax(axis=1) + 1,
                                                   max_steps + 1))
    return first_bad - 1


@pytest.fixture(scope="module")
def sampled(fig11):
    return sample_designs(fig11, 8, progress=False).designs


def test_the_brute_force_is_for_this_part(fig11):
    assert fig11.direction == "ccw"     # the pose above rotates ccw
    assert abs(_left_end(np.asarray(fig11.vertices, float), 0.0, np.array([10.0]))[0]
               - (-32.2 * 10.0 / 44.6)) < 1e-9    # on e5, v5 -> v1 at rest


def test_no_low_end_is_below_b_primes_bound(fig11, sampled):
    H = np.array([d.arrays()[0] for d in sampled])
    lo = np.array([d.certificate.offset_window_mm[0] for d in sampled])
    steps = _b_prime_steps(fig11, H[:, 1], H[:, 3])
    aligned_steps = np.round(-lo / LATTICE).astype(int)
    assert np.all(aligned_steps <= steps), np.flatnonzero(aligned_steps > steps)
    # the bound has teeth: it is the low end of many designs
    assert np.mean(aligned_steps == steps) > 0.8


def test_where_b_prime_jams_early_the_low_end_is_the_bound(fig11, sampled, fig11_optimum):
    designs = [fig11_optimum.design] + list(sampled[:40])
    H = np.array([d.arrays()[0] for d in designs])
    steps = _b_prime_steps(fig11, H[:, 1], H[:, 3])
    checked = 0
    for d, n in zip(designs, steps):
        lo = d.certificate.offset_window_mm[0]
        below = offset_response(fig11, d, lo - LATTICE)
        if below.outcome == "jammed early" and below.first_contact == "B_prime":
            assert round(-lo / LATTICE) == n, (d.arrays()[0], lo, n * LATTICE)
            checked += 1
    assert checked >= 10
    # the optimum's low end is B' meeting the part early
    lo = fig11_optimum.design.certificate.offset_window_mm[0]
    assert offset_response(fig11, fig11_optimum.design, lo - LATTICE).first_contact == "B_prime"


def _inward_normal_angles(vertices: np.ndarray) -> np.ndarray:
    """Directions (rad, in [0, 2 pi)) of the inward normals of a ccw polygon's edges
    e_{i+1} = v_i -> v_{i+1}; a rotation of the part turns them all alike."""
    d = np.roll(vertices, -1, axis=0) - vertices
    return np.arctan2(d[:, 0], -d[:, 1]) % (2 * math.pi)


def test_b_prime_beside_a_prime_cannot_hold_the_part(fig11, sampled):
    """The bound above is for B' on e4.  The only other edge B' may touch at theta_d is
    e_n = e5, A''s own; there the four contact normals are those of e5 and of the two
    visible edges under A and B, and on fig11 every such triple lies in an open half-plane
    (their largest circular gap exceeds 180 degrees), so a translation frees the part from
    all four tips: no form closure, whatever the heights.  So every fig11 design has B' on
    e4 and the bound holds for all of them."""
    V = np.asarray(fig11.vertices, dtype=float)
    c, s = math.cos(fig11.theta_d), math.sin(fig11.theta_d)
    P = V @ np.array([[c, s], [-s, c]])
    dz = np.roll(P[:, 1], -1) - P[:, 1]
    visible = np.flatnonzero(dz > 1e-9)           # A, B touch these (right side)
    invisible = np.flatnonzero(dz < -1e-9)        # A', B' touch these (left side)
    n_e = V.shape[0] - 1                          # e_n, 0-based
    assert set(invisible) == {n_e - 1, n_e}       # e4 and e5
    ang = _inward_normal_angles(V)
    for a, b in itertools.product(visible, visible):
        t = np.sort(ang[[a, b, n_e]])
        gaps = np.diff(np.concatenate([t, [t[0] + 2 * math.pi]]))
        assert gaps.max() > math.pi + 1e-3, (a, b, np.degrees(gaps))
    # the package's closure test agrees on designs of that branch
    built = 0
    for d_Ap, d_Bp, d_A, d_B in itertools.product((1.0, 4.0, 9.0), (12.0, 18.0, 24.0),
                                                  (40.0, 70.0, 95.0), (10.0, 25.0, 60.0)):
        d = Design.from_heights(fig11, d_A, d_Ap, d_B, d_Bp)
        assert d.tips["B_prime"].edge == d.tips["A_prime"].edge == n_e + 1   # 1-based
        assert not form_closure_minors(d.wrench())
        built += 1
    assert built == 81
    # and the sampler's designs all have B' on e4
    assert {d.tips["B_prime"].edge for d in sampled} == {n_e}


def test_b_prime_low_on_e4_is_reached_only_with_a_prime_at_the_table(fig11):
    """The bound's other half: B' at the bottom of e4 (below 29 mm, next to v5) never meets
    the part early, but it is accessible only when A' sits within 0.6 mm of the table, so
    such a design's low end is above -0.6 mm (A' reaches the table).  Accessibility of B'
    by brute force: its gap at delta = 0 per unit of remaining rotation stays positive on
    [0, theta_d); the package's accessibility agrees wherever that is not within 1e-3."""
    V = np.asarray(fig11.vertices, dtype=float)
    td = fig11.theta_d
    th = np.linspace(0.0, td, 801)[:-1]
    d_Ap = np.array([0.49, 0.52, 0.55, 0.6, 0.7, 1.0, 2.0, 5.0])
    d_Bp = np.array([27.75, 28.0, 28.4, 28.7, 28.95])
    A, B = [v.ravel() for v in np.meshgrid(d_Ap, d_Bp, indexing="ij")]
    X = _left_end(V, td, B) - _left_end(V, td, A)
    slack = np.full(A.size, np.inf)
    for t in th:
        gap = _left_end(V, t, B) - _left_end(V, t, A) - X
        slack = np.fmin(slack, gap / (td - t))
    assert np.all(A[slack > 0] < 0.6) and np.any(slack > 0)
    compared = 0
    for a, b, sl in zip(A, B, slack):
        d = Design.from_heights(fig11, 93.5, a, 22.89, b)
        assert d.tips["B_prime"].edge == 4       # e4, near its lower end v5
        if abs(sl) < 1e-3:
            continue
        cond = {c.name: c for c in certify(fig11, d, window=False).conditions}
        assert cond["accessibility B'"].ok == (sl > 0), (a, b, sl)
        compared += 1
    assert compared >= 30
