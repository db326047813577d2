"""Tests of gripalign_opt.design: contacts from heights and from points, the design file.

Expected contacts come from geometry written here (a rotation matrix, line-segment
intersections, dense sampling of the edges), never from the package's own geometry module;
the file format is checked against the keys that DESIGN.md ("What users touch") lists.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from gripalign_opt import GripAlignError, certify, load_design, load_problem
from gripalign_opt.design import ROLES, Design

# The paper's Fig. 11 part (Sec. VIII), already in the canonical frame: P = (0, 0), e1 on the table.
FIG11_V = np.array([[0.0, 0.0], [51.2, 0.0], [64.1, 57.2], [37.5, 96.2], [-32.2, 44.6]])
THETA_D_FIG11 = math.radians(25.0)

# The Fig. 12 tip points as printed in the paper (theta_d-rotated canonical frame, mm).
FIG12_PRINTED = {"A": (5.93, 95.61), "A_prime": (-6.17, 4.55), "B": (42.05, 31.83),
                 "B_prime": (-21.53, 78.02)}

HEIGHT_KEY = {"A": "d_A", "A_prime": "d_A_prime", "B": "d_B", "B_prime": "d_B_prime"}
RIGHT = ("A", "B")

EMBEDDED = ["fig11", "lever", "tall_thin", "many_vertices", "near_theta_c"]


# --------------------------------------------------------------------- independent geometry
def rotate(V, theta):
    c, s = math.cos(theta), math.sin(theta)
    R = np.array([[c, -s], [s, c]])
    return np.asarray(V, dtype=float) @ R.T


def brute_chord(V, h):
    """All crossings of the line z = h with the polygon's edges: (x, edge (1-based), w)."""
    n = len(V)
    hits = []
    for i in range(n):
        a, b = V[i], V[(i + 1) % n]
        if a[1] == b[1]:
            continue
        t = (h - a[1]) / (b[1] - a[1])
        if 0.0 <= t <= 1.0:
            x = a[0] + t * (b[0] - a[0])
            hits.append((x, i + 1, t * math.hypot(*(b - a))))
    return hits


def dense_boundary(V, per_edge=4000):
    n = len(V)
    t = np.linspace(0.0, 1.0, per_edge)[:, None]
    return np.vstack([V[i] + t * (V[(i + 1) % n] - V[i]) for i in range(n)])


def seg_distance(p, a, b):
    d = b - a
    t = np.clip(np.dot(p - a, d) / np.dot(d, d), 0.0, 1.0)
    return float(np.hypot(*(a + t * d - p)))


def fig11_spec():
    return {"name": "fig11", "vertices": FIG11_V.tolist(), "com": [21.9, 42.3],
            "resting_edge": 1, "theta_d_deg": 25.0}


@pytest.fixture(scope="module")
def fig12_certified(fig12):
    return fig12.with_certificate(certify(fig12.problem, fig12))


# --------------------------------------------------------------------- from_heights
def _check_from_heights(problem, V_canonical, heights):
    V = rotate(V_canonical, problem.theta_d)
    d = Design.from_heights(problem, **{HEIGHT_KEY[r]: heights[r] for r in ROLES})
    for role in ROLES:
        hits = brute_chord(V, heights[role])
        assert hits, role
        pick = max if role in RIGHT else min
        x, edge, w = pick(hits, key=lambda hit: hit[0])
        c = d.tips[role]
        assert c.z == pytest.approx(heights[role], abs=1e-12)
        assert c.x == pytest.approx(x, abs=1e-9), role
        assert c.edge == edge, role
        assert c.w == pytest.approx(w, abs=1e-9), role
    return d


def test_from_heights_fig11_brute_force(fig11):
    # Literal Fig. 11 vertices, rotated here: independent of the package's frame code.
    assert np.allclose(fig11.vertices, FIG11_V, atol=1e-9)
    V = rotate(FIG11_V, THETA_D_FIG11)
    zlo, zhi = V[:, 1].min(), V[:, 1].max()
    rng = np.random.default_rng(1)
    for _ in range(40):
        hs = rng.uniform(zlo, zhi, size=4)
        if np.min(np.abs(hs[:, None] - V[None, :, 1])) < 1e-6:
            continue  # a tie between two edges at a vertex: either edge is right
        _check_from_heights(fig11, FIG11_V, dict(zip(ROLES, map(float, hs))))


@pytest.mark.parametrize("name", EMBEDDED)
def test_from_heights_embedded_parts_brute_force(name):
    p = load_problem(name)
    V = rotate(p.vertices, p.theta_d)
    zlo, zhi = V[:, 1].min(), V[:, 1].max()
    rng = np.random.default_rng(100 + EMBEDDED.index(name))
    done = 0
    while done < 10:
        hs = rng.uniform(zlo, zhi, size=4)
        if np.min(np.abs(hs[:, None] - V[None, :, 1])) < 1e-6:
            continue
        _check_from_heights(p, p.vertices, dict(zip(ROLES, map(float, hs))))
        done += 1


def test_from_heights_fig12_heights_hit_the_paper_edges(fig11, fig12):
    # The paper's Fig. 12: A on e3, A' on e5 (= e_n), B on e2, B' on e4.
    d = _check_from_heights(fig11, FIG11_V, {r: fig12.tips[r].z for r in ROLES})
    assert {r: d.tips[r].edge for r in ROLES} == {"A": 3, "A_prime": 5, "B": 2, "B_prime": 4}
    for r in ROLES:
        assert d.tips[r].x == pytest.approx(fig12.tips[r].x, abs=1e-9)


@pytest.mark.parametrize("role", ROLES)
@pytest.mark.parametrize("bad", [200.0, -5.0])
def test_from_heights_height_off_the_part(fig11, role, bad):
    hs = {"d_A": 90.0, "d_A_prime": 5.0, "d_B": 40.0, "d_B_prime": 70.0}
    hs[HEIGHT_KEY[role]] = bad
    with pytest.raises(GripAlignError) as ei:
        Design.from_heights(fig11, **hs)
    msg = str(ei.value)
    assert msg.startswith(HEIGHT_KEY[role] + ":")
    assert "\n" not in msg


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), "40", None])
def test_from_heights_non_finite_height(fig11, bad):
    with pytest.raises(GripAlignError, match=r"^d_B:"):
        Design.from_heights(fig11, 90.0, 5.0, bad, 70.0)


def test_grip_align_error_is_value_error():
    assert issubclass(GripAlignError, ValueError)


# --------------------------------------------------------------------- from_points
@pytest.mark.parametrize("name", ["fig11", "many_vertices", "near_theta_c"])
def test_from_points_snaps_to_nearest_boundary_point(name):
    p = load_problem(name)
    V = rotate(p.vertices, p.theta_d)
    n = len(V)
    dense = dense_boundary(V)
    rng = np.random.default_rng(7)
    for _ in range(15):
        pts = {}
        for role in ROLES:
            i = int(rng.integers(n))
            a, b = V[i], V[(i + 1) % n]
            u = (b - a) / np.linalg.norm(b - a)
            normal = np.array([u[1], -u[0]])  # outward for a counter-clockwise polygon
            q = a + rng.uniform(0.0, 1.0) * (b - a) + rng.uniform(-3.0, 3.0) * normal
            pts[role] = (float(q[0]), float(q[1]))
        d = Design.from_points(p, pts)
        for role in ROLES:
            c = d.tips[role]
            q = np.array([c.x, c.z])
            a, b = V[c.edge - 1], V[c.edge % n]
            L = float(np.linalg.norm(b - a))
            # on the boundary: on edge e_{edge}, w from its start vertex
            assert seg_distance(q, a, b) < 1e-9
            assert -1e-9 <= c.w <= L + 1e-9
            assert np.allclose(q, a + (c.w / L) * (b - a), atol=1e-9)
            # snapped distance is the distance moved, and nothing on the boundary is closer
            p0 = np.array(pts[role])
            dist = float(np.hypot(*(q - p0)))
            assert d.snapped[role] == pytest.approx(dist, abs=1e-9)
            exact = min(seg_distance(p0, V[i], V[(i + 1) % n]) for i in range(n))
            assert dist == pytest.approx(exact, abs=1e-9)
            assert np.min(np.hypot(*(dense - p0).T)) >= dist - 1e-9


def test_from_points_accepts_mappings_and_pairs(fig11):
    V = rotate(FIG11_V, THETA_D_FIG11)
    on = {r: V[k] + 0.5 * (V[(k + 1) % 5] - V[k]) for r, k in zip(ROLES, (2, 4, 1, 3))}
    d1 = Design.from_points(fig11, {r: (float(q[0]), float(q[1])) for r, q in on.items()})
    d2 = Design.from_points(fig11, {r: {"x": float(q[0]), "z": float(q[1])} for r, q in on.items()})
    for r in ROLES:
        assert (d1.tips[r].x, d1.tips[r].z) == pytest.approx(tuple(on[r]), abs=1e-9)
        assert (d2.tips[r].x, d2.tips[r].z) == pytest.approx(tuple(on[r]), abs=1e-9)
        assert d1.snapped[r] == pytest.approx(0.0, abs=1e-9)


def test_fig12_snap_distances(fig12):
    V = rotate(FIG11_V, THETA_D_FIG11)
    for role, (x, z) in FIG12_PRINTED.items():
        p0 = np.array([x, z])
        exact = min(seg_distance(p0, V[i], V[(i + 1) % 5]) for i in range(5))
        assert fig12.snapped[role] == pytest.approx(exact, abs=1e-9), role
        assert fig12.snapped[role] <= 2.1, role
    assert fig12.snapped["B"] > 0.5  # the paper's B is printed about 2 mm off e2
    assert all(fig12.snapped[r] > 0 for r in ROLES)
    assert {r: fig12.tips[r].edge for r in ROLES} == {"A": 3, "A_prime": 5, "B": 2, "B_prime": 4}


# --------------------------------------------------------------------- heights, offsets
def test_heights_and_offsets_follow_from_tips(fig11, fig12):
    d = Design.from_heights(fig11, 90.0, 5.0, 40.0, 70.0)
    for design in (d, fig12):
        t = design.tips
        assert design.heights == {"d_A": t["A"].z, "d_A_prime": t["A_prime"].z,
                                  "d_B": t["B"].z, "d_B_prime": t["B_prime"].z}
        o = design.offsets
        assert set(o) == {"x_AB", "x_A_prime_B_prime"}
        assert o["x_AB"] == pytest.approx(t["B"].x - t["A"].x, abs=1e-12)
        assert o["x_A_prime_B_prime"] == pytest.approx(t["B_prime"].x - t["A_prime"].x, abs=1e-12)
    assert d.heights == pytest.approx({"d_A": 90.0, "d_A_prime": 5.0, "d_B": 40.0,
                                       "d_B_prime": 70.0})


# --------------------------------------------------------------------- to_dict and files
DESIGN_KEYS = {"tips", "heights", "offsets", "method", "certificate", "problem"}


def _check_dict_shape(out):
    assert set(out["tips"]) == set(ROLES)
    for r in ROLES:
        assert set(out["tips"][r]) == {"x", "z", "edge", "w"}
        assert isinstance(out["tips"][r]["edge"], int)
    assert set(out["heights"]) == {"d_A", "d_A_prime", "d_B", "d_B_prime"}
    assert set(out["offsets"]) == {"x_AB", "x_A_prime_B_prime"}
    assert isinstance(out["method"], str)
    assert isinstance(out["problem"], dict)


def test_to_dict_keys_from_heights(fig11):
    d = Design.from_heights(fig11, 90.0, 5.0, 40.0, 70.0, method="test")
    out = d.to_dict()
    assert set(out) == DESIGN_KEYS
    _check_dict_shape(out)
    assert out["method"] == "test"
    assert out["certificate"] is None
    json.dumps(out, allow_nan=False)


def test_to_dict_keys_of_snapped_design_are_exactly_design_md(fig12):
    # DESIGN.md lists tips, heights, offsets, method, certificate, problem and nothing else.
    assert set(fig12.to_dict()) == DESIGN_KEYS


def test_to_dict_with_certificate_is_json(fig12_certified):
    out = fig12_certified.to_dict()
    _check_dict_shape(out)
    assert isinstance(out["certificate"], dict)
    text = json.dumps(out, allow_nan=False)
    back = json.loads(text)
    assert back["certificate"]["valid"] is True
    assert back["tips"]["B"]["edge"] == 2


def test_to_dict_of_invalid_certified_design_is_json(fig11, fig12):
    h = fig12.heights
    d = Design.from_heights(fig11, 30.0, h["d_A_prime"], h["d_B"], h["d_B_prime"])
    cert = certify(fig11, d, window=False)
    assert not cert.valid
    json.dumps(d.with_certificate(cert).to_dict(), allow_nan=False)


def test_save_load_round_trip(tmp_path, fig12_certified):
    f = tmp_path / "design.json"
    fig12_certified.save(f)
    saved = json.loads(f.read_text(encoding="utf-8"))
    assert saved["certificate"]["valid"] == fig12_certified.certificate.valid
    back = load_design(f)
    for r in ROLES:
        a, b = fig12_certified.tips[r], back.tips[r]
        assert (b.x, b.z, b.w) == pytest.approx((a.x, a.z, a.w), abs=1e-9)
        assert b.edge == a.edge
    assert back.method == fig12_certified.method
    assert back.problem.to_dict() == fig12_certified.problem.to_dict()
    cert = certify(back.problem, back, window=False)
    assert cert.valid == fig12_certified.certificate.valid
    assert cert.tightest.name == fig12_certified.certificate.tightest.name


def test_save_load_round_trip_without_certificate(tmp_path, fig11):
    d = Design.from_heights(fig11, 90.0, 5.0, 40.0, 70.0, method="hand")
    f = tmp_path / "d.json"
    d.save(f)
    back = load_design(f)
    for r in ROLES:
        assert (back.tips[r].x, back.tips[r].z) == pytest.approx((d.tips[r].x, d.tips[r].z),
                                                                 abs=1e-9)
        assert back.tips[r].edge == d.tips[r].edge
        assert back.snapped[r] < 1e-9
    assert back.method == "hand"


def _write(tmp_path, data, name="d.json"):
    f = tmp_path / name
    f.write_text(data if isinstance(data, str) else json.dumps(data), encoding="utf-8")
    return f


def _fig12_file_data(problem="fig11"):
    return {"tips": {r: {"x": x, "z": z} for r, (x, z) in FIG12_PRINTED.items()},
            "problem": problem}


def test_design_file_with_embedded_problem_name(tmp_path, fig12):
    d = load_design(_write(tmp_path, _fig12_file_data("fig11")))
    assert d.problem.name == "fig11"
    for r in ROLES:
        assert (d.tips[r].x, d.tips[r].z) == pytest.approx((fig12.tips[r].x, fig12.tips[r].z),
                                                           abs=1e-9)


def test_design_file_with_full_problem_and_minimal_tips(tmp_path, fig12):
    d = load_design(_write(tmp_path, _fig12_file_data(fig11_spec())))
    assert np.allclose(d.problem.vertices, FIG11_V, atol=1e-9)
    for r in ROLES:
        assert d.tips[r].edge == fig12.tips[r].edge


# --------------------------------------------------------------------- bad input
def _error(f):
    with pytest.raises(GripAlignError) as ei:
        load_design(f)
    msg = str(ei.value)
    assert "\n" not in msg, msg
    return msg


def test_load_missing_file(tmp_path):
    assert _error(tmp_path / "nope.json").startswith("design file:")


def test_load_invalid_json(tmp_path):
    msg = _error(_write(tmp_path, '{"tips": {"A": '))
    assert msg.startswith("design file:")
    assert "JSON" in msg


def test_load_not_an_object(tmp_path):
    assert _error(_write(tmp_path, "[1, 2, 3]")).startswith("design")


def test_load_missing_tips(tmp_path):
    data = _fig12_file_data()
    del data["tips"]
    assert _error(_write(tmp_path, data)).startswith("tips")


@pytest.mark.parametrize("role", ROLES)
def test_load_missing_role(tmp_path, role):
    data = _fig12_file_data()
    del data["tips"][role]
    assert _error(_write(tmp_path, data)).startswith(f"tips.{role}")


def test_load_missing_coordinate(tmp_path):
    data = _fig12_file_data()
    del data["tips"]["B"]["z"]
    assert _error(_write(tmp_path, data)).startswith("tips.B")


@pytest.mark.parametrize("bad", ["abc", None, [1, 2], {"v": 1}])
def test_load_non_numeric_coordinate(tmp_path, bad):
    data = _fig12_file_data()
    data["tips"]["A"]["x"] = bad
    assert _error(_write(tmp_path, data)).startswith("tips.A")


@pytest.mark.parametrize("bad", ["5.93", True])
def test_load_coordinate_of_wrong_json_type(tmp_path, bad):
    # A JSON string or boolean is not a number: part files reject them (problem.py), and
    # design files should too rather than coercing "5.93" -> 5.93 or true -> 1.0.
    data = _fig12_file_data()
    data["tips"]["A"]["x"] = bad
    assert _error(_write(tmp_path, data)).startswith("tips.A")


@pytest.mark.parametrize("bad", ["NaN", "Infinity"])
def test_load_non_finite_coordinate(tmp_path, bad):
    text = json.dumps(_fig12_file_data()).replace('"x": 42.05', f'"x": {bad}')
    assert bad in text
    assert _error(_write(tmp_path, text)).startswith("tips.B")


def test_load_missing_problem(tmp_path):
    data = _fig12_file_data()
    del data["problem"]
    assert _error(_write(tmp_path, data)).startswith("problem:")


@pytest.mark.parametrize("bad", [42, None, [1, 2]])
def test_load_problem_of_wrong_type(tmp_path, bad):
    assert _error(_write(tmp_path, _fig12_file_data(bad))).startswith("problem:")


def test_load_unknown_embedded_problem(tmp_path):
    msg = _error(_write(tmp_path, _fig12_file_data("no_such_part")))
    assert "no_such_part" in msg
