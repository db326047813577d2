"""Condition (15w), no wedged jam: the closed form against an LP, the simulation's cases."""

import math
from pathlib import Path

import numpy as np
import pytest

from gripalign_opt import certify, load_design, offset_response
from gripalign_opt._random import random_design, random_problem
from gripalign_opt.errors import GripAlignError
from gripalign_opt.geometry import chord
from gripalign_opt.problem import Problem
from gripalign_opt.sim.validate import wedge_equilibrium
from gripalign_opt.offset import _response_theta
from gripalign_opt.wedge import (wedge_friction, wedge_jams_grid, wedge_push_range,
                                wedge_slacks_grid)

WEDGE_DESIGN = Path(__file__).parent / "data" / "sim_wedge_design.json"


def _states(rng, n):
    """Random (problem, design, theta_deg, mu_s, mu_t, F) with A on a visible edge and
    A' on e_n -- the contacts the model assumes."""
    out = []
    while len(out) < n:
        p = random_problem(rng)
        d = random_design(p, rng)
        h = d.heights
        for _ in range(4):
            th = float(rng.uniform(0.0, p.theta_d))
            if chord(p, th, h["d_A"]).edge_right[0] < 0 or \
                    chord(p, th, h["d_A_prime"]).edge_left[0] != p.n - 1:
                continue
            # friction beyond the part's box too, pushes from 0.1 to 100 weights
            out.append((p, d, math.degrees(th), float(rng.uniform(0, 0.6)),
                        float(rng.uniform(0, 0.6)), float(10 ** rng.uniform(-1, 2))))
    return out[:n]


def test_closed_form_equals_lp_on_random_states():
    rng = np.random.default_rng(11)
    agree = wedged = free = 0
    states = _states(rng, 300)
    for p, d, th, ms, mt, F in states:
        h = d.heights
        lo, hi = wedge_push_range(p, math.radians(th), h["d_A"], h["d_A_prime"], ms, mt)
        lo, hi = float(lo[0, 0]), float(hi[0, 0])
        ours = lo <= F <= hi
        lp = wedge_equilibrium(p, d, th, ms, mt, push_weights=F)
        if min(abs(F - lo), abs(F - hi)) < 1e-6 * F:
            continue  # on the boundary the LP's tolerance decides
        agree += ours == lp
        wedged += lp
        free += not lp
    assert agree == wedged + free
    # both verdicts are well represented, so the comparison can tell them apart
    assert wedged >= 30 and free >= 30 and wedged + free >= 290



def test_fourier_motzkin_verdict_equals_lp_on_random_states():
    """The sign-only test (the offset response's) against scipy's LP, state by state."""
    rng = np.random.default_rng(12)
    agree = wedged = free = 0
    for p, d, th, ms, mt, F in _states(rng, 300):
        h = d.heights
        lo, hi = wedge_push_range(p, math.radians(th), h["d_A"], h["d_A_prime"], ms, mt)
        if min(abs(F - float(lo[0, 0])), abs(F - float(hi[0, 0]))) < 1e-6 * F:
            continue  # on the boundary the LP's tolerance decides
        jam = wedge_jams_grid(p, np.array([math.radians(th)]), np.array([h["d_A"]]),
                              np.array([h["d_A_prime"]]), np.array([[ms, mt]]),
                              push_weights=F)[0, 0]
        lp = wedge_equilibrium(p, d, th, ms, mt, push_weights=F)
        agree += bool(jam) == lp
        wedged += lp
        free += not lp
    assert agree == wedged + free
    assert wedged >= 30 and free >= 30 and wedged + free >= 290


@pytest.mark.parametrize("friction", [None, [[0.0, 0.2]], [[0.3, 3.0]]],
                         ids=["box", "mu_s=0", "A' cone past vertical"])
def test_fourier_motzkin_verdict_equals_closed_form_on_grids(friction):
    """On whole grids of random pairs of random parts: jam exactly where the closed form's
    slack is <= 0; mu_s = 0 and a wide A' cone send states to the closed-form fallback."""
    rng = np.random.default_rng(13)
    states = jams = 0
    for _ in range(12):
        p = random_problem(rng)
        th = _response_theta(p, 0.25)
        top = float(p.vertices[:, 1].max())
        dA, dAp = rng.uniform(0, top, 40), rng.uniform(0, 0.6 * top, 40)
        fr = None if friction is None else np.array(friction)
        for F in (0.3, 10.0, 100.0):
            ref = wedge_slacks_grid(p, th, dA, dAp, fr, push_weights=F) <= 0
            got = wedge_jams_grid(p, th, dA, dAp, fr, push_weights=F)
            assert np.array_equal(got, ref)
            states += ref.size
            jams += int(ref.sum())
    assert jams > 0.01 * states and jams < 0.99 * states   # both verdicts occur

def test_corner_is_the_worst_friction_value():
    """Brute force over the 5 x 5 friction grid: no value wedges where the corner does not."""
    rng = np.random.default_rng(3)
    for _ in range(6):
        p = random_problem(rng)
        d = random_design(p, rng)
        theta = np.linspace(0, p.theta_d, 60)
        h = d.heights
        args = (p, theta, np.array([h["d_A"]]), np.array([h["d_A_prime"]]))
        corner = wedge_slacks_grid(*args)
        for ms, mt in p.friction.grid():
            s = wedge_slacks_grid(*args, np.array([[ms, mt]]))
            assert np.all(corner <= s + 1e-9)
    fr = np.array([[0.1, 0.2], [0.3, 0.1], [0.2, 0.1], [0.0, 0.2]])
    assert sorted(map(tuple, wedge_friction(p, fr))) == [(0.1, 0.2), (0.3, 0.1)]


# pymunk on the wedge design at delta = 0 (gripalign_opt.sim.simulate, default scene,
# F = 10 weights): (mu_s, mu_t) -> stall angle (deg) of a jam, None for success.
# Measured on this branch; see formulations/toppling_conditions.md, (15w).
_SIM_82 = {(0.0, 0.159): None, (0.05, 0.151): None, (0.05, 0.159): 9.76,
           (0.1, 0.141): None, (0.1, 0.159): 9.44, (0.15, 0.151): 9.65, (0.2, 0.159): 8.82,
           (0.24, 0.151): 9.11, (0.24, 0.159): 6.01, ("max", 0.141): 5.81,
           ("max", "max"): 3.75}


def test_simulated_wedge_design_is_rejected_where_the_engines_stall():
    """formulations/simulation.md, item 2, and the pymunk runs above: every simulated jam
    lies inside the closed form's wedge band, every simulated success (here) has none."""
    d = load_design(WEDGE_DESIGN)
    p = d.problem
    h = d.heights
    assert p.jaw_force_weights == 10.0
    theta = np.radians(np.linspace(0, p.theta_d_deg, 1201))
    for (ms, mt), stall in _SIM_82.items():
        ms = p.friction.mu_s_max if ms == "max" else ms
        mt = p.friction.mu_t_max if mt == "max" else mt
        s = wedge_slacks_grid(p, theta, np.array([h["d_A"]]), np.array([h["d_A_prime"]]),
                              np.array([[ms, mt]]))[0]
        band = np.degrees(theta[s <= 0])
        if stall is None:
            assert band.size == 0, (ms, mt)
        else:
            assert band.size and band.min() - 0.05 <= stall <= band.max() + 0.05, (ms, mt)
    c = certify(p, d, window=False)
    assert not c.valid
    assert [x.name for x in c.failed] == ["wedged jam (15w)"]
    assert c.failed[0].unit == "weights" and 3.0 <= c.failed[0].theta_deg <= 10.0
    r = offset_response(p, d, 0.0)
    assert r.outcome == "stalls: wedged jam (15w)" and 2.5 < r.final_theta_deg < 3.75


def test_fig12_has_no_wedge(fig11, fig12):
    c = certify(fig11, fig12, window=False)
    w = [x for x in c.conditions if x.name == "wedged jam (15w)"]
    assert c.valid and len(w) == 1 and w[0].ok and w[0].slack > 5


def test_jaw_force_field():
    base = {"vertices": [[0, 0], [40, 0], [40, 60], [0, 60]], "com": [20, 30],
            "theta_d_deg": 20}
    assert Problem.from_spec(base).jaw_force_weights == 10.0
    q = Problem.from_spec(dict(base, jaw_force_weights=25))
    assert q.jaw_force_weights == 25.0 and q.scaled(2.0).jaw_force_weights == 25.0
    for bad in (0, -1.0, float("inf"), "10", True):
        with pytest.raises(GripAlignError, match="jaw_force_weights"):
            Problem.from_spec(dict(base, jaw_force_weights=bad))


def test_written_out_minors_equal_the_cofactor_expansion():
    """The minors of (15w)'s closed form, written out for P's generators (-+mu_s, 1, 0) and
    b = (0, 1, t), equal the plain 3 x 3 cofactor expansion bit for bit on finite states
    (up to the sign of a zero), friction 0 included."""
    from itertools import combinations

    from gripalign_opt.wedge import _TRIPLES, _det3, _grid_columns, _minors

    rng = np.random.default_rng(21)
    n_states = 0
    for _ in range(6):
        p = random_problem(rng)
        th = np.linspace(0.0, p.theta_d, 60)
        top = float(np.ptp(p.vertices[:, 1]))
        dA, dAp = rng.uniform(0.05 * top, top, 20), rng.uniform(0.05 * top, top, 20)
        for ms, mt in ((0.3, 0.2), (0.0, 0.4), (0.5, 0.0), tuple(rng.uniform(0, 1, 2))):
            e, cols, b = _grid_columns(p, th, dA, dAp, ms, mt)
            D, Eb = _minors(cols, b)
            fin = np.all([np.isfinite(np.broadcast_to(v, e.shape)) for c in cols for v in c],
                         axis=0)
            for (i, j, k), d in zip(_TRIPLES, D):
                ref = np.broadcast_to(_det3(cols[i], cols[j], cols[k]), e.shape)
                assert np.array_equal(np.broadcast_to(d, e.shape)[fin], ref[fin])
            for m, n in combinations(range(6), 2):
                ref = np.broadcast_to(_det3(b, cols[m], cols[n]), e.shape)
                assert np.array_equal(np.broadcast_to(Eb[m, n], e.shape)[fin], ref[fin])
            n_states += int(fin.sum())
    assert n_states > 10_000
