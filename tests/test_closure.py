"""Tests of gripalign_opt.closure: wrench matrix, signed minors and the form-closure LP.

The paper's minors test and Trinkle's LP are independent routes to the same verdict, so
most tests check one against the other on many random and degenerate contact sets; the
closed-form cases pin down what both should say.
"""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.linalg import null_space
from scipy.spatial import ConvexHull

from gripalign_opt import closure as closure_mod
from gripalign_opt.closure import (ClosureLP, ClosureResult, closure_margin,
                                   form_closure_minors, lift_forces, normals_span,
                                   signed_minors, wrench_matrix)
from gripalign_opt.errors import GripAlignError

N_RANDOM_FREE = 1500      # random points with random unit normals
N_RANDOM_POLYGON = 1500   # contacts on the edges of random convex polygons
N_PER_DEGENERATE_KIND = 80
MARGIN_ATOL = 1e-6


@pytest.fixture(scope="module")
def lp() -> ClosureLP:
    return ClosureLP()


def _unit(angles: np.ndarray) -> np.ndarray:
    return np.stack([np.cos(angles), np.sin(angles)], axis=-1)


def _square(offsets) -> tuple[np.ndarray, np.ndarray]:
    """One contact per side of the square [-1, 1]^2, shifted by s_k along its side.

    Order: right (1, s1), top (s2, 1), left (-1, s3), bottom (s4, -1), inward normals.
    """
    s1, s2, s3, s4 = offsets
    pts = np.array([[1.0, s1], [s2, 1.0], [-1.0, s3], [s4, -1.0]])
    nrm = np.array([[-1.0, 0.0], [0.0, -1.0], [1.0, 0.0], [0.0, 1.0]])
    return pts, nrm


def _minors_margin(W: np.ndarray) -> float:
    """Closed-form LP value min(lam / sum(lam)) for lam = signed minors (any overall sign)."""
    lam = signed_minors(W)
    return float((lam / lam.sum()).min())


def _check_agreement(lp: ClosureLP, W: np.ndarray) -> tuple[bool, ClosureResult]:
    by_minors = form_closure_minors(W)
    res = lp.solve(W)
    lam = signed_minors(W)
    assert res.form_closure == by_minors, (W, lam, res)
    if by_minors:
        # plain comparisons: this runs thousands of times and assert_allclose is slow
        lam_n = lam / lam.sum()
        assert res.success
        assert abs(res.margin - lam_n.min()) <= MARGIN_ATOL, (res.margin, lam_n)
        assert np.max(np.abs(res.lam - lam_n)) <= MARGIN_ATOL, (res.lam, lam_n)
    return by_minors, res


def _random_polygon_contacts(rng: np.random.Generator):
    cloud = rng.normal(size=(rng.integers(3, 12), 2)) * rng.uniform(5, 50, size=2)
    hull = ConvexHull(cloud)
    verts = cloud[hull.vertices]            # counter-clockwise in 2-D
    edges = rng.integers(0, len(verts), size=4)
    a, b = verts[edges], verts[(edges + 1) % len(verts)]
    t = rng.uniform(0, 1, size=(4, 1))
    pts = a + t * (b - a)
    e = b - a
    nrm = np.stack([-e[:, 1], e[:, 0]], axis=-1)  # left of a CCW edge = inward
    com = verts.mean(axis=0)
    L = float(np.max(np.linalg.norm(verts - com, axis=1)))
    return pts, nrm, com, L


# --------------------------------------------------------------------------- wrench matrix

def test_torque_sign_convention():
    # A force along +x applied one unit above the reference point turns the part clockwise.
    pts = np.array([[3.0, 5.0], [4.0, 4.0], [3.0, 3.0], [2.0, 4.0]])
    nrm = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    W = wrench_matrix(pts, nrm, com=[3.0, 4.0], char_length=1.0)
    assert W.shape == (3, 4)
    np.testing.assert_allclose(W[:, 0], [1.0, 0.0, -1.0])
    # and along +z applied one unit to the right turns it counter-clockwise
    W2 = wrench_matrix([[1, 0]] * 4, [[0, 1]] * 4, com=[0, 0], char_length=1.0)
    np.testing.assert_allclose(W2[:, 0], [0.0, 1.0, 1.0])


def test_wrench_matrix_normalises_normals_and_divides_torque():
    rng = np.random.default_rng(1)
    pts = rng.uniform(-10, 10, (4, 2))
    n = _unit(rng.uniform(0, 2 * np.pi, 4))
    com = np.array([0.5, -1.0])
    W1 = wrench_matrix(pts, n, com, 7.0)
    W2 = wrench_matrix(pts, n * rng.uniform(0.1, 10, (4, 1)), com, 7.0)
    np.testing.assert_allclose(W1, W2)
    np.testing.assert_allclose(np.hypot(W1[0], W1[1]), 1.0)
    r = pts - com
    np.testing.assert_allclose(W1[2] * 7.0, r[:, 0] * n[:, 1] - r[:, 1] * n[:, 0])


@pytest.mark.parametrize("kwargs, field", [
    (dict(points=np.zeros((3, 2))), "points"),
    (dict(normals=np.zeros((4, 2))), "normals[0]"),
    (dict(normals=[[1, 0], [0, 1], [1, 1], [np.nan, 0]]), "normals"),
    (dict(com=[0, 0, 0]), "com"),
    (dict(char_length=0.0), "char_length"),
    (dict(char_length=-1.0), "char_length"),
    (dict(char_length="long"), "char_length"),
])
def test_wrench_matrix_rejects_bad_input(kwargs, field):
    args = dict(points=np.zeros((4, 2)), normals=np.eye(2)[[0, 1, 0, 1]], com=[0, 0],
                char_length=1.0)
    args.update(kwargs)
    with pytest.raises(GripAlignError, match=field.replace("[", r"\[").replace("]", r"\]")):
        wrench_matrix(**args)


def test_solve_rejects_bad_shape(lp):
    with pytest.raises(GripAlignError, match="W"):
        lp.solve(np.zeros((4, 3)))
    with pytest.raises(GripAlignError, match="W"):
        form_closure_minors(np.full((3, 4), np.inf))


# --------------------------------------------------------------------------- signed minors

def test_signed_minors_span_null_space():
    rng = np.random.default_rng(2)
    Ws = rng.normal(size=(500, 3, 4)) * rng.uniform(0.01, 100, size=(500, 3, 1))
    lams = signed_minors(Ws)
    assert lams.shape == (500, 4)
    for W, lam in zip(Ws, lams):
        scale = np.prod(np.linalg.norm(W, axis=1))
        np.testing.assert_allclose(W @ lam, 0.0, atol=1e-12 * scale * np.linalg.norm(W))
        ns = null_space(W)
        assert ns.shape == (4, 1)  # generic W has rank 3
        # parallel to the one null vector: |cos| = 1
        assert abs(ns[:, 0] @ lam) / np.linalg.norm(lam) == pytest.approx(1.0, abs=1e-9)
        np.testing.assert_allclose(signed_minors(W), lam)  # batch == single


def test_signed_minors_vanish_for_rank_deficient_W():
    rng = np.random.default_rng(3)
    for _ in range(50):
        W = rng.normal(size=(3, 2)) @ rng.normal(size=(2, 4))  # rank 2
        lam = signed_minors(W)
        assert np.all(np.abs(lam) < 1e-12 * np.prod(np.linalg.norm(W, axis=1)))


def test_signed_minors_rejects_bad_shape():
    with pytest.raises(GripAlignError, match="W"):
        signed_minors(np.zeros((4, 3)))


# --------------------------------------------------------------------------- closed forms

def test_square_midpoints_are_not_form_closure(lp):
    pts, nrm = _square([0, 0, 0, 0])
    W = wrench_matrix(pts, nrm, [0, 0], math.sqrt(2))
    assert np.all(np.abs(signed_minors(W)) < 1e-15)  # all four normals meet at the centre
    assert not form_closure_minors(W)
    res = lp.solve(W)
    # rank 2: the LP happily finds lam = 1/4 each (d* = 0.25) although the square can
    # turn about its centre; only the rank test catches that
    assert res.success and res.margin == pytest.approx(0.25, abs=1e-7)
    assert not res.form_closure
    assert closure_margin(W, lp=lp) == 0.0


@pytest.mark.parametrize("s", [0.1, 0.3, 0.5, 0.9])
def test_balanced_pinwheel_margin_is_quarter(lp, s):
    # Opposite contacts shifted in opposite senses (right up, left down; top right,
    # bottom left): the two couples turn opposite ways, so equal forces balance.
    pts, nrm = _square([s, s, -s, -s])
    W = wrench_matrix(pts, nrm, [0, 0], math.sqrt(2))
    assert form_closure_minors(W)
    lam = signed_minors(W)
    np.testing.assert_allclose(lam / lam.sum(), 0.25)
    res = lp.solve(W)
    assert res.form_closure and res.status == "optimal"
    assert res.margin == pytest.approx(0.25, abs=1e-7)
    np.testing.assert_allclose(res.lam, 0.25, atol=1e-7)
    assert closure_margin(W, lp=lp) == pytest.approx(0.25, abs=1e-7)


def test_square_offsets_closed_form(lp):
    # For the square, with a = s1 - s3, b = s4 - s2: torque balance h a + v b = 0 with
    # lam = (h, v, h, v), so closure iff a b < 0 and d* = min(|a|, |b|) / (2 (|a| + |b|)).
    rng = np.random.default_rng(4)
    n_closed = 0
    for _ in range(200):
        s = rng.uniform(-1, 1, 4)
        a, b = s[0] - s[2], s[3] - s[1]
        W = wrench_matrix(*_square(s), [0.2, -0.1], 1.5)
        closed, res = _check_agreement(lp, W)
        assert closed == (a * b < 0)
        expected = min(abs(a), abs(b)) / (2 * (abs(a) + abs(b))) if a * b < 0 else 0.0
        assert closure_margin(W, lp=lp) == pytest.approx(expected, abs=MARGIN_ATOL)
        n_closed += closed
    assert 50 < n_closed < 150


def test_rotationally_symmetric_pinwheel_is_never_form_closure(lp):
    # A set invariant under a quarter turn has a null space invariant under the cyclic
    # shift of the columns: with rank 3 it is (1, 1, 1, 1) or (1, -1, 1, -1).  Equal
    # forces leave the net torque 4 tau != 0, so the balance alternates: no closure.  The
    # square with every contact shifted the same way round is the textbook example: it
    # can turn freely in one sense.
    rng = np.random.default_rng(5)
    R = np.array([[0.0, -1.0], [1.0, 0.0]])
    Rk = [np.linalg.matrix_power(R, k) for k in range(4)]
    for s in [0.1, 0.5, 0.9]:
        W = wrench_matrix(*_square([s, -s, -s, s]), [0, 0], 1.0)
        lam = signed_minors(W)
        np.testing.assert_allclose(lam / abs(lam[0]), [1, -1, 1, -1])
        assert not form_closure_minors(W)
        assert not lp.solve(W).form_closure
    for _ in range(100):
        p0, n0 = rng.uniform(-1, 1, 2), _unit(rng.uniform(0, 2 * np.pi))
        W = wrench_matrix([M @ p0 for M in Rk], [M @ n0 for M in Rk], [0, 0], 1.0)
        closed, _ = _check_agreement(lp, W)
        assert not closed


def test_normals_in_one_half_plane_are_not_form_closure(lp):
    rng = np.random.default_rng(6)
    for _ in range(200):
        u = rng.uniform(0, 2 * np.pi)
        nrm = _unit(u + rng.uniform(-np.pi / 2 + 1e-3, np.pi / 2 - 1e-3, 4))
        W = wrench_matrix(rng.uniform(-1, 1, (4, 2)), nrm, [0, 0], 1.0)
        closed, res = _check_agreement(lp, W)
        assert not closed
        assert closure_margin(W, lp=lp) == 0.0


def test_normals_span_is_necessary_for_form_closure(lp):
    # random contact sets: every one the minors and the LP find closed has normals that
    # span; every one whose normals fit in a half-plane is open, wherever the points lie
    rng = np.random.default_rng(8)
    closed = not_spanning = 0
    for _ in range(1500):
        nrm = _unit(rng.uniform(0, 2 * np.pi, 4))
        W = wrench_matrix(rng.uniform(-1, 1, (4, 2)) * 10, nrm, [0, 0], 10.0)
        fc, _ = _check_agreement(lp, W)
        # the half-plane test by brute force: some direction with v . n >= 0 for all n
        v = _unit(np.linspace(0, 2 * np.pi, 3601))
        in_half = bool(np.any(np.all(v @ nrm.T >= -1e-9, axis=1)))
        if fc:
            closed += 1
            assert normals_span(nrm)
        if not normals_span(nrm):
            not_spanning += 1
            assert in_half and not fc
    assert closed > 100 and not_spanning > 100     # both cases well represented
    assert normals_span([[1, 0], [0, 1], [-1, 0], [0, -1]])
    assert not normals_span([[1, 0], [0, 1], [-1, 0.05], [0.2, 1]])


def test_repeated_contact_gives_infeasible_lp_without_raising(lp):
    # Columns w0, w0, w2, w3 of rank 3: the only balance is lam = (1, -1, 0, 0), which
    # sums to zero, so sum(lam) = 1 cannot be met.
    pts, nrm = _square([0.4, 0.4, -0.4, -0.4])
    pts[1], nrm[1] = pts[0], nrm[0]
    W = wrench_matrix(pts, nrm, [0, 0], 1.0)
    assert not form_closure_minors(W)
    res = lp.solve(W)
    assert res.status == "infeasible"
    assert not res.success and not res.form_closure
    assert math.isnan(res.margin) and res.lam is None
    assert res.solve_time >= 0.0
    assert closure_margin(W, lp=lp) == 0.0


def test_unbalanceable_contact_set_reports_raw_negative_margin(lp):
    # Rank 3, one-dimensional null space with mixed signs: the LP value is the (negative)
    # smallest entry of the normalised balance, reported raw, not clipped.  Here
    # a = 1, b = 0.8, so h = -0.8 v: lam = (-0.8, 1, -0.8, 1) / 0.4 and d* = -2.
    W = wrench_matrix(*_square([0.5, -0.5, -0.5, 0.3]), [0, 0], 1.0)
    res = lp.solve(W)
    assert res.success and not res.form_closure
    assert res.margin == pytest.approx(-2.0, abs=MARGIN_ATOL)
    assert _minors_margin(W) == pytest.approx(-2.0, abs=1e-12)
    assert closure_margin(W, lp=lp) == 0.0


# --------------------------------------------------------------------------- minors vs LP

def test_minors_and_lp_agree_on_random_contact_sets(lp):
    rng = np.random.default_rng(7)
    n_closed = n_total = 0
    for _ in range(N_RANDOM_FREE):
        pts = rng.uniform(-1, 1, (4, 2)) * rng.uniform(1, 100)
        nrm = _unit(rng.uniform(0, 2 * np.pi, 4))
        com = rng.uniform(-1, 1, 2) * 10
        L = float(np.max(np.linalg.norm(pts - com, axis=1)))
        closed, _ = _check_agreement(lp, wrench_matrix(pts, nrm, com, L))
        n_closed += closed
        n_total += 1
    for _ in range(N_RANDOM_POLYGON):
        closed, _ = _check_agreement(lp, wrench_matrix(*_random_polygon_contacts(rng)))
        n_closed += closed
        n_total += 1
    assert n_total >= 3000
    assert 0.05 * n_total < n_closed < 0.95 * n_total  # both verdicts well represented


def _degenerate_sets(rng: np.random.Generator, kind: str):
    pts = rng.uniform(-1, 1, (4, 2)) * 20
    nrm = _unit(rng.uniform(0, 2 * np.pi, 4))
    sign = rng.choice([-1.0, 1.0], size=(4, 1))
    if kind == "four concurrent":
        c = rng.uniform(-1, 1, 2) * 30
        nrm = (c - pts) * sign
    elif kind == "four coincident points":
        pts[:] = pts[0]
    elif kind == "four parallel":
        nrm = nrm[[0]] * sign
    elif kind == "two collinear antipodal pairs":
        c = rng.uniform(-1, 1, 2) * 10
        for k in (0, 2):
            d = _unit(rng.uniform(0, 2 * np.pi))
            pts[k], pts[k + 1] = c - rng.uniform(1, 20) * d, c + rng.uniform(1, 20) * d
            nrm[k], nrm[k + 1] = d, -d
    elif kind == "repeated contact":
        i, j = rng.choice(4, size=2, replace=False)
        pts[j], nrm[j] = pts[i], nrm[i]
    elif kind == "three on one edge":
        d = _unit(rng.uniform(0, 2 * np.pi))
        pts[:3] = pts[0] + rng.uniform(-20, 20, (3, 1)) * d
        nrm[:3] = np.array([-d[1], d[0]]) * sign[:3]
    elif kind == "three concurrent":
        c = rng.uniform(-1, 1, 2) * 30
        nrm[:3] = (c - pts[:3]) * sign[:3]
    elif kind == "one collinear antipodal pair":
        pts[1] = pts[0] + rng.uniform(1, 20) * nrm[0]
        nrm[1] = -nrm[0]
    else:  # pragma: no cover
        raise ValueError(kind)
    perm = rng.permutation(4)  # the degenerate contacts should not always be first
    return pts[perm], nrm[perm]


DEGENERATE_KINDS = ["four concurrent", "four coincident points", "four parallel",
                    "two collinear antipodal pairs", "repeated contact", "three on one edge",
                    "three concurrent", "one collinear antipodal pair"]
RANK_DEFICIENT = {"four concurrent", "four coincident points", "four parallel",
                  "two collinear antipodal pairs"}


@pytest.mark.parametrize("kind", DEGENERATE_KINDS)
def test_minors_and_lp_agree_on_degenerate_contact_sets(lp, kind):
    rng = np.random.default_rng(100 + DEGENERATE_KINDS.index(kind))
    statuses: dict[str, int] = {}
    n_positive_lp = 0
    for _ in range(N_PER_DEGENERATE_KIND):
        pts, nrm = _degenerate_sets(rng, kind)
        com = rng.uniform(-1, 1, 2) * 10
        L = float(np.max(np.linalg.norm(pts - com, axis=1))) + 1.0
        W = wrench_matrix(pts, nrm, com, L)
        closed, res = _check_agreement(lp, W)
        assert not closed, (kind, pts, nrm)
        assert closure_margin(W, lp=lp) == 0.0
        statuses[res.status] = statuses.get(res.status, 0) + 1
        if kind in RANK_DEFICIENT:
            assert np.all(np.abs(signed_minors(W)) < 1e-9 * np.prod(np.linalg.norm(W, axis=1)))
            n_positive_lp += res.success and res.margin > 1e-6
        elif res.success:
            # rank 3 with a zero in the one balance: d* = 0 up to solver accuracy
            assert res.margin <= 1e-9
    assert set(statuses) <= {"optimal", "infeasible"}, statuses
    if kind in ("four concurrent", "four coincident points"):
        assert n_positive_lp > 0  # the LP alone would call some of these form closure


def test_total_number_of_cases_tested():
    assert N_RANDOM_FREE + N_RANDOM_POLYGON >= 3000
    assert N_PER_DEGENERATE_KIND * len(DEGENERATE_KINDS) >= 500


# --------------------------------------------------------------------------- invariance

# On a 0.01 mm / 0.01 degree grid: exact degeneracies (coincident points, parallel
# normals) stay likely, while hypothesis's favourite 1e-300 values, which no gripper has,
# are excluded.
coords = st.integers(-5000, 5000).map(lambda k: k / 100.0)
angles = st.integers(0, 35999).map(lambda k: k * math.pi / 18000.0)


@settings(max_examples=150, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(pts=st.lists(st.tuples(coords, coords), min_size=4, max_size=4),
       ang=st.lists(angles, min_size=4, max_size=4),
       com=st.tuples(coords, coords), shift=st.tuples(coords, coords),
       factor=st.floats(0.05, 20))
def test_verdict_and_margin_invariant_under_com_and_char_length(pts, ang, com, shift, factor):
    lp = _shared_lp()
    pts, nrm = np.array(pts), _unit(np.array(ang))
    com = np.array(com)
    L = float(np.max(np.linalg.norm(pts - com, axis=1))) + 1.0
    W0 = wrench_matrix(pts, nrm, com, L)
    W1 = wrench_matrix(pts, nrm, com + np.array(shift), L * factor)
    # Moving the reference point is a row operation and char_length a row scaling: the
    # minors change only by the factor, up to rounding of the larger of the two matrices.
    hadamard = max(_hadamard(W0), factor * _hadamard(W1))
    np.testing.assert_allclose(signed_minors(W1) * factor, signed_minors(W0),
                               rtol=1e-10, atol=1e-13 * hadamard)
    # Within a few digits of the verdict boundary both tests lose them to rounding (the
    # shift can make W ill-conditioned); hypothesis finds such sets, e.g. contacts 1e-8 mm
    # apart, so the exact verdict comparison is made only away from the boundary.
    assume(all(_clear_of_boundary(W) for W in (W0, W1)))
    v0, v1 = form_closure_minors(W0), form_closure_minors(W1)
    assert v0 == v1
    r0, r1 = lp.solve(W0), lp.solve(W1)
    assert r0.form_closure == r1.form_closure == v0
    if v0:
        assert r1.margin == pytest.approx(r0.margin, abs=MARGIN_ATOL)
    assert closure_margin(W1, lp=lp) == pytest.approx(closure_margin(W0, lp=lp),
                                                      abs=MARGIN_ATOL)


def _hadamard(W: np.ndarray) -> float:
    return float(np.prod(np.linalg.norm(W, axis=1)))


def _clear_of_boundary(W: np.ndarray, gap: float = 1e-6) -> bool:
    """Rank measure and closed-form margin are each either exactly degenerate or > gap."""
    lam = signed_minors(W)
    h = _hadamard(W)
    rank_measure = np.max(np.abs(lam)) / h if h > 0 else 0.0
    if rank_measure < 1e-13:
        return True     # rank < 3 up to rounding: both verdicts are surely False
    if rank_measure < gap or abs(lam.sum()) < gap * np.abs(lam).sum():
        return False
    return bool(np.all(np.abs(lam) > gap * np.abs(lam).sum()))


_LP_FOR_HYPOTHESIS: list[ClosureLP] = []


def _shared_lp() -> ClosureLP:
    # hypothesis forbids function-scoped fixtures; build one LP for all examples
    if not _LP_FOR_HYPOTHESIS:
        _LP_FOR_HYPOTHESIS.append(ClosureLP())
    return _LP_FOR_HYPOTHESIS[0]


def test_verdict_invariant_under_overall_scaling_of_W(lp):
    rng = np.random.default_rng(8)
    for _ in range(100):
        W = wrench_matrix(*_random_polygon_contacts(rng))
        c = 10.0 ** rng.uniform(-4, 4)
        assert form_closure_minors(W) == form_closure_minors(c * W)


# --------------------------------------------------------------------------- LP plumbing

def test_lp_is_dpp_and_built_once(lp):
    assert lp.problem.is_dpp()
    assert lp.W.shape == (3, 4)
    W = wrench_matrix(*_square([0.5, 0.5, -0.5, -0.5]), [0, 0], 1.0)
    problem = lp.problem
    lp.solve(W)
    lp.solve(2 * W)
    assert lp.problem is problem


def test_closure_result_is_frozen(lp):
    res = lp.solve(wrench_matrix(*_square([0.5, 0.5, -0.5, -0.5]), [0, 0], 1.0))
    assert isinstance(res, ClosureResult)
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.margin = 1.0  # type: ignore[misc]
    assert isinstance(res.status, str) and isinstance(res.margin, float)
    assert isinstance(res.success, bool) and isinstance(res.form_closure, bool)


def test_solver_error_is_reported_not_raised(monkeypatch):
    import cvxpy as cp

    lp = ClosureLP()

    def fail(*args, **kwargs):
        raise cp.error.SolverError("simulated failure")

    monkeypatch.setattr(lp.problem, "solve", fail)
    res = lp.solve(wrench_matrix(*_square([0.5, 0.5, -0.5, -0.5]), [0, 0], 1.0))
    assert res.status == "solver_error"
    assert not res.success and not res.form_closure
    assert math.isnan(res.margin) and res.lam is None
    assert closure_margin(np.eye(3, 4), lp=lp) == 0.0


def test_closure_margin_reuses_default_lp():
    W = wrench_matrix(*_square([0.5, 0.5, -0.5, -0.5]), [0, 0], 1.0)
    assert closure_margin(W) == pytest.approx(0.25, abs=1e-7)
    first = closure_mod._default_lp
    assert isinstance(first, ClosureLP)
    assert closure_margin(wrench_matrix(*_square([0, 0, 0, 0]), [0, 0], 1.0)) == 0.0
    assert closure_mod._default_lp is first


def test_import_does_not_import_cvxpy():
    # Load the module under a bare package object, so that whatever the package
    # __init__ imports does not blur what closure.py itself imports.
    pkg_dir = Path(closure_mod.__file__).resolve().parent
    code = (
        "import sys, types\n"
        "pkg = types.ModuleType('gripalign_opt')\n"
        f"pkg.__path__ = [{str(pkg_dir)!r}]\n"
        "sys.modules['gripalign_opt'] = pkg\n"
        "import gripalign_opt.closure\n"
        "print('cvxpy' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=60)
    assert out.stdout.strip() == "False"


# --------------------------------------------------------------------------- held when lifted

def _lift_by_lp(W: np.ndarray, F: float) -> float | None:
    """max min_k lam_k over the lifted part's balance (scipy's HiGHS, not the package):
    W lam = (0, 1, 0), lam_A n_x,A + lam_B n_x,B = -F.  None if no balance exists."""
    from scipy.optimize import linprog

    A_eq = np.zeros((4, 5))
    A_eq[:3, :4] = W
    A_eq[3, [0, 2]] = W[0, [0, 2]]
    res = linprog(np.r_[np.zeros(4), -1.0], A_ub=np.hstack([-np.eye(4), np.ones((4, 1))]),
                  b_ub=np.zeros(4), A_eq=A_eq, b_eq=[0.0, 1.0, 0.0, -F],
                  bounds=[(None, None)] * 5, method="highs")
    return float(res.x[-1]) if res.status == 0 else None


def test_lift_forces_balance_the_lifted_part_and_match_an_lp(lp):
    # random contacts on random convex parts in form closure, A and B facing the right jaw
    rng = np.random.default_rng(11)
    n = 0
    while n < 300:
        pts, nrm, com, L = _random_polygon_contacts(rng)
        W = wrench_matrix(pts, nrm, com, L)
        if not (form_closure_minors(W) and W[0, 0] < 0 and W[0, 2] < 0):
            continue
        F = float(rng.uniform(0.5, 20.0))
        lam = lift_forces(W, F)
        # the balance itself: gravity (one weight, down) and the right jaw's push
        assert np.allclose(W @ lam, [0.0, 1.0, 0.0], atol=1e-9)
        assert abs(lam[0] * W[0, 0] + lam[2] * W[0, 2] + F) < 1e-9
        # unique, so the LP's best smallest force is min(lam)
        assert _lift_by_lp(W, F) == pytest.approx(lam.min(), abs=1e-7)
        n += 1
    # a stronger grip only adds internal force: the smallest force grows with F
    lam_int = signed_minors(W)
    lam_int = lam_int / lam_int.sum()
    d = lift_forces(W, 2 * F) - lift_forces(W, F)
    assert np.allclose(d / d.sum(), lam_int, atol=1e-9)


def test_lift_forces_nan_without_form_closure_and_reject_bad_input():
    pts = [[1, 0], [0, 1], [-1, 0], [0, -1]]           # square midpoints: rank 2
    nrm = [[-1, 0], [0, -1], [1, 0], [0, 1]]
    assert np.isnan(lift_forces(wrench_matrix(pts, nrm, [0, 0], 1.0), 10.0)).all()
    with pytest.raises(GripAlignError, match="force_weights"):
        lift_forces(np.zeros((3, 4)), 0.0)
    with pytest.raises(GripAlignError, match="W: "):
        lift_forces(np.zeros((3, 3)), 1.0)
