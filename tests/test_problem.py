"""Tests of gripalign_opt.problem: validation, canonical frame, mirror image, friction, parts.

Expected values come from the part-file definitions in DESIGN.md and from independent
geometry written here (rotations, signed areas, half-planes), not from the module's output.
"""

from __future__ import annotations

import json
import math
import re
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from gripalign_opt.errors import GripAlignError
from gripalign_opt.problem import (
    PAPER_ALPHA_S_MAX_DEG,
    PAPER_ALPHA_T_DEG,
    Friction,
    Problem,
    embedded_parts,
    load_problem,
)

# The paper's Fig. 11 part (Sec. VIII), canonical frame.
FIG11_V = np.array([[0.0, 0.0], [51.2, 0.0], [64.1, 57.2], [37.5, 96.2], [-32.2, 44.6]])
FIG11_COM = np.array([21.9, 42.3])

EMBEDDED = ["fig11", "lever", "tall_thin", "many_vertices", "near_theta_c"]


def fig11(**changes):
    """The Fig. 11 part-file fields, with ``changes`` applied (value None deletes a field)."""
    spec = {
        "name": "fig11",
        "vertices": FIG11_V.tolist(),
        "com": FIG11_COM.tolist(),
        "resting_edge": 1,
        "theta_d_deg": 25.0,
    }
    for k, v in changes.items():
        if v is None:
            spec.pop(k, None)
        else:
            spec[k] = v
    return spec


def rot(phi):
    c, s = math.cos(phi), math.sin(phi)
    return np.array([[c, -s], [s, c]])


def signed_area(v):
    x, z = np.asarray(v, dtype=float).T
    return 0.5 * float(np.sum(x * np.roll(z, -1) - np.roll(x, -1) * z))


def strictly_inside(v, p, tol=0.0):
    """p strictly inside the counter-clockwise convex polygon v (all edge cross products > tol)."""
    v = np.asarray(v, dtype=float)
    e = np.roll(v, -1, axis=0) - v
    r = np.asarray(p, dtype=float) - v
    return bool(np.all(e[:, 0] * r[:, 1] - e[:, 1] * r[:, 0] > tol))


NAN, INF = float("nan"), float("inf")
RECT = [[0.0, 0.0], [40.0, 0.0], [40.0, 60.0], [0.0, 60.0]]  # omega = 90 exactly: theta_l = 90


def rect(**changes):
    spec = {"vertices": RECT, "com": [20.0, 30.0], "resting_edge": 1, "theta_d_deg": 20.0}
    spec.update(changes)
    return spec


def _with_vertex(k, value):
    v = FIG11_V.tolist()
    v[k] = value
    return v


# ---------------------------------------------------------------------------- bad input
# (id, spec or zero-argument callable, accepted field names that the message must start with)
BAD_INPUT = [
    # vertices: too few, degenerate
    ("two-vertices", fig11(vertices=[[0, 0], [10, 0]]), ["vertices"]),
    ("two-distinct-vertices", fig11(vertices=[[0, 0], [10, 0], [0, 0], [10, 0]]), ["vertices"]),
    ("one-distinct-vertex", fig11(vertices=[[5, 5]] * 4, com=[5, 5]), ["vertices"]),
    ("collinear", fig11(vertices=[[0, 0], [10, 0], [25, 0], [51.2, 0]], com=[20, 0]), ["vertices"]),
    ("collinear-slanted", fig11(vertices=[[0, 0], [10, 10], [30, 30]], com=[5, 5]), ["vertices"]),
    ("vertices-not-a-list", fig11(vertices="square"), ["vertices"]),
    ("vertex-not-a-point", fig11(vertices=[[0, 0], [51.2, 0, 1], [64.1, 57.2]]), ["vertices"]),
    ("vertex-not-a-number", fig11(vertices=_with_vertex(2, ["a", 57.2])), ["vertices"]),
    # non-finite numbers
    ("vertices-nan", fig11(vertices=_with_vertex(2, [NAN, 57.2])), ["vertices"]),
    ("vertices-inf", fig11(vertices=_with_vertex(3, [37.5, INF])), ["vertices"]),
    ("vertices-minus-inf", fig11(vertices=_with_vertex(0, [-INF, 0.0])), ["vertices"]),
    ("com-nan", fig11(com=[NAN, 42.3]), ["com"]),
    ("com-inf", fig11(com=[21.9, INF]), ["com"]),
    ("com-wrong-shape", fig11(com=[21.9, 42.3, 0.0]), ["com"]),
    ("theta_d-nan", fig11(theta_d_deg=NAN), ["theta_d_deg"]),
    ("theta_d-inf", fig11(theta_d_deg=INF), ["theta_d_deg"]),
    ("theta_d-string", fig11(theta_d_deg="25"), ["theta_d_deg"]),
    # centre of mass
    ("com-outside", fig11(com=[100.0, 100.0]), ["com"]),
    ("com-outside-below", fig11(com=[20.0, -1.0]), ["com"]),
    ("com-on-resting-edge", fig11(com=[25.6, 0.0]), ["com"]),
    ("com-on-edge-e3", fig11(com=[(64.1 + 37.5) / 2, (57.2 + 96.2) / 2]), ["com"]),
    ("com-on-vertex", fig11(com=[37.5, 96.2]), ["com"]),
    ("com-on-P", fig11(com=[0.0, 0.0]), ["com"]),
    # resting pose not stable: COM inside the hull but not strictly above the resting edge
    ("unstable-com-left-of-P", fig11(com=[-5.0, 30.0]), ["resting_edge"]),
    ("unstable-com-above-P", fig11(com=[0.0, 30.0]), ["resting_edge"]),
    ("unstable-com-right", fig11(com=[55.0, 30.0]), ["resting_edge"]),
    ("unstable-com-above-v2", fig11(com=[51.2, 30.0]), ["resting_edge"]),
    # theta_d
    ("theta_d-zero", fig11(theta_d_deg=0.0), ["theta_d_deg"]),
    ("theta_d-negative", fig11(theta_d_deg=-5.0), ["theta_d_deg"]),
    ("theta_d-at-theta_l", rect(theta_d_deg=90.0), ["theta_d_deg"]),
    ("theta_d-beyond-theta_l", fig11(theta_d_deg=54.2), ["theta_d_deg"]),
    ("theta_d-far-beyond", fig11(theta_d_deg=200.0), ["theta_d_deg"]),
    # friction
    ("alpha_s-negative", fig11(alpha_s_max_deg=-1.0), ["alpha_s_max_deg"]),
    ("alpha_t-negative", fig11(alpha_t_deg=[-1.0, 5.0]), ["alpha_t_deg"]),
    ("mu_s-negative", fig11(mu_s_max=-0.1), ["mu_s_max"]),
    ("mu_t-negative", fig11(mu_t=[-0.1, 0.2]), ["mu_t"]),
    ("alpha_t-inverted", fig11(alpha_t_deg=[5.0, 0.0]), ["alpha_t_deg"]),
    ("mu_t-inverted", fig11(mu_t=[0.2, 0.1]), ["mu_t"]),
    ("alpha_s-90", fig11(alpha_s_max_deg=90.0), ["alpha_s_max_deg"]),
    ("alpha_s-120", fig11(alpha_s_max_deg=120.0), ["alpha_s_max_deg"]),
    ("alpha_t-90", fig11(alpha_t_deg=[0.0, 90.0]), ["alpha_t_deg"]),
    ("alpha_t-nan", fig11(alpha_t_deg=[0.0, NAN]), ["alpha_t_deg"]),
    ("mu_s-inf", fig11(mu_s_max=INF), ["mu_s_max"]),
    ("alpha_t-not-a-pair", fig11(alpha_t_deg=5.0), ["alpha_t_deg"]),
    ("alpha_s-and-mu_s", fig11(alpha_s_max_deg=10.0, mu_s_max=0.1), ["alpha_s_max_deg", "mu_s_max"]),
    ("alpha_t-and-mu_t", fig11(alpha_t_deg=[0.0, 5.0], mu_t=[0.0, 0.1]), ["alpha_t_deg", "mu_t"]),
    # clearance
    ("clearance-negative", fig11(clearance=-0.5), ["clearance"]),
    ("clearance-nan", fig11(clearance=NAN), ["clearance"]),
    ("clearance-half-edge", rect(clearance=20.0), ["clearance"]),  # e1 = 40 mm = 2 eps
    ("clearance-too-large", fig11(clearance=30.0), ["clearance"]),  # e3 = 47.2 mm < 2 eps
    # fields
    ("unknown-field", fig11(colour="red"), ["colour"]),
    ("misspelt-field", fig11(theta_d=25.0), ["theta_d"]),
    ("missing-vertices", fig11(vertices=None), ["vertices"]),
    ("missing-com", fig11(com=None), ["com"]),
    ("missing-theta_d", fig11(theta_d_deg=None), ["theta_d_deg"]),
    ("direction-bad", fig11(direction="up"), ["direction"]),
    ("orientation-tolerance-zero", fig11(orientation_tolerance_deg=0.0), ["orientation_tolerance_deg"]),
    ("name-empty", fig11(name=""), ["name"]),
    ("not-a-mapping", lambda: Problem.from_spec([1, 2, 3]), ["part"]),
    ("unknown-embedded-part", lambda: load_problem("no_such_part"), ["part"]),
    ("missing-part-file", lambda: load_problem("/nonexistent/dir/part.toml"), ["part file"]),
    # resting edge
    ("resting_edge-zero", fig11(resting_edge=0), ["resting_edge"]),
    ("resting_edge-too-large", fig11(resting_edge=6), ["resting_edge"]),
    ("resting_edge-bool", fig11(resting_edge=True), ["resting_edge"]),
    ("resting_edge-float", fig11(resting_edge=1.0), ["resting_edge"]),
    # listed v1, v3, v2, v4, v5: e1 = v1 -> v3 is a diagonal of the hull
    ("resting_edge-diagonal", fig11(vertices=FIG11_V[[0, 2, 1, 3, 4]].tolist()), ["resting_edge"]),
    # an edge to a vertex dropped by the hull
    ("resting_edge-to-dropped-vertex",
     fig11(vertices=[[0, 0], [51.2, 0], [50.0, 28.0], [64.1, 57.2], [37.5, 96.2], [-32.2, 44.6]],
           resting_edge=2),
     ["resting_edge"]),
    ("no-obvious-resting-edge", fig11(resting_edge=None, vertices=[[0, 0], [10, -5], [20, 0],
                                                                    [10, 30]], com=[10, 5]),
     ["resting_edge"]),
]


@pytest.mark.parametrize("case, fields", [(c, f) for _, c, f in BAD_INPUT],
                         ids=[i for i, _, _ in BAD_INPUT])
def test_bad_input_raises_one_line_error_naming_the_field(case, fields):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # a dropped-vertex warning is not the point
        with pytest.raises(GripAlignError) as info:
            case() if callable(case) else Problem.from_spec(case)
    assert isinstance(info.value, ValueError)
    msg = str(info.value)
    assert "\n" not in msg and msg.strip() == msg, repr(msg)
    pattern = "|".join(re.escape(f) for f in fields)
    assert re.match(rf"({pattern})(\[\d+\])?: \S", msg), msg


def test_error_is_a_value_error():
    assert issubclass(GripAlignError, ValueError)


def test_non_convex_polygon_warns_names_dropped_vertex_and_uses_hull():
    dent = [50.0, 28.0]  # inside the hull, next to e2
    verts = [[0.0, 0.0], [51.2, 0.0], dent, [64.1, 57.2], [37.5, 96.2], [-32.2, 44.6]]
    with pytest.warns(UserWarning, match=r"\(50, 28\)") as rec:
        p = Problem.from_spec(fig11(vertices=verts))
    assert "\n" not in str(rec[0].message)
    np.testing.assert_allclose(p.vertices, FIG11_V, atol=1e-12)
    np.testing.assert_allclose(p.com, FIG11_COM, atol=1e-12)
    assert p.n == 5
    assert p.dropped_vertices == ((50.0, 28.0),)


def test_collinear_vertex_is_dropped_with_warning():
    mid = [(64.1 + 37.5) / 2, (57.2 + 96.2) / 2]  # midpoint of e3
    verts = FIG11_V.tolist()
    verts.insert(3, mid)
    with pytest.warns(UserWarning, match="dropped"):
        p = Problem.from_spec(fig11(vertices=verts))
    np.testing.assert_allclose(p.vertices, FIG11_V, atol=1e-9)


def test_convex_input_does_not_warn():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        p = Problem.from_spec(fig11())
    assert p.dropped_vertices == ()


def test_good_spec_defaults():
    p = Problem.from_spec(fig11())
    assert p.clearance == 1.0
    assert p.orientation_tolerance == pytest.approx(math.radians(2.0))
    assert p.direction == "ccw"
    assert p.friction.alpha_s_max == pytest.approx(math.radians(PAPER_ALPHA_S_MAX_DEG))
    assert p.friction.alpha_t == pytest.approx(tuple(map(math.radians, PAPER_ALPHA_T_DEG)))
    assert p.theta_d == pytest.approx(math.radians(25.0))
    json.dumps(p.to_dict())  # JSON-ready


# ---------------------------------------------------------------------------- frames
def test_fig11_in_rotated_translated_clockwise_listing():
    phi, b = math.radians(-123.0), np.array([17.0, -240.5])
    user = FIG11_V @ rot(phi).T + b
    user_com = rot(phi) @ FIG11_COM + b
    # listed clockwise, starting from v3: v3, v2, v1, v5, v4 -> canonical v_i is list item perm[i]
    order = [2, 1, 0, 4, 3]
    listed = user[order]
    perm = [order.index(i) for i in range(5)]
    # the resting edge v1-v2 is, in this listing, the edge from item 2 (v2) to item 3 (v1)
    p = Problem.from_spec(fig11(vertices=listed.tolist(), com=user_com.tolist(), resting_edge=2))
    np.testing.assert_allclose(p.vertices, FIG11_V, atol=1e-9)
    np.testing.assert_allclose(p.com, FIG11_COM, atol=1e-9)
    assert not p.frame.mirrored
    np.testing.assert_allclose(p.frame.to_user(p.vertices), listed[perm], atol=1e-9)
    np.testing.assert_allclose(p.frame.to_user(p.com), user_com, atol=1e-9)
    np.testing.assert_allclose(p.frame.to_canonical(listed[perm]), FIG11_V, atol=1e-9)
    np.testing.assert_allclose(p.frame.A, rot(phi), atol=1e-12)
    np.testing.assert_allclose(p.frame.b, b, atol=1e-9)


def test_fig11_translated_without_resting_edge():
    b = np.array([-3.0, 7.5])
    p = Problem.from_spec(fig11(vertices=(FIG11_V + b).tolist(), com=(FIG11_COM + b).tolist(),
                                resting_edge=None))
    np.testing.assert_allclose(p.vertices, FIG11_V, atol=1e-12)
    np.testing.assert_allclose(p.com, FIG11_COM, atol=1e-12)


@pytest.mark.parametrize("resting_edge", [1, None])
def test_mirror_image_with_cw_direction(resting_edge):
    M = np.diag([-1.0, 1.0])
    user, user_com = FIG11_V @ M, M @ FIG11_COM
    p = Problem.from_spec(fig11(vertices=user.tolist(), com=user_com.tolist(), direction="cw",
                                resting_edge=resting_edge))
    np.testing.assert_allclose(p.vertices, FIG11_V, atol=1e-9)
    np.testing.assert_allclose(p.com, FIG11_COM, atol=1e-9)
    assert p.frame.mirrored
    assert p.direction == "cw"
    np.testing.assert_allclose(p.frame.to_user(p.vertices), user, atol=1e-9)
    np.testing.assert_allclose(p.frame.to_user(p.com), user_com, atol=1e-9)
    # the user-frame turn is clockwise: a canonical point turned ccw about P moves the
    # mirrored point clockwise about the mirrored P
    q = p.frame.to_user(rot(0.1) @ p.com) - p.frame.to_user(p.vertices[0])
    r = user_com - p.frame.to_user(p.vertices[0])
    assert r[0] * q[1] - r[1] * q[0] < 0


def test_mirror_and_rotation_combined():
    M = np.diag([-1.0, 1.0])
    phi, b = math.radians(71.0), np.array([5.0, 5.0])
    A = rot(phi) @ M
    user, user_com = FIG11_V @ A.T + b, A @ FIG11_COM + b
    p = Problem.from_spec(fig11(vertices=user[::-1].tolist(), com=user_com.tolist(),
                                direction="cw", resting_edge=4))  # list item 4 -> 5 is v2 -> v1
    np.testing.assert_allclose(p.vertices, FIG11_V, atol=1e-9)
    np.testing.assert_allclose(p.com, FIG11_COM, atol=1e-9)
    np.testing.assert_allclose(p.frame.A, A, atol=1e-12)
    assert p.frame.mirrored


# Random convex polygons: points on an ellipse (an affine image of a circle is convex),
# angularly separated so that no vertex is (nearly) collinear with its neighbours.
@st.composite
def convex_tasks(draw):
    n = draw(st.integers(3, 12))
    gaps = np.array(draw(st.lists(st.floats(0.2, 1.0), min_size=n, max_size=n)))
    ang = np.cumsum(gaps / gaps.sum() * 2 * math.pi) + draw(st.floats(0, 2 * math.pi))
    size = draw(st.floats(10.0, 100.0))
    aspect = draw(st.floats(0.3, 1.0))
    ellipse = np.column_stack([np.cos(ang), aspect * np.sin(ang)]) * size / 2
    phi = draw(st.floats(-math.pi, math.pi))
    shift = np.array([draw(st.floats(-200, 200)), draw(st.floats(-200, 200))])
    pts = ellipse @ rot(phi).T + shift  # counter-clockwise
    k = draw(st.integers(0, n - 1))  # resting edge pts[k] -> pts[k+1]
    a, b = pts[k], pts[(k + 1) % n]
    # COM: from a point of the resting edge, part of the way along the inward normal to the
    # opposite boundary (half-plane intersection, independent of the code under test)
    t = draw(st.floats(0.05, 0.95))
    s = draw(st.floats(0.05, 0.95))
    base = a + t * (b - a)
    e = (b - a) / np.linalg.norm(b - a)
    nu = np.array([-e[1], e[0]])  # inward normal of a ccw polygon
    hmax = math.inf
    for j in range(n):
        if j == k:
            continue
        p0, p1 = pts[j], pts[(j + 1) % n]
        d = p1 - p0
        out = np.array([d[1], -d[0]]) / np.linalg.norm(d)  # outward normal
        den = out @ nu
        if den > 1e-12:
            hmax = min(hmax, (out @ (p0 - base)) / den)
    com = base + s * hmax * nu
    reverse = draw(st.booleans())  # list clockwise
    start = draw(st.integers(0, n - 1))
    idx = list(range(n))
    if reverse:
        idx = idx[::-1]
    idx = idx[start:] + idx[:start]
    listed = pts[idx]
    pos = {v: j for j, v in enumerate(idx)}
    ja, jb = pos[k], pos[(k + 1) % n]
    edge = min(ja, jb) + 1 if abs(ja - jb) == 1 else n  # 1-based edge in the listing
    direction = draw(st.sampled_from(["ccw", "cw"]))
    if direction == "cw":
        listed = listed @ np.diag([-1.0, 1.0])  # mirrored user frame; canonical part unchanged
        com = np.diag([-1.0, 1.0]) @ com
    theta_d = draw(st.floats(0.5, 30.0))
    return dict(listed=listed, com=com, edge=edge, direction=direction, theta_d=theta_d,
                edge_length=float(np.linalg.norm(b - a)), area=abs(signed_area(pts)), n=n,
                height=s * hmax, size=size)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(convex_tasks())
def test_random_convex_polygons_normalise(task):
    listed, com = task["listed"], task["com"]
    spec = {"vertices": listed.tolist(), "com": com.tolist(), "resting_edge": task["edge"],
            "theta_d_deg": task["theta_d"], "direction": task["direction"], "clearance": 0.0}
    try:
        p = Problem.from_spec(spec, warn=False)
    except GripAlignError as exc:
        # theta_d beyond theta_l is legitimately refused; nothing else may be
        assume(not str(exc).startswith("theta_d_deg:"))
        raise
    v = p.vertices
    assert p.n == task["n"]
    assert v[0, 0] == 0.0 and v[0, 1] == 0.0
    assert v[1, 1] == 0.0 and v[1, 0] > 0
    assert v[1, 0] == pytest.approx(task["edge_length"], rel=1e-9)
    assert signed_area(v) > 0
    assert signed_area(v) == pytest.approx(task["area"], rel=1e-9)
    assert strictly_inside(v, p.com)
    assert 0 < p.com[0] < v[1, 0]
    assert p.com[1] == pytest.approx(task["height"], rel=1e-7, abs=1e-9)
    # convex: every turn is to the left
    e = np.roll(v, -1, axis=0) - v
    f = np.roll(e, -1, axis=0)
    assert np.all(e[:, 0] * f[:, 1] - e[:, 1] * f[:, 0] > 0)
    # the frame is a rigid motion (a reflection exactly for cw tasks)
    A = p.frame.A
    np.testing.assert_allclose(A.T @ A, np.eye(2), atol=1e-12)
    assert p.frame.mirrored == (task["direction"] == "cw")
    # canonical -> user lands on the given vertices (as a set) and the given COM
    scale = task["size"]
    back = p.frame.to_user(v)
    dist = np.linalg.norm(back[:, None, :] - listed[None, :, :], axis=2)
    assert np.all(dist.min(axis=1) < 1e-9 * max(scale, 1.0) + 1e-9)
    assert len(set(dist.argmin(axis=1))) == task["n"]
    np.testing.assert_allclose(p.frame.to_user(p.com), com, atol=1e-8)
    # round trips
    np.testing.assert_allclose(p.frame.to_canonical(back), v, atol=1e-8)
    np.testing.assert_allclose(p.frame.to_canonical(p.frame.to_user(p.com)), p.com, atol=1e-9)
    # user -> canonical -> the same problem again
    again = Problem.from_spec({**spec, "vertices": back.tolist(), "resting_edge": 1,
                               "com": p.frame.to_user(p.com).tolist()}, warn=False)
    np.testing.assert_allclose(again.vertices, v, atol=1e-8)
    np.testing.assert_allclose(again.com, p.com, atol=1e-8)


# ---------------------------------------------------------------------------- friction
@settings(max_examples=100, deadline=None)
@given(st.floats(0.0, 89.0), st.floats(0.0, 89.0), st.floats(0.0, 89.0))
def test_friction_angle_mu_round_trip(a_s, a1, a2):
    lo, hi = sorted((a1, a2))
    f = Friction.from_angles(a_s, (lo, hi))
    assert f.mu_s_max == pytest.approx(math.tan(math.radians(a_s)), rel=1e-12, abs=1e-15)
    assert f.mu_t_min == pytest.approx(math.tan(math.radians(lo)), rel=1e-12, abs=1e-15)
    assert f.mu_t_max == pytest.approx(math.tan(math.radians(hi)), rel=1e-12, abs=1e-15)
    assert math.degrees(f.alpha_s_max) == pytest.approx(a_s, abs=1e-9)
    assert tuple(map(math.degrees, f.alpha_t)) == pytest.approx((lo, hi), abs=1e-9)
    g = Friction.from_angles(math.degrees(f.alpha_s_max), tuple(map(math.degrees, f.alpha_t)))
    assert (g.mu_s_max, g.mu_t_min, g.mu_t_max) == pytest.approx(
        (f.mu_s_max, f.mu_t_min, f.mu_t_max), rel=1e-9, abs=1e-15)
    # the part file accepts either form and gives the same bounds
    p_ang = Problem.from_spec(fig11(alpha_s_max_deg=a_s, alpha_t_deg=[lo, hi]))
    p_mu = Problem.from_spec(fig11(mu_s_max=f.mu_s_max, mu_t=[f.mu_t_min, f.mu_t_max]))
    for q in (p_ang, p_mu):
        assert (q.friction.mu_s_max, q.friction.mu_t_min, q.friction.mu_t_max) == pytest.approx(
            (f.mu_s_max, f.mu_t_min, f.mu_t_max), rel=1e-9, abs=1e-15)


def test_friction_paper_values():
    f = Friction.from_angles(10.0, (0.0, 5.0))
    assert f.mu_s_max == pytest.approx(0.17632698, rel=1e-7)
    assert f.mu_t_min == 0.0
    assert f.mu_t_max == pytest.approx(0.08748866, rel=1e-7)


@pytest.mark.parametrize("a_s, a_t", [(10.0, (0.0, 5.0)), (30.0, (2.0, 20.0)), (0.0, (3.0, 3.0)),
                                      (10.0, (5.0, 5.0)), (45.0, (0.0, 0.0))])
@pytest.mark.parametrize("n", [2, 3, 5, 8])
def test_friction_grid_includes_corners(a_s, a_t, n):
    f = Friction.from_angles(a_s, a_t)
    g = f.grid(n)
    assert g.ndim == 2 and g.shape[1] == 2
    corners = [(s, t) for s in (0.0, f.mu_s_max) for t in (f.mu_t_min, f.mu_t_max)]
    for c in corners:
        assert np.min(np.max(np.abs(g - np.array(c)), axis=1)) < 1e-12, (c, g)
    # inside the box
    assert np.all(g[:, 0] >= -1e-15) and np.all(g[:, 0] <= f.mu_s_max + 1e-15)
    assert np.all(g[:, 1] >= f.mu_t_min - 1e-15) and np.all(g[:, 1] <= f.mu_t_max + 1e-15)
    # the corners() helper gives exactly the distinct corners
    assert len(f.corners()) == len(set(corners))


def test_friction_rejects_bad_values():
    with pytest.raises(GripAlignError, match=r"^mu_s_max: "):
        Friction(-0.1, 0.0, 0.1)
    with pytest.raises(GripAlignError, match=r"^mu_t: "):
        Friction(0.1, 0.3, 0.1)
    with pytest.raises(GripAlignError, match=r"^alpha_t_deg: "):
        Friction.from_angles(10.0, (6.0, 5.0))
    with pytest.raises(GripAlignError, match=r"^alpha_s_max_deg: "):
        Friction.from_angles(90.0, (0.0, 5.0))


# ---------------------------------------------------------------------------- embedded parts
def test_embedded_parts_are_listed():
    assert set(EMBEDDED) <= set(embedded_parts())
    assert embedded_parts() == sorted(embedded_parts())


@pytest.mark.parametrize("name", EMBEDDED)
def test_embedded_part_loads(name):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        p = load_problem(name)
    assert p.name == name
    assert isinstance(p.spec.get("notes"), str) and p.spec["notes"].strip()
    assert 0 < p.theta_d < p.theta_l
    assert p.theta_d < p.theta_C  # the COM stays right of P: alignable
    assert strictly_inside(p.vertices, p.com)
    assert 0 < p.com[0] < p.vertices[1, 0]
    assert np.all(p.lengths > 2 * p.clearance)
    # theta_C and theta_l from their definitions
    assert p.theta_C == pytest.approx(math.pi / 2 - math.atan2(p.com[1], p.com[0]))
    assert p.theta_l == pytest.approx(math.pi - math.atan2(p.vertices[-1, 1], p.vertices[-1, 0]))
    json.dumps(p.to_dict())


def test_default_is_fig11_with_paper_numbers():
    p = load_problem()
    np.testing.assert_allclose(p.vertices, FIG11_V, atol=1e-12)
    np.testing.assert_allclose(p.com, FIG11_COM, atol=1e-12)
    assert p.theta_d_deg == pytest.approx(25.0)


def test_lever_matches_paper_parameters():
    p = load_problem("lever")
    assert p.vertices[1] == pytest.approx([14.0, 0.0])
    assert math.degrees(p.psi[1]) == pytest.approx(56.0, abs=0.01)
    assert math.degrees(p.omega) == pytest.approx(53.0, abs=0.01)
    assert math.degrees(p.eta) == pytest.approx(46.0, abs=0.01)
    assert p.rho == pytest.approx(7.0, abs=0.01)
    assert p.theta_d_deg == pytest.approx(37.0)
    assert math.degrees(p.theta_C) == pytest.approx(44.0, abs=0.01)
    assert p.friction.alpha_s_max == pytest.approx(math.radians(10.0))
    assert p.friction.alpha_t == pytest.approx((0.0, math.radians(5.0)))


def test_tall_thin_is_tall_and_thin():
    p = load_problem("tall_thin")
    w, h = np.ptp(p.vertices, axis=0)
    assert h / w >= 3


def test_many_vertices_has_twelve():
    p = load_problem("many_vertices")
    assert p.n == 12


def test_near_theta_c_is_close_below():
    p = load_problem("near_theta_c")
    assert 2.0 <= math.degrees(p.theta_C - p.theta_d) <= 3.0


@pytest.mark.parametrize("suffix", [".toml", ".json"])
def test_load_from_file(tmp_path, suffix):
    spec = fig11(notes="from a file")
    path = tmp_path / f"part{suffix}"
    if suffix == ".json":
        path.write_text(json.dumps(spec))
    else:
        lines = [f"{k} = {json.dumps(v)}" for k, v in spec.items()]
        path.write_text("\n".join(lines) + "\n")
    p = load_problem(path)
    np.testing.assert_allclose(p.vertices, FIG11_V, atol=1e-12)
    assert load_problem(str(path)).n == 5


def test_load_from_mapping_and_bad_file(tmp_path):
    assert load_problem(fig11()).n == 5
    bad = tmp_path / "bad.toml"
    bad.write_text("vertices = [[0, 0], [1, 0]\n")
    with pytest.raises(GripAlignError, match=r"^part file: ") as info:
        load_problem(bad)
    assert "\n" not in str(info.value)
