"""Accessibility: the derivative (corrected eq. 18-19) against finite differences."""

import numpy as np
import pytest

from gripalign_opt import certify, load_problem
from gripalign_opt._random import random_design, random_problem
from gripalign_opt.accessibility import (chord_end_rate, clearance_B, clearance_B_prime,
                                         clearance_rates, h_theta)
from gripalign_opt.geometry import chord


@pytest.mark.parametrize("seed", range(8))
def test_chord_end_rate_is_the_derivative(seed):
    rng = np.random.default_rng(seed)
    p = random_problem(rng)
    for _ in range(20):
        t = rng.uniform(0.01, p.theta_d)
        h = rng.uniform(0.05, 0.95) * p.vertices[:, 1].max()
        for side, key in (("right", "x_right"), ("left", "x_left")):
            e0 = getattr(chord(p, t, h), "edge_" + side)[0]
            dt = 1e-6
            xp = getattr(chord(p, t + dt, h), key)[0]
            xm = getattr(chord(p, t - dt, h), key)[0]
            same = (getattr(chord(p, t + dt, h), "edge_" + side)[0] == e0
                    == getattr(chord(p, t - dt, h), "edge_" + side)[0])
            if e0 < 0 or not same:
                continue
            fd = (xp - xm) / (2 * dt)
            assert chord_end_rate(p, t, h, side)[0] == pytest.approx(fd, rel=1e-5, abs=1e-5)


def test_clearance_rates_and_h_theta():
    p = load_problem("fig11")
    dA, dAp, dB, dBp = 95.57, 3.71, 32.27, 77.48
    th = np.linspace(0.02, p.theta_d, 30)
    rB, rBp = clearance_rates(p, th, dA, dAp, dB, dBp)
    dt = 1e-6
    fdB = (clearance_B(p, th + dt, dA, dB, 0.0) - clearance_B(p, th - dt, dA, dB, 0.0)) / (2 * dt)
    fdBp = (clearance_B_prime(p, th + dt, dAp, dBp, 0.0)
            - clearance_B_prime(p, th - dt, dAp, dBp, 0.0)) / (2 * dt)
    assert rB == pytest.approx(fdB, rel=1e-5, abs=1e-5)
    assert rBp == pytest.approx(fdBp, rel=1e-5, abs=1e-5)
    # at d_B = h_theta the point on its edge has no horizontal velocity relative to A
    e = chord(p, th, dB).edge_right
    for k in range(th.size):
        hz = h_theta(p, th[k], dA, int(e[k]), "right")[0]
        r = chord_end_rate(p, th[k], dA, "right")[0]
        X, Z = (p.vertices[e[k]] @ np.array([[np.cos(th[k]), np.sin(th[k])],
                                              [-np.sin(th[k]), np.cos(th[k])]]))
        xi = th[k] + p.psi[e[k]]
        rate_at_h = -Z - X / np.tan(xi) - (hz - Z) / np.sin(xi) ** 2
        assert rate_at_h == pytest.approx(r, abs=1e-8)


def test_paper_derivative_test_is_sufficient_not_necessary():
    """Whenever the paper's derivative test passes, the exact gap test passes too."""
    rng = np.random.default_rng(5)
    n_paper = n_exact_only = 0
    for _ in range(30):
        p = random_problem(rng)
        for _ in range(6):
            d = random_design(p, rng)
            c = certify(p, d, window=False)
            cond = {x.name: x.ok for x in c.conditions}
            for role, name in (("B", "accessibility B"), ("B_prime", "accessibility B'")):
                if c.paper_accessibility_test[role]:
                    n_paper += 1
                    assert cond[name]
                elif cond[name]:
                    n_exact_only += 1
    assert n_paper > 20
    assert n_exact_only > 0
