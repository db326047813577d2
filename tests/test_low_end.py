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

import math

import numpy as np
import pytest

from gripalign_opt import offset_response, sample_designs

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
