"""The certificate: the paper's numbers, resolution, invariances, the offset window."""

import math

import numpy as np
import pytest

from gripalign_opt import Design, certify, example_design, offset_response, offset_window
from gripalign_opt._random import random_design, random_problem
from gripalign_opt.problem import Problem


def _perturbed_fig12(rng, n, scale=1.0):
    d0 = example_design("fig12")
    h0 = d0.heights
    out = []
    while len(out) < n:
        h = {k: v + rng.normal(0, scale) for k, v in h0.items()}
        try:
            out.append(Design.from_heights(d0.problem, h["d_A"], h["d_A_prime"], h["d_B"],
                                           h["d_B_prime"], method="perturbed"))
        except ValueError:
            continue
    return out


def test_fig12_certified_with_tightest_condition_16():
    d = example_design("fig12")
    c = certify(d.problem, d)
    assert c.valid
    t = c.tightest
    assert t.name == "toppling (16)" and t.theta_deg == 0.0
    # closed form: at theta = 0 the top vertex v4 sits at 96.2 mm
    assert t.slack == pytest.approx(96.2 - d.heights["d_A"], abs=1e-9)
    assert 0.55 < t.slack < 0.65
    assert c.margin_mm == pytest.approx(t.slack)
    assert 0 < c.closure_margin <= 0.25
    lo, hi = c.offset_window_mm
    assert lo < 0 < hi
    # the window's upper end is where A at d_A + delta reaches v4 at theta = 0 (16)
    assert hi == pytest.approx(t.slack, abs=0.01)
    assert c.critical_angles_deg["theta_C"] == pytest.approx(27.37, abs=0.01)
    assert c.critical_angles_deg["theta_l"] == pytest.approx(54.17, abs=0.01)


def test_offset_window_matches_a_fine_scan():
    d = example_design("fig12")
    lo, hi = offset_window(d.problem, d)
    ds = np.arange(-1.5, 1.5, 0.01)
    al = np.array([offset_response(d.problem, d, x).aligned for x in ds])
    inside = ds[al]
    # the scan's aligned set around 0 is one interval, matching the window to 0.01 mm
    assert inside.min() == pytest.approx(lo, abs=0.011)
    assert inside.max() == pytest.approx(hi, abs=0.011)
    assert np.all(al[(ds > lo + 0.011) & (ds < hi - 0.011)])


def test_offset_outcomes_name_the_failure():
    d = example_design("fig12")
    lo, hi = offset_window(d.problem, d)
    below = offset_response(d.problem, d, lo - 0.05)
    above = offset_response(d.problem, d, hi + 0.05)
    assert below.outcome == "jammed early"
    assert below.final_theta_deg < d.problem.theta_d_deg - 2 + 0.1
    assert above.outcome == "ejected: A passes over the part (16)"
    assert offset_response(d.problem, d, -50).outcome == "tip below table"


def _designs_for_resolution(n_random=150, n_fig12=50):
    rng = np.random.default_rng(2024)
    designs = [example_design("fig12")] + _perturbed_fig12(rng, n_fig12)
    while len(designs) < 1 + n_fig12 + n_random:
        p = random_problem(rng)
        designs.append(random_design(p, rng))
    return designs


@pytest.mark.heavy
def test_resolution_is_fine_enough():
    """Refining theta 4x and the friction grid changes no verdict on 201 designs."""
    designs = _designs_for_resolution()
    n_valid = 0
    for d in designs:
        a = certify(d.problem, d, window=False)
        b = certify(d.problem, d, window=False, resolution_deg=0.0125,
                    friction=d.problem.friction.grid(7))
        assert a.valid == b.valid
        assert [c.ok for c in a.conditions] == [c.ok for c in b.conditions]
        if a.valid:
            n_valid += 1
            assert a.margin_mm == pytest.approx(b.margin_mm, abs=0.02)
    assert n_valid >= 20


@pytest.mark.heavy
def test_window_resolution_is_fine_enough():
    rng = np.random.default_rng(9)
    for d in [example_design("fig12")] + _perturbed_fig12(rng, 6, scale=0.7):
        a = certify(d.problem, d)
        if not a.valid:
            continue
        w = offset_window(d.problem, d, resolution_deg=0.0125)
        assert a.offset_window_mm == pytest.approx(w, abs=0.01)


def _mirror_spec(spec):
    s = dict(spec)
    s["vertices"] = [[-x, z] for x, z in spec["vertices"]]
    s["com"] = [-spec["com"][0], spec["com"][1]]
    s["direction"] = "cw" if spec.get("direction", "ccw") == "ccw" else "ccw"
    return s


def test_mirror_symmetry():
    d = example_design("fig12")
    pm = Problem.from_spec(_mirror_spec(d.problem.to_dict()))
    assert pm.frame.mirrored
    assert np.allclose(pm.vertices, d.problem.vertices)
    h = d.heights
    dm = Design.from_heights(pm, h["d_A"], h["d_A_prime"], h["d_B"], h["d_B_prime"])
    a, b = certify(d.problem, d), certify(pm, dm)
    assert a.valid == b.valid and a.offset_window_mm == pytest.approx(b.offset_window_mm)
    # the user-frame tips of the cw task are the mirror images of the ccw ones
    ua = d.problem.frame.to_user(np.array([[c.x, c.z] for c in d.tips.values()]))
    ub = pm.frame.to_user(np.array([[c.x, c.z] for c in dm.tips.values()]))
    assert np.allclose(ub, ua * [-1, 1])


@pytest.mark.parametrize("s", [0.5, 2.0, 3.7])
def test_scaling(s):
    """Scaling the part by s scales heights, slacks and the window by s; angles unchanged."""
    d = example_design("fig12")
    ps = d.problem.scaled(s)
    h = d.heights
    ds = Design.from_heights(ps, *(s * h[k] for k in ("d_A", "d_A_prime", "d_B", "d_B_prime")))
    a, b = certify(d.problem, d), certify(ps, ds)
    assert a.valid == b.valid
    for ca, cb in zip(a.conditions, b.conditions):
        assert ca.ok == cb.ok
        if ca.unit == "mm" and math.isfinite(ca.slack):
            assert cb.slack == pytest.approx(s * ca.slack, rel=1e-6, abs=1e-9)
        elif ca.unit in ("deg", "-") and math.isfinite(ca.slack):
            assert cb.slack == pytest.approx(ca.slack, rel=1e-6, abs=1e-9)
    assert b.offset_window_mm == pytest.approx(tuple(s * x for x in a.offset_window_mm),
                                               abs=0.01 * s + 0.004)


def test_input_frame_and_vertex_order_do_not_matter():
    d = example_design("fig12")
    spec = d.problem.to_dict()
    ang = math.radians(-123.0)
    R = np.array([[math.cos(ang), -math.sin(ang)], [math.sin(ang), math.cos(ang)]])
    V = np.array(spec["vertices"]) @ R.T + [40.0, -7.0]
    com = R @ np.array(spec["com"]) + [40.0, -7.0]
    order = [2, 1, 0, 4, 3]  # clockwise, starting at v3
    spec2 = dict(spec, vertices=V[order].tolist(), com=com.tolist(), resting_edge=2)
    p2 = Problem.from_spec(spec2)
    assert np.allclose(p2.vertices, d.problem.vertices)
    h = d.heights
    d2 = Design.from_heights(p2, h["d_A"], h["d_A_prime"], h["d_B"], h["d_B_prime"])
    a, b = certify(d.problem, d), certify(p2, d2)
    assert a.to_dict()["conditions"] == b.to_dict()["conditions"]
    assert a.offset_window_mm == pytest.approx(b.offset_window_mm)


def test_invalid_designs_say_why():
    d = example_design("fig12")
    p, h = d.problem, d.heights
    low_A = Design.from_heights(p, 30.0, h["d_A_prime"], h["d_B"], h["d_B_prime"])
    c = certify(p, low_A, window=False)
    assert not c.valid and "toppling (15)" in [x.name for x in c.failed]
    f = [x for x in c.conditions if x.name == "toppling (15)"][0]
    assert f.slack < 0 and f.theta_deg is not None
    assert c.to_dict()["offset_window_mm"] is None
    # B' placed where the part reaches it long before theta_d
    bad_Bp = Design.from_heights(p, h["d_A"], h["d_A_prime"], h["d_B"], 30.0)
    c = certify(p, bad_Bp)
    assert not c.valid and "accessibility B'" in [x.name for x in c.failed]
    assert c.offset_window_mm == (0.0, 0.0)
