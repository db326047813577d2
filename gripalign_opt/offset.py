"""Offset response: the model's prediction of the paper's Experiment 1 (Fig. 16).

Shift the whole gripper by ``delta`` mm in height (jaws rigid, offsets kept) and predict the
outcome; the offset window is the largest interval of aligned ``delta`` around 0.  The rule
and its assumptions are in formulations/offset_response.md.

The window engine works on a lattice of offsets (``LATTICE_MM``) and shares work between
designs: the toppling phase depends only on the pair (d_A, d_A'), the first contact of B only
on (d_A, d_B, x_AB), that of B' only on (d_A', d_B', x_A'B').  Each is evaluated once per
lattice offset it is asked at and cached, so ranking a thousand sampled designs costs little
more than ranking their few dozen toppling pairs.
"""

from __future__ import annotations

import itertools
import math
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ._distinct import distinct_rows, sorted_unique, unique_rows
from ._threads import thread_map
from .accessibility import gap, gap_grid
from .closure import LIFT_TOL, form_closure_minors, lift_forces
from .design import Design, _jaw_offsets
from .geometry import (_chord_end, _right_chords, com_position, rotated_vertices,
                       vertex_functions)
from .problem import Problem
from .toppling import _toppling_slacks_on, pushing_slack, rolling_table
from .wedge import _det3, _jams

__all__ = ["OffsetOutcome", "OUTCOMES", "offset_response", "offset_window", "LATTICE_MM",
           "DEFAULT_RESOLUTION_DEG", "PATH_STEP_MM"]

#: Default theta step (deg) of every check; tests show refining it changes no verdict.
DEFAULT_RESOLUTION_DEG = 0.05
#: Offsets are evaluated on this lattice (mm): windows are exact to it.
LATTICE_MM = 0.005
_COARSE = 10  # scan outward every 10 lattice steps (0.05 mm), then bisect on the lattice
#: The model's steps are lengths (the lattice, the path points, ``PATH_STEP_MM``) and an
#: angle per path step (``_JUMP``), set on parts of 40-100 mm (``Problem.char_length``); the
#: quasi-static model itself is scale-free (forces in part weights).  A smaller part is
#: judged on its copy scaled up by the smallest integer that brings it to this size
#: (:func:`_model`), and the answers are scaled back (formulations/offset_response.md,
#: "Window", *Scale*).
MODEL_LENGTH_MM = 40.0
#: A bisection of at most this many (design, lattice point) verdicts asks for all of them in
#: one call (:meth:`_WindowEngine._bisect`): on a few designs a call's fixed cost dominates.
_SPECULATE_KEYS = 72
_X_CACHE_FLOATS = 2_000_000   # per side: 16 MB of cached chord ends
_CONTACT_BLOCK = 2_000_000     # floats per block of first-contact evaluations

ALIGNED = "aligned"
OUTCOMES = (ALIGNED, "tip below table", "tips over while pushing", "jammed early",
            "over-rotated", "stalls: rolling condition (15) fails",
            "ejected: A passes over the part (16)", "A' leaves e_n",
            "falls away from A (theta_T/theta_E)", "no form closure",
            "stalls: wedged jam (15w)", "A leaves after first contact",
            "A' leaves after first contact", "slips when lifted",
            "squeezed up off the table", "held short of the pocket when lifted",
            "too weak to lift it into the pocket")
_CODE = {name: i for i, name in enumerate(OUTCOMES)}
_TOPPLE_CODES = np.array([_CODE["ejected: A passes over the part (16)"],
                          _CODE["stalls: rolling condition (15) fails"],
                          _CODE["A' leaves e_n"], _CODE["falls away from A (theta_T/theta_E)"],
                          _CODE["stalls: wedged jam (15w)"]])


@dataclass(frozen=True)
class OffsetOutcome:
    """What the model predicts when the whole gripper is shifted by ``delta`` mm.

    Attributes
    ----------
    delta : float
        Gripper offset (mm).
    outcome : str
        One of :data:`OUTCOMES`.
    final_theta_deg : float or None
        Part angle (deg) at the end of closing: theta_d's pocket angle when the part rose
        into the pocket, the stall angle, or where the motion failed.
    first_contact : str or None
        ``"B"`` or ``"B_prime"``: the first fixturing tip to touch, if one did.
    theta_1_deg : float or None
        Angle (deg) of that first fixturing contact (P on the table).
    alignment : str or None
        For an aligned outcome: ``"strict"`` -- the part ends the closing in the four-tip
        pocket (delta = 0, or delta > 0 and the part rose into the raised pocket);
        ``"settled"`` -- the jaws stall within tol of theta_d short of the pocket and,
        lifted, the part drops into it (delta < 0: ``-delta`` mm in the jaws; no three tips
        hold it on the way at any tip friction).  ``None`` otherwise.
    lift_mm : float
        Height (mm) of P above the table at the end of closing.
    """

    delta: float
    outcome: str
    final_theta_deg: float | None
    first_contact: str | None = None
    theta_1_deg: float | None = None
    alignment: str | None = None
    lift_mm: float = 0.0

    @property
    def aligned(self) -> bool:
        return self.outcome == ALIGNED

    @property
    def strict(self) -> bool:
        """Aligned without relying on the part settling when lifted."""
        return self.alignment == "strict"

    def to_dict(self) -> dict:
        return {"delta": self.delta, "outcome": self.outcome,
                "final_theta_deg": self.final_theta_deg, "first_contact": self.first_contact,
                "theta_1_deg": self.theta_1_deg, "alignment": self.alignment,
                "lift_mm": self.lift_mm}


_MODELS: dict = {}
_MODELS_LOCK = threading.Lock()


def _model_scale(problem: Problem) -> int:
    """The integer factor by which the offset model scales ``problem`` (1: not scaled)."""
    return max(1, math.ceil(MODEL_LENGTH_MM / problem.char_length - 1e-9))


def _model(problem: Problem) -> tuple[Problem, int]:
    """The problem the offset model works on and its scale factor (``MODEL_LENGTH_MM``).

    Cached per problem object, so that the caches keyed by the problem (the rolling table)
    are shared by every engine of one caller's problem.
    """
    f = _model_scale(problem)
    if f == 1:
        return problem, 1
    with _MODELS_LOCK:
        hit = _MODELS.get(id(problem))
        if hit is not None and hit[0] is problem:
            return hit[1], f
        if len(_MODELS) > 32:
            _MODELS.clear()
        q = problem.scaled(f)
        _MODELS[id(problem)] = (problem, q)
        return q, f


def theta_grid(theta_max: float, resolution_deg: float) -> np.ndarray:
    """Equally spaced angles from 0 to ``theta_max`` (rad), at most ``resolution_deg`` apart."""
    n = max(int(math.ceil(math.degrees(theta_max) / resolution_deg)), 8) + 1
    return np.linspace(0.0, theta_max, n)


def _first(mask: np.ndarray) -> np.ndarray:
    """Index of the first True along the last axis, or the length when none."""
    any_ = mask.any(axis=-1)
    return np.where(any_, np.argmax(mask, axis=-1), mask.shape[-1])


def _response_theta(problem: Problem, resolution_deg: float) -> np.ndarray:
    th_max = min(problem.theta_d + problem.orientation_tolerance + math.radians(0.5),
                 problem.theta_l * (1 - 1e-6))
    return theta_grid(th_max, resolution_deg)


_TOPPLE_BLOCK = 60_000   # pairs x angles per block: temporaries that stay in cache


def _topple(problem: Problem, dA: np.ndarray, dAp: np.ndarray, theta: np.ndarray,
            friction: np.ndarray, table: bool | None = None, prune: bool | None = None
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Toppling phase of N (A, A') pairs: (pushing fails, first failure index, its code)."""
    N, T = dA.size, theta.size
    push_bad = np.asarray(pushing_slack(problem, dAp, friction)) <= 0
    kf = np.full(N, T)
    why = np.full(N, _CODE[ALIGNED])
    chunk = max(1, int(_TOPPLE_BLOCK // T))
    Vn = vertex_functions(problem, theta)[:, -1]
    t = com_position(problem, theta)[:, 0]
    for a in range(0, N, chunk):
        b = min(N, a + chunk)
        chords = _right_chords(problem, theta, dA[a:b])
        tr = _toppling_slacks_on(problem, theta, dA[a:b], dAp[a:b], friction, chords[0],
                                 table=table, prune=prune)
        sAp = Vn[None, :] - dAp[a:b, None]                         # A' stays on e_n
        # theta_T (COM above A') and the worst-case theta_E = theta_C (COM above P;
        # mu_s = 0 is in every friction box): past either the part falls away from A
        sF = t[None, :] - np.maximum(0.0, dAp[a:b, None] / np.tan(problem.omega + theta)[None, :])
        # (15w): a sticking equilibrium of A, A', P at the jaw force stalls the jaws
        jam = _jams(problem, theta, dA[a:b], dAp[a:b], friction, None, chords)
        # (16) first: a tip above the part also fails (15), for want of a contact edge
        fails = np.stack([_first(v <= 0) for v in (tr["s16"], tr["s15"], sAp, sF)]
                         + [_first(jam)])
        kf[a:b] = fails.min(axis=0)
        why[a:b] = _TOPPLE_CODES[fails.argmin(axis=0)]
    return push_bad, kf, why


def _contact(problem: Problem, d_drive: np.ndarray, d_fix: np.ndarray, offset: np.ndarray,
             side: str, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First contact of N fixturing tips: (grid index of the first gap <= 0, angle rad).

    The angle is interpolated linearly between grid points; ``inf`` when no contact.
    """
    return _first_contact(gap_grid(problem, theta, d_drive, d_fix, offset, side), theta)


def _first_contact(gap: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    N, T = gap.shape
    n1 = _first(gap <= 0)
    rows = np.arange(N)
    k1 = np.minimum(n1, T - 1)
    km = np.maximum(k1 - 1, 0)
    g0, g1 = gap[rows, km], gap[rows, k1]
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = np.where(np.isfinite(g0) & (g0 != g1), g0 / (g0 - g1), 1.0)
    ang = theta[km] + np.clip(frac, 0.0, 1.0) * (theta[k1] - theta[km])
    ang = np.where(n1 == 0, 0.0, np.where(n1 >= T, np.inf, ang))
    return n1, ang


def _classify(problem: Problem, theta: np.ndarray, below: np.ndarray, push_bad: np.ndarray,
              kf: np.ndarray, why: np.ndarray, nB: np.ndarray, thB: np.ndarray,
              nBp: np.ndarray, thBp: np.ndarray, closure_ok: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Outcome code, final angle (rad) and first contact (0 B, 1 B', -1 none)."""
    T = theta.size
    tol = problem.orientation_tolerance
    n1 = np.minimum(nB, nBp)
    th1 = np.minimum(thB, thBp)
    who = np.where(thB <= thBp, 0, 1)
    code = np.full(below.shape, _CODE[ALIGNED])
    final = th1.copy()
    code = np.where(~closure_ok, _CODE["no form closure"], code)
    code = np.where(th1 > problem.theta_d + tol, _CODE["over-rotated"], code)
    code = np.where(th1 < problem.theta_d - tol, _CODE["jammed early"], code)
    none = n1 >= T
    code = np.where(none, _CODE["over-rotated"], code)
    final = np.where(none, theta[-1], final)
    topple = (kf < n1) & (n1 > 0)
    code = np.where(topple, why, code)
    final = np.where(topple, theta[np.minimum(kf, T - 1)], final)
    code = np.where(n1 == 0, _CODE["jammed early"], code)
    code = np.where(push_bad, _CODE["tips over while pushing"], code)
    code = np.where(below, _CODE["tip below table"], code)
    final = np.where(push_bad | below, 0.0, final)
    who = np.where(none | topple | push_bad | below, -1, who)
    return code, final, who


# ---- continuation after the first fixturing contact (delta > 0) -----------------------
#: Path points of the continuation are lattice offsets on this stride (mm), doubled until
#: a path has at most ``_PATH_MAX`` steps; the window scan visits the same points.
PATH_STEP_MM = 0.05
_PATH_MAX = 16
#: theta_F(s) turning by more than this per PATH_STEP_MM of s between path points is a fold
#: (a rate: a path's points are a stride apart, and the stride grows with the offset)
_JUMP = math.radians(1.0)


_K1_MAX = _PATH_MAX + 3     # more than the path points of any offset (ids of path 2)


def _path_stride(delta: np.ndarray) -> np.ndarray:
    """Stride (in lattice steps) of the continuation's path points for offsets ``delta``."""
    m = np.ceil(np.log2(np.maximum(np.asarray(delta, float) / (PATH_STEP_MM * _PATH_MAX),
                                   1e-300)))
    return (_COARSE * 2 ** np.clip(m, 0, 30)).astype(np.int64)


def _path_check(problem: Problem, theta: np.ndarray, s: np.ndarray, ok: np.ndarray,
                delta: np.ndarray, h0: np.ndarray, right: np.ndarray, mu_t: np.ndarray,
                watch: tuple[bool, bool, bool] = (True, True, True), forces: list | None = None,
                points: Callable | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Quasi-static check of a three-tip path with P off the table (delta > 0).

    Path point k of row m: the part at angle ``theta[m, k]`` (rad) with P lifted by
    ``delta[m] - s[m, k]`` mm, touching three tips; tip c at height ``h0[c, m]`` (its
    nominal height) on the right (``right[c, m]``) or the left jaw.  In the frame of the
    part on the table this is every tip at ``h0 + s``; the angle is the one where the
    path's constraint holds (formulations/offset_response.md, item 5).  ``ok`` masks the
    padding; the last point of a row is the pocket (``s = 0``), where the check ends.

    Returns per row the index of the first point where the path fails at some ``mu_t``
    (``K`` if none) and why: the tip (0, 1, 2) whose normal force would have to be negative
    (it leaves), 3 if the part cannot go on (the jaws stall: a fold or break of the path,
    the jaws having to open, a vertex under the table, a lock), 4 if only the jaws'
    strength stops it (:func:`_path_points`' work check) or -1 if it reaches the pocket.  A
    tip leaving before the path is blocked, at any ``mu_t``, wins; then the earliest.
    Only the tips in ``watch`` are checked for leaving.  ``forces``, if a list, receives
    the normal forces (3, M, K), in part weights, for each ``mu_t`` (for tests; NaN on
    the padding).  ``points(m, k, compute)``, if given, returns the records of the path
    points ``(m, k)`` (:func:`_path_points`, packed by :func:`_pack_points`), where
    ``compute(sel)`` computes those of the points ``sel`` of them: a caller may cache
    them, since a point's record depends only on the point and the next one.
    """
    M, K = theta.shape
    last = ok.sum(axis=1) - 1
    m, k = np.nonzero(ok)
    kn = np.minimum(k + 1, last[m])            # the next point (the pocket: itself)
    mus = np.unique(mu_t)
    lam = [] if forces is not None else None

    def compute(sel: np.ndarray) -> np.ndarray:
        ms, ks, kns = m[sel], k[sel], kn[sel]
        return _pack_points(*_path_points(problem, theta[ms, ks], theta[ms, kns], s[ms, ks],
                                          s[ms, kns], h0[:, ms], right[:, ms], mus, lam))
    rec = compute(np.arange(m.size)) if points is None else points(m, k, compute)
    if forces is not None:
        for lm in lam:
            f = np.full((3, M, K), np.nan)
            f[:, m, k] = lm
            forces.append(f)
    # unpacked per point, then placed (the padding: False, 0): no (M, K, record) array
    b_, st_, z_, f_ = _unpack_points(rec, mus.size)
    broken, step = np.zeros((M, K), dtype=bool), np.zeros((M, K), dtype=np.int64)
    zmin, flags = np.zeros((M, K)), np.zeros((mus.size, 4, M, K), dtype=bool)
    broken[m, k], step[m, k], zmin[m, k] = b_, st_, z_
    flags[:, :, m, k] = f_
    return _path_verdict(ok, last, broken, step, zmin + (delta[:, None] - s) < -1e-9, flags,
                         watch)


def _tip_frames(problem: Problem, theta: np.ndarray, s: np.ndarray, h0: np.ndarray,
                right: np.ndarray) -> tuple[np.ndarray, ...]:
    """Where C tips (three on the paths) touch the part at N path points: the part at
    angle ``theta`` (rad, (N,); not finite: the path is broken there) in its on-table
    frame, tip c at height ``h0[c] + s`` (mm) on the right (``right[c]``) or the left jaw.

    Returns ``th`` (the angles, 0 where not finite), the rotated vertices ``V``, ``broken``
    (N,): the angle or a tip's chord missing, and per tip the inward unit normal ``n`` and
    the unit direction ``u`` of the edge it touches (C, N, 2), the contact point ``q``
    (C, N, 2; relative to P) and its x (C, N; NaN where missing).
    """
    N, C = theta.size, h0.shape[0]
    th = np.where(np.isfinite(theta), theta, 0.0)
    V = rotated_vertices(problem, th)
    n = V.shape[1]
    Vf = V.reshape(-1, 2)
    base = np.arange(N) * n                       # row of point i's first vertex in Vf
    broken = ~np.isfinite(theta)
    nrm, us, qs, xs = (np.empty((C, N, 2)), np.empty((C, N, 2)), np.empty((C, N, 2)),
                       np.empty((C, N)))
    for ci in range(C):
        h = h0[ci] + s
        rt = right[ci]
        if rt.all() or not rt.any():   # only the end the tip touches
            x, e = _chord_end(V, h, "right" if rt.all() else "left")
        else:
            x, e = np.empty(N), np.empty(N, dtype=np.int64)
            for side, rows in (("right", rt), ("left", ~rt)):
                x[rows], e[rows] = _chord_end(V[rows], h[rows], side)
        broken = broken | np.isnan(x) | (e < 0)
        ee = np.maximum(e, 0)
        a, b = Vf[base + ee], Vf[base + (ee + 1) % n]     # the edge's ends (N, 2)
        ab = b - a   # the edge direction; its length written out (linalg.norm's sum, 5x faster)
        u = ab / np.sqrt(ab[:, 0] * ab[:, 0] + ab[:, 1] * ab[:, 1])[:, None]
        us[ci], nrm[ci, :, 0], nrm[ci, :, 1] = u, -u[:, 1], u[:, 0]
        qs[ci, :, 0], qs[ci, :, 1] = np.nan_to_num(x), h
        xs[ci] = x
    return th, V, broken, nrm, us, qs, xs


def _path_points(problem: Problem, th_a: np.ndarray, th_b: np.ndarray, s_a: np.ndarray,
                 s_b: np.ndarray, h0: np.ndarray, right: np.ndarray, mus: np.ndarray,
                 forces: list | None = None) -> tuple[np.ndarray, ...]:
    """What :func:`_path_check` needs of E path points a (flat), each with the next point
    b of its path (the pocket: b = a): angles ``th_a``, ``th_b`` (rad; not finite: the
    path is broken there), shifts ``s_a``, ``s_b`` (mm), the tips' nominal heights ``h0``
    (3, E) and sides ``right`` (3, E), the distinct ``mus``.

    Returns ``broken`` (E,): a's angle or a tip's chord missing; ``step`` (E,): the step
    a -> b is a fold (theta turns by more than ``_JUMP`` per ``PATH_STEP_MM`` of s, or by
    ``_JUMP`` on a shorter step) or opens the jaws; ``zmin`` (E,):
    the lowest vertex at a (mm, P on the table); ``flags`` (n_mu, 4, E): at each mu_t,
    whether every normal force is negative or the balance singular, and whether tip 0, 1,
    2's force is negative.  ``forces``, if a list, receives the forces (3, E) per mu_t.
    The friction at a points the way the tips slide over the part, towards b.
    """
    E = th_a.size
    theta = np.concatenate([th_a, th_b])
    s = np.concatenate([s_a, s_b])
    th, V, broken, nrm, u, q, xs = _tip_frames(problem, theta, s,
                                               np.concatenate([h0, h0], axis=1),
                                               np.concatenate([right, right], axis=1))
    c, si = np.cos(th), np.sin(th)
    cols_n, cols_t, q_all = [], [], []
    for ci in range(3):
        # the tip's place along its edge, in body coordinates (the rotation undone): the
        # friction on the part points the way the tip slides over it, towards b
        along = (c * q[ci, :, 0] + si * q[ci, :, 1]) * (c * u[ci, :, 0] + si * u[ci, :, 1]) + \
            (-si * q[ci, :, 0] + c * q[ci, :, 1]) * (-si * u[ci, :, 0] + c * u[ci, :, 1])
        d = along[E:] - along[:E]
        sigma = np.sign(np.where(np.abs(d) > 1e-12, d, 0.0))
        cols_n.append(nrm[ci, :E])
        cols_t.append(sigma[:, None] * u[ci, :E])
        q_all.append(q[ci, :E])
    com = com_position(problem, th)                         # at a, then at b
    t = com[:E, 0]
    rhs = np.stack([np.zeros_like(t), np.ones_like(t), t])  # minus the weight's wrench
    # kinematic failures, whatever the friction
    # per PATH_STEP_MM: a fixed angle per step made a smooth turn of 1.08 deg over a
    # 0.2 mm stride a fold (a random part's window lost 0.3 mm, on its copy at 3/4 size)
    jump = np.abs(th[E:] - th[:E]) > _JUMP * np.maximum(1.0, np.abs(s[:E] - s[E:])
                                                        / PATH_STEP_MM)
    w = np.where(broken, np.nan, _jaw_opening(xs, np.concatenate([right, right], axis=1)))
    opens = w[E:] > w[:E] + 1e-9
    # the jaws must do the lift's work: each pushes with S, so closing them by w_a - w_b
    # gives S (w_a - w_b) part-weight mm, and the COM rises by s_a - s_b (P's lift) plus
    # what the turn adds; short of that the squeeze cannot raise the part (tall_thin's
    # design (52.90, 5.34, 12.05, 44.79) on path 2 from +5.35 mm: the simulation stalls)
    rise = (s[:E] - s[E:]) + (com[E:, 1] - com[:E, 1])
    weak = problem.jaw_force_weights * (w[:E] - w[E:]) < rise - 1e-9
    zmin = V[:E, :, 1].min(axis=-1)
    flags = np.empty((mus.size, 4, E), dtype=bool)
    for i, mu in enumerate(mus):
        f = [cn + mu * ct for cn, ct in zip(cols_n, cols_t)]
        # wrench components first, as wedge._det3 takes them
        W = [np.stack([fi[:, 0], fi[:, 1], qi[:, 0] * fi[:, 1] - qi[:, 1] * fi[:, 0]])
             for fi, qi in zip(f, q_all)]
        D = _det3(*W)
        with np.errstate(invalid="ignore", divide="ignore"):
            lam = [_det3(*(W[:j] + [rhs] + W[j + 1:])) / np.where(D == 0, np.nan, D)
                   for j in range(3)]
        if forces is not None:
            forces.append(np.stack(lam))
        # every force negative: the path would need the squeeze to push the part down
        # (self-locking, past a zero of D in mu_t): the jaws stall there; so does a
        # singular (NaN) balance
        flags[i, 0] = ~((lam[0] >= 0) | (lam[1] >= 0) | (lam[2] >= 0))
        for j in range(3):
            flags[i, j + 1] = lam[j] < 0
    # 1: a kinematic stop; 2: the jaws too weak only
    return broken[:E], np.where(jump | opens, 1, np.where(weak, 2, 0)), zmin, flags


#: Lattice steps from a stall at delta < 0 to the next point of the rising path (mm:
#: PATH_STEP_MM), where :func:`_squeezed` looks (a point the window scan visits)
_SQUEEZE_STEPS = int(round(PATH_STEP_MM / LATTICE_MM))


def _squeezed(problem: Problem, th_a: np.ndarray, th_b: np.ndarray, delta: np.ndarray,
              h0: np.ndarray, right: np.ndarray, mu_t: np.ndarray) -> np.ndarray:
    """For ``delta`` < 0 (M,), at the first fixturing contact with P on the table: whether
    closing the jaws lifts the part off the table along path 1 (A, A' and the first
    fixturing tip F) at some ``mu_t``, instead of stalling there
    (formulations/offset_response.md, item 5, "δ < 0").

    ``th_a``, ``th_b`` (M,): F's first-contact angles (rad) at ``delta`` and one path step
    lower, ``delta - PATH_STEP_MM`` (P raised by that step); ``h0`` (3, M): the nominal
    heights of A, A', F; ``right`` (3, M): their sides.  The part rises when that step is
    no fold and does not open the jaws and, at some ``mu_t``, every normal force of the
    three-tip balance with P off the table is >= 0 (item 5b's balance).
    """
    out = np.zeros(th_a.size, dtype=bool)
    go = np.flatnonzero(np.isfinite(th_a) & np.isfinite(th_b))
    if go.size:
        # first the jaws alone (the numbers of _path_points' own test): most stalls are
        # the jaws having to open, and the forces cost the most
        E = go.size
        th = np.concatenate([th_a[go], th_b[go]])
        sab = np.concatenate([delta[go], delta[go] - PATH_STEP_MM])
        V = rotated_vertices(problem, th)
        xr = _chord_end(V, np.concatenate([h0[0, go], h0[0, go]]) + sab, "right")[0]
        xl = _chord_end(V, np.concatenate([h0[1, go], h0[1, go]]) + sab, "left")[0]
        w = xr - xl
        go = go[(w[E:] <= w[:E] + 1e-9) & (np.abs(th[E:] - th[:E]) <= _JUMP)]
    if go.size:
        broken, step, _, flags = _path_points(problem, th_a[go], th_b[go], delta[go],
                                              delta[go] - PATH_STEP_MM, h0[:, go],
                                              right[:, go], np.unique(mu_t))
        free = ~flags.any(axis=1)        # (n_mu, M): no tip leaves, no lock
        out[go] = ~broken & (step == 0) & free.any(axis=0)
    return out


def _tip_wrench(v: np.ndarray, q: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Columns (..., 4) of unit forces ``v`` (..., 2) at tips ``q`` (..., 2; relative to
    P): the part's wrench (f_x, f_z, q x f) and the right jaw's x force (0 for a tip on
    the left jaw, ``right`` False)."""
    return np.stack([v[..., 0], v[..., 1], q[..., 0] * v[..., 1] - q[..., 1] * v[..., 0],
                     np.where(right, v[..., 0], 0.0)], axis=-1)


def _det4(M: np.ndarray) -> np.ndarray:
    """Determinants of a batch of 4x4 matrices (..., 4, 4) by the 2x2 minors of their
    first two and last two rows (Laplace expansion): several times faster than
    ``np.linalg.det``'s batched LU here, and only compared with a threshold.

    Examples
    --------
    >>> M = np.array([[2.0, 0, 0, 1], [0, 3, 0, 0], [0, 0, 4, 0], [1, 0, 0, 5]])
    >>> float(_det4(M))   # 3 * 4 * (2 * 5 - 1)
    108.0
    """
    a, b = M[..., 0, :], M[..., 1, :]
    c, d = M[..., 2, :], M[..., 3, :]

    def m2(u, v, i, j):
        return u[..., i] * v[..., j] - u[..., j] * v[..., i]
    return (m2(a, b, 0, 1) * m2(c, d, 2, 3) - m2(a, b, 0, 2) * m2(c, d, 1, 3)
            + m2(a, b, 0, 3) * m2(c, d, 1, 2) + m2(a, b, 1, 2) * m2(c, d, 0, 3)
            - m2(a, b, 1, 3) * m2(c, d, 0, 2) + m2(a, b, 2, 3) * m2(c, d, 0, 1))


def _regular_solve(M: np.ndarray, rhs: np.ndarray, cut: float
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Batched ``solve(M, rhs)`` (``M`` (..., 4, 4), overwritten) where ``|det M|`` exceeds
    ``cut`` times the product of its column norms; elsewhere ``ok`` is False and the
    solution is that of the identity."""
    det = _det4(M)
    ok = np.abs(det) > cut * np.prod(np.linalg.norm(M, axis=-2), axis=-1)
    M[~ok] = np.eye(M.shape[-1])
    return np.linalg.solve(M, rhs), ok


def _jaw_opening(xs: np.ndarray, right: np.ndarray) -> np.ndarray:
    """The jaw opening (mm, up to a constant) from three tips' contact x ``xs`` (3, N) and
    sides ``right`` (3, N): a right tip's x minus a left tip's."""
    xr = np.where(right[0], xs[0], np.where(right[1], xs[1], xs[2]))
    xl = np.where(~right[0], xs[0], np.where(~right[1], xs[1], xs[2]))
    return xr - xl


def _leave_codes(problem: Problem, fB: np.ndarray, leaves: np.ndarray, thF2: np.ndarray,
                 code: np.ndarray, final: np.ndarray, holds: Callable[[np.ndarray], np.ndarray]
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Outcome codes and final angles (rad) after :func:`_stall_leaves` at stalls for
    delta < 0 (first fixturing tip B where ``fB``; ``leaves`` its verdict; ``thF2`` the other
    fixturing tip's first contact at delta): F's jaw-mate leaving is caught by F2 within
    tol (aligned, final angle ``thF2``) or turns the part over; the other driving tip
    leaving turns it over ("A/A' leaves after first contact").  A catch holds only where
    the caught stall does: ``holds(c)`` gives :func:`_caught_holds` of the rows ``c``
    caught (the part squeezed up off the table there is no catch; lifted, it may be held
    short of the pocket).  ``code``, ``final``: the verdicts where no tip leaves."""
    x_code = np.where(fB, _CODE["A leaves after first contact"],
                      _CODE["A' leaves after first contact"])
    d_code = np.where(fB, _CODE["A' leaves after first contact"],
                      _CODE["A leaves after first contact"])
    caught = (leaves == 1) & (thF2 <= problem.theta_d + problem.orientation_tolerance)
    verdict = np.zeros(caught.shape, dtype=int)
    if caught.any():
        c = np.flatnonzero(caught)
        verdict[c] = holds(c)
    code = np.where((leaves == 1) & ~caught, x_code, np.where(leaves == 2, d_code, code))
    code = np.where(verdict == 1, _CODE["squeezed up off the table"],
                    np.where(verdict == 3, _CODE["held short of the pocket when lifted"],
                             code))
    return code, np.where(caught & ((verdict == 0) | (verdict == 3)), thF2, final)


def _caught_tips(H: np.ndarray, fB: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The tips of a caught stall, D', F and F2 (A', B, B' for F = B where ``fB``; A, B',
    B for F = B'): their nominal heights (3, M) from those of A, A', B, B' ``H`` (M, 4),
    and their sides (right jaw: True)."""
    h0 = np.stack([np.where(fB, H[:, 1], H[:, 0]), np.where(fB, H[:, 2], H[:, 3]),
                   np.where(fB, H[:, 3], H[:, 2])])
    return h0, np.stack([~fB, fB, ~fB])


def _caught_holds(problem: Problem, thF2: np.ndarray, delta: np.ndarray, H: np.ndarray,
                  fB: np.ndarray, drop: Callable[[np.ndarray], tuple] | None = None
                  ) -> np.ndarray:
    """Where F's jaw-mate X left at a stall for ``delta`` < 0 (M,) and F2 caught the part
    at ``thF2`` (rad): the frictionless balance of that stall, the other driving tip D',
    F, F2 and P on the table, each jaw pushing ``jaw_force_weights`` (as
    :func:`_stall_leaves`), then the drop into the pocket when lifted.  Returns per row 1
    where P's force would be negative (the jaws squeeze the part up off the table:
    tall_thin's design (50.78, 8.04, 12.05, 36.63) from -3 mm, ejected in simulation
    without tip friction; a singular balance is no verdict), 3 where, lifted, it is held
    short of the pocket along path 2 (D' and F2 on one jaw, F on the other; ``drop(rows)``
    gives :func:`_settle_points`' ``held``, ``w`` (n, K) and the mask ``ok`` of those
    rows' drop points, :func:`_settle_s`), else 0.
    ``H`` (M, 4): the nominal heights of A, A', B, B'; F = B where ``fB``."""
    h0, right = _caught_tips(H, fB)
    lam, ok = _four_contact_forces(problem, thF2, delta, h0, right)
    # a tip's force < 0 is no verdict: on 18 designs of random parts where it was, the
    # simulation settled every time, at every tip friction (formulations/offset_response.md)
    out = np.where(ok & (lam[:, 3] < 0), 1, 0)
    go = np.flatnonzero(out == 0)
    if drop is not None and go.size:
        out[go] = np.where(_settles(*drop(go)), 3, 0)
    return out


def _four_contact_forces(problem: Problem, theta: np.ndarray, delta: np.ndarray,
                         h0: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The frictionless forces (M, 4; part weights) of three tips (nominal heights ``h0``
    (3, M) plus ``delta`` (M,), mm; sides ``right``) and P on the table, with the part at
    ``theta`` (rad, (M,)) and each jaw pushing ``jaw_force_weights``: the part's three
    equations and the right jaw's push, P's force vertical.  ``ok`` (M,): the balance is
    regular and every tip meets the part."""
    M = theta.size
    th, _, broken, nrm, u, q, _ = _tip_frames(problem, theta, delta, h0, right)
    W = np.zeros((M, 4, 4))
    W[:, :, :3] = np.moveaxis(_tip_wrench(nrm, q, right), 0, -1)
    W[:, 1, 3] = 1.0                           # the table's push at P, the origin
    rhs = np.stack([np.zeros(M), np.ones(M), com_position(problem, th)[:, 0],
                    np.full(M, -problem.jaw_force_weights)], axis=-1)
    lam, ok = _regular_solve(W, rhs[..., None], 1e-12)
    return lam[..., 0], ok & ~broken


def _stall_leaves(problem: Problem, th1: np.ndarray, delta: np.ndarray, h0: np.ndarray,
                  right: np.ndarray) -> np.ndarray:
    """At stalls for ``delta`` < 0 (M,): the part at ``th1`` (rad) on the table at P,
    touching A, A' and the first fixturing tip F (``h0``, ``right`` (3, M) as in
    :func:`_path_check`; F = B where ``right[2]``), each jaw pushing with
    ``jaw_force_weights``.  The frictionless balance of the four contacts (P's force
    vertical) gives their forces: four equations (the part's three and the right jaw's
    push), four unknowns.  Returns per row 1 where the force of F's jaw-mate X (A for B,
    A' for B') would be negative: X leaves and the part turns on, pushed by F and the
    other driving tip D' (item 5d); 2 where D''s would: D' leaves; else 0 (also where the
    balance is singular).  (P's own force negative is the squeeze, :func:`_squeezed`.)"""
    lam, ok = _four_contact_forces(problem, th1, delta, h0, right)
    x = np.where(right[2], 0, 1)                 # X: A for F = B, A' for F = B'
    r = np.arange(th1.size)
    return np.where(ok & (lam[r, x] < 0), 1, np.where(ok & (lam[r, 1 - x] < 0), 2, 0))


#: The 4-column bases of the six friction-cone edges of three tips (:func:`_held`)
_BASES = np.array(list(itertools.combinations(range(6), 4)))
_HOLD_EPS = 1e-9        # of a basic solution's entries, in part weights


def _held(nrm: np.ndarray, u: np.ndarray, q: np.ndarray, t: np.ndarray, right: np.ndarray,
          S: float, mu: np.ndarray) -> np.ndarray:
    """Whether three tips with friction ``mu`` (E,) can hold the lifted part at rest, each
    jaw pushing with ``S`` part weights: tip frames ``nrm``, ``u``, ``q`` (3, E, 2) as
    :func:`_tip_frames` gives them, COM x ``t`` (E,) relative to P, sides ``right`` (3, E).

    Forces f_c = lam_c n_c + tau_c u_c with |tau_c| <= mu lam_c (the friction cones)
    balance the weight and the right jaw's push: four equations in six unknowns
    (formulations/offset_response.md, item 5, "δ < 0", lifted).  Solved for lam and tau_F,
    the unknowns are affine in z = (tau_A, tau_A'), and the six cone sides are half-planes
    in z.  The cones are pointed, so a non-empty intersection has a vertex: feasible iff
    one of the 15 pairwise crossings of the sides satisfies all six.  Where the solve is
    singular, the same question by bases of the cone edges (:func:`_held_by_bases`).
    """
    E = t.size
    wn, wu = _tip_wrench(nrm, q, right), _tip_wrench(u, q, right)     # (3, E, 4)
    B = np.stack([wn[0], wn[1], wn[2], wu[2]], axis=-1)
    rhs = np.stack([np.stack([np.zeros(E), np.ones(E), t, np.full(E, -float(S))], axis=-1),
                    -wu[0], -wu[1]], axis=-1)
    X, ok = _regular_solve(B, rhs, 1e-9)        # (E, 4, 3): x = X[0] + X[1] z1 + X[2] z2
    one, zero = np.ones(E), np.zeros(E)
    tau = [np.stack([zero, one, zero], -1), np.stack([zero, zero, one], -1), X[:, 3]]
    sides = np.stack([mu[:, None] * X[:, c] + sg * tau[c] for c in range(3)
                      for sg in (1.0, -1.0)], axis=1)            # (E, 6, 3): >= 0
    i, j = np.triu_indices(6, 1)
    a, b = sides[:, i], sides[:, j]                              # (E, 15, 3)
    d2 = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        z1 = (a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]) / d2
        z2 = (a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]) / d2
        val = sides[:, None, :, 0] + sides[:, None, :, 1] * z1[..., None] + \
            sides[:, None, :, 2] * z2[..., None]                 # (E, 15, 6)
    tol = _HOLD_EPS * (1.0 + float(S)) * (1.0 + np.abs(z1) + np.abs(z2))
    out = ((val >= -tol[..., None]).all(axis=-1) & np.isfinite(z1) & np.isfinite(z2)
           & (np.abs(d2) > 1e-12)).any(axis=-1) & ok
    bad = np.flatnonzero(~ok)
    if bad.size:
        out[bad] = _held_by_bases(nrm[:, bad], u[:, bad], q[:, bad], t[bad], right[:, bad],
                                  S, mu[bad])
    return out


def _held_by_bases(nrm: np.ndarray, u: np.ndarray, q: np.ndarray, t: np.ndarray,
                   right: np.ndarray, S: float, mu: np.ndarray) -> np.ndarray:
    """:func:`_held` by the cone edges: f_c = a_c (n_c + mu u_c) + b_c (n_c - mu u_c),
    a, b >= 0; feasible iff some basis of four of the six edges gives a solution >= 0 (a
    basic feasible solution).  Fifteen 4x4 solves per point: the fallback."""
    E = t.size
    G = np.stack([_tip_wrench(nrm[c] + (sg * mu)[:, None] * u[c], q[c], right[c])
                  for c in range(3) for sg in (1.0, -1.0)], axis=-1)     # (E, 4, 6)
    B = np.moveaxis(G[:, :, _BASES], 2, 1)            # (E, 15, 4, 4)
    rhs = np.stack([np.zeros(E), np.ones(E), t, np.full(E, -float(S))], axis=-1)
    x, ok = _regular_solve(B, np.broadcast_to(rhs[:, None, :, None], B.shape[:2] + (4, 1)),
                           1e-12)
    return (ok & (x[..., 0] >= -_HOLD_EPS).all(axis=-1)).any(axis=-1)


def _settle_s(delta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The points of the drop into the pocket from stalls at offsets ``delta`` < 0 (mm),
    shape (M,): the multiples of ``PATH_STEP_MM`` from the one at or below ``delta`` up to
    0 (the pocket, last).  Returns ``s`` (M, K) mm, their lattice indices and a mask.

    Fixed points, not ``delta`` itself: an offset's points then include those of every
    offset above it, so an offset held short implies every one below it (the window scan
    and its bisection rely on that), and each point's verdict can be cached.  Starting at
    or below ``delta`` errs on the safe side by less than one step.
    """
    delta = np.asarray(delta, dtype=float)
    n = np.ceil(-delta / PATH_STEP_MM - 1e-9).astype(np.int64)   # steps below 0
    K = int(n.max()) + 1 if delta.size else 1
    k = np.arange(K)[None, :]
    ok = k <= n[:, None]
    js = np.where(ok, (k - n[:, None]) * _SQUEEZE_STEPS, 0)
    return np.where(ok, js * LATTICE_MM, 0.0), js, ok


def _settle_points(problem: Problem, theta: np.ndarray, s: np.ndarray, h0: np.ndarray,
                   right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """At N points of the drop (:func:`_settle_s`), F's first-contact angle ``theta`` (rad)
    at shift ``s`` (mm), tips ``h0``, ``right`` (3, N) as in :func:`_path_check`: whether
    three tips at mu_t_max hold the lifted part there (:func:`_held`) and the jaw opening
    (mm, up to a constant; NaN where the path is broken)."""
    th, _, broken, nrm, u, q, xs = _tip_frames(problem, theta, s, h0, right)
    held = np.zeros(theta.size, dtype=bool)
    go = np.flatnonzero(~broken)
    if go.size:
        held[go] = _held(nrm[:, go], u[:, go], q[:, go],
                         com_position(problem, th[go])[:, 0], right[:, go],
                         problem.jaw_force_weights,
                         np.full(go.size, problem.friction.mu_t_max))
    return held, np.where(broken, np.nan, _jaw_opening(xs, right))


def _settles(held: np.ndarray, w: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """From :func:`_settle_points`' verdicts on rows of drop points (M, K; the last of a
    row the pocket): True where the part, lifted from the stall, is held short of the
    four-tip pocket at some tip friction (three tips hold it at mu_t_max at a point before
    the pocket; a larger mu_t only widens their cones) or the drop is blocked (the path
    broken, or the jaws having to open): "held short of the pocket when lifted"
    (formulations/offset_response.md, item 5).  No fold test (_JUMP): theta_F(s) can turn
    1 deg in one step smoothly where F's contact runs near a vertex.  The first point is
    the stall itself or lies below it, off the path: where it is broken (the tip misses
    the part that far down: tall_thin's catch at -4.755 mm, with B off the part at -4.80)
    it blocks nothing."""
    last = ok.sum(axis=1) - 1
    before = ok & (np.arange(ok.shape[1])[None, :] < last[:, None])
    opens = ok[:, 1:] & (w[:, 1:] > w[:, :-1] + 1e-9)     # NaN: the test below
    broken = ok & np.isnan(w)
    broken[:, 0] = False
    return (before & held).any(axis=1) | opens.any(axis=1) | broken.any(axis=1)


_FLAG_BITS = 52   # flag bits per float of a packed record (exact integers in a float64)


def _pack_points(broken: np.ndarray, step: np.ndarray, zmin: np.ndarray, flags: np.ndarray
                 ) -> np.ndarray:
    """:func:`_path_points`'s record as float rows (E, 3 + words), for a :class:`_Cache`:
    ``broken``, ``step``, ``zmin``, then the flags as bits of exact integers."""
    E = zmin.size
    bits = flags.reshape(-1, E)
    n_w = max(1, -(-bits.shape[0] // _FLAG_BITS))
    out = np.empty((E, 3 + n_w))
    out[:, 0], out[:, 1], out[:, 2] = broken, step, zmin
    for w in range(n_w):
        b = bits[w * _FLAG_BITS:(w + 1) * _FLAG_BITS]
        weights = np.left_shift(1, np.arange(b.shape[0], dtype=np.int64))
        out[:, 3 + w] = weights @ b.astype(np.int64)
    return out


def _unpack_points(rec: np.ndarray, n_mu: int) -> tuple[np.ndarray, ...]:
    """Inverse of :func:`_pack_points` on records of any leading shape (..., 3 + words):
    ``broken``, ``step``, ``zmin`` (...) and ``flags`` (n_mu, 4, ...)."""
    lead = rec.shape[:-1]
    flags = np.empty((n_mu * 4,) + lead, dtype=bool)
    words = rec[..., 3:].astype(np.int64)
    for f in range(n_mu * 4):
        flags[f] = (words[..., f // _FLAG_BITS] >> (f % _FLAG_BITS)) & 1
    return (rec[..., 0] != 0, rec[..., 1].astype(np.int64), rec[..., 2],
            flags.reshape((n_mu, 4) + lead))


def _path_verdict(ok: np.ndarray, last: np.ndarray, broken: np.ndarray, step: np.ndarray,
                  low: np.ndarray, flags: np.ndarray, watch: tuple[bool, bool, bool]
                  ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_path_check`'s verdict from its points' records on (M, K): ``low`` (M, K),
    a vertex under the table; the others as :func:`_path_points` gives them."""
    M, K = ok.shape
    end = np.arange(K)[None, :] >= last[:, None]
    stop = _first(ok & (broken | ((step > 0) & ~end) | low))
    live = ok & ~end
    leave_at, leave_who = np.full(M, K), np.full(M, -1)
    stall_at = stop.copy()
    for fl in flags:
        lock = _first(live & fl[0])
        first = np.stack([_first(live & fl[j + 1]) if wj else np.full(M, K)
                          for j, wj in enumerate(watch)])
        kmu = first.min(axis=0)
        halt = np.minimum(stop, lock)
        # a tip leaving (before this friction value's own stall) at any friction value fails
        lv = (kmu < halt) & (kmu < leave_at)
        leave_who = np.where(lv, first.argmin(axis=0), leave_who)
        leave_at = np.where(lv, kmu, leave_at)
        stall_at = np.minimum(stall_at, halt)
    left = leave_at < K
    r, at = np.arange(M), np.minimum(stall_at, K - 1)
    # the stall where only the jaws' strength stops the rise (not a lock, fold or break)
    weak = (stall_at < K) & (stall_at == stop) & (step[r, at] == 2) & ~broken[r, at] & \
        ~low[r, at]
    return (np.where(left, leave_at, stall_at),
            np.where(left, leave_who, np.where(stall_at < K, np.where(weak, 4, 3), -1)))


_N_STRIDES = 31   # strides _COARSE * 2**m, m = 0 .. 30 (_path_stride)


def _stride_code(delta: np.ndarray) -> np.ndarray:
    """m of the path stride ``_COARSE * 2**m`` of offsets ``delta`` (mm), for keys."""
    st = _path_stride(delta) // _COARSE
    return np.rint(np.log2(st)).astype(np.int64)


def _path_s(delta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Path points of the continuation for offsets ``delta`` > 0 (mm), shape (M,).

    Returns ``s`` (M, K) mm, their lattice indices (point 0: ``delta`` rounded to the
    lattice) and a mask: point 0 is ``delta`` itself, then the multiples of the stride
    (:func:`_path_stride`) below it, down to 0.  On the lattice the points are those the
    window scan visits, so their first contacts are already cached.
    """
    delta = np.asarray(delta, dtype=float)
    st = _path_stride(delta)
    top = np.ceil(delta / (st * LATTICE_MM) - 1e-9).astype(np.int64) - 1
    K = int(top.max()) + 2 if delta.size else 1
    k = np.arange(K)[None, :]
    ok = k <= top[:, None] + 1
    js = np.where(ok & (k > 0), (top[:, None] - (k - 1)) * st[:, None], 0)
    js[:, 0] = np.rint(delta / LATTICE_MM).astype(np.int64)
    s = np.where(k == 0, delta[:, None], js * LATTICE_MM)
    return np.where(ok, s, 0.0), js, ok


def _path_lattice(js: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_path_s` of lattice offsets ``js``, computed once per distinct offset (the
    window engine asks for a few offsets at a time, each for many designs)."""
    u, inv = np.unique(js, return_inverse=True)
    s, pj, ok = _path_s(u * LATTICE_MM)
    if u.size == 1:   # the scan's usual case: read-only views of the one row
        return tuple(np.broadcast_to(v, (js.size, v.shape[1])) for v in (s, pj, ok))
    return s[inv], pj[inv], ok[inv]


def _t1(problem: Problem, thF: np.ndarray, s: np.ndarray, ok: np.ndarray, delta: np.ndarray,
        dA: np.ndarray, dAp: np.ndarray, dF: np.ndarray, fB: np.ndarray, mu_t: np.ndarray,
        points: Callable | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Path 1 of the continuation: A, A' and the first fixturing tip F (B if ``fB``);
    ``points`` as in :func:`_path_check`."""
    M = thF.shape[0]
    return _path_check(problem, thF, s, ok, delta, np.stack([dA, dAp, dF]),
                       np.stack([np.ones(M, bool), np.zeros(M, bool), fB]), mu_t,
                       points=points)


def _two_tip_frames(problem: Problem, theta: np.ndarray, s: np.ndarray, hF: np.ndarray,
                    hD: np.ndarray, fB: np.ndarray):
    """The fixturing tip F (right jaw if ``fB``) and the other jaw's driving tip D' touching
    the part at angle ``theta`` with the tips at heights ``h + s`` (N,): the frictionless
    balance's residual ``det(W_F, W_D', weight)`` (zero on the two-tip path), the two
    normal forces (2, N; part weights), the contact x of F and D' (2, N) and the lowest
    vertex (N,; mm, P on the table).  NaN where a chord is missing."""
    N = theta.size
    right = np.stack([fB, ~fB])
    th, V, bad, nrm, _, q, xs = _tip_frames(problem, theta, s, np.stack([hF, hD]), right)
    W = np.moveaxis(_tip_wrench(nrm, q, right)[..., :3], -1, 1)   # (2, 3, N): F, D'
    t = com_position(problem, th)[:, 0]
    res = _det3(W[0], W[1], np.stack([np.zeros(N), np.ones(N), t]))
    # the force rows alone: (n_F, n_D') lam = (0, 1)
    det = W[0][0] * W[1][1] - W[1][0] * W[0][1]
    with np.errstate(invalid="ignore", divide="ignore"):
        lam = np.stack([-W[1][0], W[0][0]]) / det
    bad = bad | (np.abs(det) < 1e-12)
    return (np.where(bad, np.nan, res), np.where(bad, np.nan, lam), xs,
            V[:, :, 1].min(axis=-1))


def _two_tip_catch(problem: Problem, s0: np.ndarray, th0: np.ndarray, turn: np.ndarray,
                   H0: np.ndarray, fB: np.ndarray, offsets: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Item 5d'' of formulations/offset_response.md: the part after F's jaw-mate X leaves,
    frictionless tips, held by F and D' alone, quasi-statically.

    From where X left (shift ``s0`` mm, angle ``th0`` rad; with P on the table and a turn
    first where ``turn``) the part follows the two-tip balance (the residual of
    :func:`_two_tip_frames` zero) as s falls in steps of ``PATH_STEP_MM`` (the jaws
    closing lift it), each angle a root of the residual near the last slope's prediction.
    It must start as a stable equilibrium (the COM lowest among the poses of the same jaw
    opening, +-0.05 deg), and at each point have both forces >= 0, the jaws closing and
    strong enough for the rise, X off the part, every vertex above the table (P lifted by
    ``s0 - s`` at least), the angle within the theta grid and no fold (``_JUMP`` per
    step).  Returns whether F2 catches it, and the shift (mm) where it does (NaN if
    not).  ``H0`` (M, 4), ``fB`` (M,), ``offsets`` (M, 2): ``x_AB``, ``x_A'B'``.
    Nothing here depends on the offset beyond ``s0``.
    """
    M = s0.size
    dA, dAp, dB, dBp = H0.T
    hF, hD = np.where(fB, dB, dBp), np.where(fB, dAp, dA)
    hX, hF2 = np.where(fB, dA, dAp), np.where(fB, dBp, dB)
    xAB, xApBp = offsets.T
    S = problem.jaw_force_weights
    th_end = _response_theta(problem, 0.05)[-1]

    def frames(i, th, s):
        return _two_tip_frames(problem, th, s, hF[i], hD[i], fB[i])

    def gaps(i, th, s, xs):
        """X's gap with F touching (< 0: X off the part) and F2's with D' touching (<= 0:
        F2 touches), from F's and D''s contact x ``xs`` (2, N)."""
        V = rotated_vertices(problem, th)
        f = fB[i]
        xr = _chord_end(V, np.where(f, hX[i], hF2[i]) + s, "right")[0]    # X or F2
        xl = _chord_end(V, np.where(f, hF2[i], hX[i]) + s, "left")[0]
        xF, xD = xs
        g_X = np.where(f, gap(xr, xF, xAB[i], "right"), gap(xl, xF, xApBp[i], "left"))
        g_2 = np.where(f, gap(xD, xl, xApBp[i], "left"), gap(xD, xr, xAB[i], "right"))
        return g_X, g_2

    def solve(i, th, s, reach):
        """The root of the residual in theta nearest ``th`` within +-``reach`` (rad; from the
        last step's slope: a root further off counts as a fold): the sign change on a
        0.05 deg stencil, then two steps of regula falsi (Illinois).  Returns the root,
        whether there is one (converged to 1e-6 rad), and :func:`_two_tip_frames` there."""
        st = math.radians(0.05)
        off = st * np.arange(-int(round(reach / st)), int(round(reach / st)) + 1)
        T = (th[:, None] + off[None, :])
        n, m = T.shape
        R = frames(np.repeat(i, m), T.ravel(), np.repeat(s, m))[0].reshape(n, m)
        flip = np.sign(R[:, 1:]) * np.sign(R[:, :-1]) <= 0
        # the bracket nearest the prediction (the stencil's middle)
        dist = np.where(flip, np.abs(np.arange(m - 1) + 0.5 - (m - 1) / 2), np.inf)
        j = np.argmin(dist, axis=1)
        rows = np.arange(n)
        has = np.isfinite(dist[rows, j])
        a, b = T[rows, j], T[rows, j + 1]
        ra, rb = R[rows, j], R[rows, j + 1]
        for it in range(3):
            with np.errstate(invalid="ignore", divide="ignore"):
                c = np.where(rb != ra, b - rb * (b - a) / (rb - ra), a)
            got = frames(i, c, s)
            if it == 2:
                break
            rc = got[0]
            left = np.sign(rc) * np.sign(ra) <= 0      # the root in [a, c]
            # Illinois: halve the value at the end that stays
            ra, rb = np.where(left, ra, rc), np.where(left, rc, 0.5 * rb)
            ra = np.where(left, 0.5 * ra, ra)
            a, b = np.where(left, a, c), np.where(left, c, b)
        with np.errstate(invalid="ignore", divide="ignore"):
            slope = np.abs((rb - ra) / (b - a))
        conv = has & np.isfinite(c) & (np.abs(got[0]) <= 1e-6 * slope)
        return c, conv, got

    def com_height(i, th, w0, s):
        """The COM's height over P on the table (mm) at angles ``th`` (2, N) with the jaw
        opening ``w0``: the tips' shift for that opening by two Newton steps from ``s``."""
        k = th.shape[0]
        ii, ww, ss = np.tile(i, k), np.tile(w0, k), np.tile(s, k)
        tt = th.ravel()
        h = 1e-4
        x0 = frames(np.tile(ii, 2), np.tile(tt, 2), np.concatenate([ss, ss + h]))[2]
        w = np.subtract(*x0)
        wa, ws = w[:ii.size], (w[ii.size:] - w[:ii.size]) / h
        with np.errstate(invalid="ignore", divide="ignore"):
            ss = ss - (wa - ww) / ws
            ss = ss - (np.subtract(*frames(ii, tt, ss)[2]) - ww) / ws
        return (com_position(problem, tt)[:, 1] - ss).reshape(k, -1)

    # X left at the first contact (``turn``), with P on the table: the part turns on P
    # (as in 5d) until P's force is 0, where the balance of F and D' alone holds; X off
    # the part and the jaws closing all the way
    th, ok = th0.astype(float).copy(), np.ones(M, dtype=bool)
    t = np.flatnonzero(turn)
    if t.size:
        step = math.radians(0.1)
        grid = step * np.arange(51)
        shape = (t.size, grid.size)
        TH = (th0[t, None] + grid[None, :]).ravel()
        it = np.repeat(t, grid.size)
        SS = s0[it]
        res_g, _, xs_g, _ = frames(it, TH, SS)
        res_g, w_g = res_g.reshape(shape), (xs_g[0] - xs_g[1]).reshape(shape)
        gX_g = gaps(it, TH, SS, xs_g)[0].reshape(shape)
        flip = (np.sign(res_g[:, 1:]) != np.sign(res_g[:, :1])) | ~np.isfinite(res_g[:, 1:])
        j = np.minimum(_first(flip) + 1, grid.size - 1)   # the first point past the root
        n = np.arange(t.size)
        before = np.arange(1, grid.size)[None, :] < j[:, None]
        ok[t] = (flip.any(axis=1) & np.isfinite(res_g[n, j])
                 & np.all(~before | (np.diff(w_g, axis=1) <= 1e-9), axis=1)
                 & np.all(~before | (gX_g[:, 1:] < 0), axis=1))
        r_lo, r_hi = res_g[n, j - 1], res_g[n, j]
        with np.errstate(invalid="ignore", divide="ignore"):
            th[t] = th0[t] + grid[j - 1] + step * r_lo / (r_lo - r_hi)
    idx = np.arange(M)
    th, conv, _ = solve(idx, th, s0.astype(float), math.radians(0.15))
    caught = np.zeros(M, dtype=bool)
    s_c = np.full(M, np.nan)
    i = np.flatnonzero(ok & conv)
    th, s, d_th = th[i], s0[i].astype(float), np.zeros(i.size)
    _, _, xs, _ = frames(i, th, s)
    w_prev, z_prev = xs[0] - xs[1], com_position(problem, th)[:, 1] - s
    # stable at the start: the COM higher 0.05 deg either way at the same jaw opening.  Along
    # the path the balance could only turn unstable where it folds in the jaw opening,
    # which the checks below rule out (the opening falls all the way)
    eps = math.radians(0.05)
    stable = np.all(com_height(i, np.stack([th - eps, th + eps]), w_prev, s) > z_prev, axis=0)
    i, th, s, d_th, w_prev, z_prev = (v[stable] for v in (i, th, s, d_th, w_prev, z_prev))
    g2_prev = gaps(i, th, s, frames(i, th, s)[2])[1]
    ds = PATH_STEP_MM
    first = np.ones(i.size, dtype=bool)
    while i.size:
        s_new = s - ds
        # from the last step's slope; the first step without one looks further
        th_new, conv = np.empty(i.size), np.empty(i.size, dtype=bool)
        lam, xs, zmin = np.empty((2, i.size)), np.empty((2, i.size)), np.empty(i.size)
        for sel, reach in ((first, _JUMP), (~first, math.radians(0.25))):
            if sel.any():
                th_new[sel], conv[sel], got = solve(i[sel], (th + d_th)[sel], s_new[sel],
                                                    reach)
                lam[:, sel], xs[:, sel], zmin[sel] = got[1], got[2], got[3]
        w = xs[0] - xs[1]
        gX, g2 = gaps(i, th_new, s_new, xs)
        z = com_position(problem, th_new)[:, 1] - s_new
        fine = (conv & (s_new >= -1e-12) & (np.abs(th_new - th) <= _JUMP)
                & (th_new <= th_end) & np.all(lam >= 0, axis=0) & (gX < 0)
                & (w <= w_prev + 1e-9) & (S * (w_prev - w) >= z - z_prev - 1e-9)
                & (zmin + (s0[i] - s_new) >= -1e-9))
        hit = fine & (g2 <= 0)
        with np.errstate(invalid="ignore", divide="ignore"):
            frac = np.clip(g2_prev / (g2_prev - g2), 0.0, 1.0)
        s_c[i[hit]] = (s - frac * ds)[hit]
        caught[i[hit]] = True
        go = fine & ~hit
        i, d_th, first = i[go], (th_new - th)[go], np.zeros(int(go.sum()), dtype=bool)
        th, s, w_prev, z_prev, g2_prev = th_new[go], s_new[go], w[go], z[go], g2[go]
    return caught, s_c


#: Two-tip paths already followed (:func:`_two_tip_catch`), per problem: the result
#: depends on the design and the start only, and the window scan meets one start at
#: many offsets
_CATCHES: dict[int, tuple[Problem, dict]] = {}
_CATCHES_LOCK = threading.Lock()


def _two_tip_catch_cached(problem: Problem, s0: np.ndarray, th0: np.ndarray,
                          turn: np.ndarray, H0: np.ndarray, fB: np.ndarray,
                          offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_two_tip_catch`, each distinct row computed once per problem."""
    keys = [(h.tobytes(), bool(f), float(a), float(b), bool(t))
            for h, f, a, b, t in zip(H0, fB, s0, th0, turn)]
    with _CATCHES_LOCK:
        got = _CATCHES.get(id(problem))
        if got is None or got[0] is not problem:
            if len(_CATCHES) > 16:
                _CATCHES.clear()
            got = _CATCHES[id(problem)] = (problem, {})
        memo = got[1]
        if len(memo) > 200_000:
            memo.clear()
        vals = [memo.get(k) for k in keys]
    miss = [i for i, v in enumerate(vals) if v is None]
    if miss:
        m = np.array(miss)
        c, sc = _two_tip_catch(problem, s0[m], th0[m], turn[m], H0[m], fB[m], offsets[m])
        for i, ci, si in zip(miss, c, sc):
            vals[i] = (bool(ci), float(si))
        with _CATCHES_LOCK:
            memo.update((keys[i], vals[i]) for i in miss)
    return (np.array([v[0] for v in vals], dtype=bool),
            np.array([v[1] for v in vals], dtype=float))


def _two_tip_rescue(problem: Problem, delta: np.ndarray, s: np.ndarray, ok: np.ndarray,
                    thF: np.ndarray, thF2: np.ndarray, fB: np.ndarray, H0: np.ndarray,
                    mu_t: np.ndarray) -> np.ndarray:
    """Rows (M,) where F's jaw-mate X left on path 1 and F2 missed the part at that shift:
    whether the part reaches the pocket all the same, strictly (item 5d'' of
    formulations/offset_response.md).  Each mu_t of ``mu_t`` but 0 is judged alone by
    :func:`_continue` and must end in the pocket (strict).  At mu_t = 0 the part
    goes on from where X's force crossed 0 along the frictionless two-tip path
    (:func:`_two_tip_catch`), and from F2's catch along path 2 (F, D', F2) into the
    pocket.  Arguments as in :func:`_continue` (F's and F2's angles)."""
    M, K = s.shape
    mus = np.unique(mu_t)
    out = np.zeros(M, dtype=bool)
    if not M or not np.any(mus == 0.0):
        return out
    dA, dAp, dB, dBp = H0.T
    dF, dF2, dD = np.where(fB, dB, dBp), np.where(fB, dBp, dB), np.where(fB, dAp, dA)
    h1 = np.stack([dA, dAp, dF])
    r1 = np.stack([np.ones(M, bool), np.zeros(M, bool), fB])
    # at mu_t = 0: where X leaves, and its force there (the mate: tip 0 = A, 1 = A')
    forces: list = []
    k0, why0 = _path_check(problem, thF, s, ok, delta, h1, r1, np.array([0.0]),
                           forces=forces)
    mate = np.where(fB, 0, 1)
    keep = why0 == mate
    r, k0, mate = np.flatnonzero(keep), k0[keep], mate[keep]
    if not r.size:
        return out
    n = np.arange(r.size)
    lamX = forces[0][:, keep][mate, n]                  # (rows, K): X's force at mu_t = 0
    # where X's force crosses 0, between the last point with X on and the first without
    ka, kb = np.maximum(k0 - 1, 0), k0
    a, b = lamX[n, ka], lamX[n, kb]
    with np.errstate(invalid="ignore", divide="ignore"):
        f = np.where(k0 > 0, a / (a - b), 0.0)
    f = np.clip(np.nan_to_num(f), 0.0, 1.0)
    s_star = s[r, ka] + f * (s[r, kb] - s[r, ka])
    th_star = thF[r, ka] + f * (thF[r, kb] - thF[r, ka])
    O, _ = _jaw_offsets(problem, H0[r])
    caught, s_c = _two_tip_catch_cached(problem, s_star, th_star, k0 == 0, H0[r], fB[r], O)
    r, s_c = r[caught], s_c[caught]
    # each other mu_t alone: into the pocket by the rules above (5b-5e)
    thB, thBp = np.where(fB[:, None], thF, thF2), np.where(fB[:, None], thF2, thF)
    for mu in mus[mus > 0]:
        if not r.size:
            break
        go = _continue(problem, delta[r], s[r], ok[r], thB[r], thBp[r], np.where(fB[r], 0, 1),
                       H0[r], np.array([mu]))[2] == 1
        r, s_c = r[go], s_c[go]
    if not r.size:
        return out
    # path 2 from the first path point at or below the catch
    kc = _first(ok[r] & (s[r] <= s_c[:, None] + 1e-12))
    k = np.arange(K)[None, :]
    n = np.arange(r.size)[:, None]
    idx = np.minimum(kc[:, None] + k, K - 1)
    ok2 = ok[r][n, idx] & (kc[:, None] + k < K)
    fBr = fB[r]
    _, why2 = _path_check(problem, thF2[r][n, idx], s[r][n, idx], ok2, delta[r],
                          np.stack([dF[r], dD[r], dF2[r]]), np.stack([fBr, ~fBr, ~fBr]),
                          np.array([0.0]), (False, True, False))
    out[r] = why2 < 0
    return out


def _continue(problem: Problem, delta: np.ndarray, s: np.ndarray, ok: np.ndarray,
              thB: np.ndarray, thBp: np.ndarray, who: np.ndarray, H0: np.ndarray,
              mu_t: np.ndarray, t1: tuple[np.ndarray, np.ndarray] | None = None,
              path2: Callable | None = None, *, inplace: bool = False
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """What happens after the first fixturing contact for ``delta > 0`` (M rows).

    ``s``, ``ok`` (M, K): the path points (:func:`_path_s`); ``thB``, ``thBp`` (M, K): the
    first-contact angles (rad) of B and B' at heights ``H0 + s`` (``H0`` (M, 4): nominal
    d_A, d_A', d_B, d_B'); ``who``: the first tip F (0 B, 1 B').  Returns (code, final
    angle rad, alignment 1 strict / 2 settled / 0 none, P lift mm); item 5 of
    formulations/offset_response.md.  ``t1``: path 1's check (:func:`_t1`), if known.
    ``path2(c, k1, check)``: path 2's check of rows ``c`` (path 1 ended at ``k1``), where
    ``check(sel, points=None)`` runs it on rows ``c[sel]`` (``points`` as in
    :func:`_path_check`); lets a caller cache it (it depends on F's height, F2's
    combination, ``k1`` and ``delta`` only, not on F's jaw-mate).  ``inplace``: ``thB`` and
    ``thBp`` may be overwritten (by F's and F2's angles; the memory of two (M, K) arrays).
    """
    M, K = s.shape
    rows = np.arange(M)
    last = ok.sum(axis=1) - 1
    k = np.arange(K)[None, :]
    fB = (who == 0)
    if inplace:
        thF, thF2 = thB, thBp
        sw = ~fB
        thF2_sw = thF[sw]
        thF[sw] = thF2[sw]
        thF2[sw] = thF2_sw
    else:
        thF = np.where(fB[:, None], thB, thBp)
        thF2 = np.where(fB[:, None], thBp, thB)
    dA, dAp, dB, dBp = H0.T
    dF, dF2 = np.where(fB, dB, dBp), np.where(fB, dBp, dB)
    k1, why1 = _t1(problem, thF, s, ok, delta, dA, dAp, dF, fB, mu_t) if t1 is None else t1
    # "no failure" is K of the batch that computed it (a cached t1 may come from another)
    k1 = np.where(k1 > last, K, k1)
    # F2 met before F at an intermediate shift: the part is stopped on the way
    k2 = _first(ok & (k < last[:, None]) & (thF2 < thF))
    mate = np.where(fB, 0, 1)                 # F's jaw-mate: A for B, A' for B'
    lv_mate = (why1 == mate) & (k1 < k2)
    ki = np.minimum(k1, last)
    # F's jaw-mate leaves: the part turns on, pushed by F and the other jaw's driving tip
    # D', until the other fixturing tip F2 catches it, at the shift where the mate left
    # (the rise meanwhile is inertia, left out: conservative) and at any angle of the grid.
    # Past tol the catch counts only if path 2 then ends in the pocket: the simulation
    # turns the part past tol and back (a sampled fig11 design at +1.325 mm: to 27.2-27.5
    # deg, tol ending at 27), but where path 2 stalls near tol after such a catch it can
    # stall further out than the model (near_theta_c at +1.0 mm, mu_t_max: both engines)
    top = problem.theta_d + problem.orientation_tolerance
    dD = np.where(fB, dAp, dA)
    catch = lv_mate & np.isfinite(thF2[rows, ki])
    over = thF2[rows, ki] > top
    code = np.full(M, _CODE[ALIGNED])
    final = thF[rows, last]
    at = np.full(M, K)                        # path index where the motion ends
    stall = (why1 >= 2) | (k2 <= k1)
    at = np.where(stall, np.minimum(k1, k2), at)
    # the stall is the jaws too weak to raise the part on (_path_points): lifted, gravity
    # pulls it back down the path, away from the raised pocket
    weak = stall & (why1 == 4) & (k1 < k2)
    final = np.where(stall, np.minimum(thF, thF2)[rows, np.minimum(at, last)], final)
    code = np.where(stall, _CODE["jammed early"], code)
    leave_code = np.where(fB, _CODE["A leaves after first contact"],
                          _CODE["A' leaves after first contact"])
    other_code = np.where(fB, _CODE["A' leaves after first contact"],
                          _CODE["A leaves after first contact"])
    lv_other = (why1 >= 0) & (why1 < 2) & (why1 != mate) & (k1 < k2)
    code = np.where(lv_other, other_code, code)
    code = np.where(lv_mate & ~catch, leave_code, code)
    at = np.where((lv_other | lv_mate) & ~catch, k1, at)
    final = np.where((lv_other | lv_mate) & ~catch, thF[rows, ki], final)
    c = np.flatnonzero(catch)
    if c.size:
        # path 2: F, the other driving tip D' and F2, from where the jaw-mate left
        idx = np.minimum(k1[c, None] + k, K - 1)
        ok2 = ok[c][np.arange(c.size)[:, None], idx] & (k1[c, None] + k < K)
        s2 = s[c][np.arange(c.size)[:, None], idx]
        th2 = thF2[c][np.arange(c.size)[:, None], idx]
        fBc = fB[c]
        # F or F2 leaving here turns the part back towards path 1, where the jaw-mate
        # leaves: the part is trapped between the two and carried up with them, so only
        # D' leaving (the part turned on by F and F2) is a failure
        def check(sel, points=None):
            return _path_check(problem, th2[sel], s2[sel], ok2[sel], delta[c][sel],
                               np.stack([dF[c][sel], dD[c][sel], dF2[c][sel]]),
                               np.stack([fBc[sel], ~fBc[sel], ~fBc[sel]]), mu_t,
                               (False, True, False), points=points)
        if path2 is None:
            kk2, why2 = check(np.arange(c.size))
        else:
            kk2, why2 = path2(c, k1[c], check)
        l2 = ok2.sum(axis=1) - 1
        r2 = np.arange(c.size)
        code[c] = np.where(why2 < 0, _CODE[ALIGNED],
                           np.where(why2 >= 3, _CODE["jammed early"], other_code[c]))
        # caught past tol, then stopped on path 2: not trusted (above)
        code[c] = np.where(over[c] & (why2 >= 3), leave_code[c], code[c])
        weak[c] = why2 == 4
        at[c] = np.where(why2 < 0, K, k1[c] + kk2)
        final[c] = th2[r2, np.minimum(kk2, l2)]
    # F2 missed the part at the shift where the jaw-mate left: the two-tip path (5d'')
    r = np.flatnonzero(lv_mate & ~catch)
    if r.size:
        r = r[_two_tip_rescue(problem, delta[r], s[r], ok[r], thF[r], thF2[r], fB[r], H0[r],
                              mu_t)]
        code[r], at[r], final[r], weak[r] = _CODE[ALIGNED], K, thF[r, last[r]], False
    tol = problem.orientation_tolerance
    stalled = code == _CODE["jammed early"]
    code = np.where(stalled & (final > problem.theta_d + tol), _CODE["over-rotated"], code)
    code = np.where(stalled & (np.abs(final - problem.theta_d) <= tol), _CODE[ALIGNED], code)
    reached = at >= K
    code = np.where(weak & (code == _CODE[ALIGNED]), _CODE["too weak to lift it into the pocket"],
                    code)
    align = np.where(code != _CODE[ALIGNED], 0, np.where(reached, 1, 2))
    lift = delta - np.where(reached, 0.0, s[rows, np.minimum(at, last)])
    return code, final, align, lift



#: Bytes one cache may use in its dense form (ids x lattice offsets); past that it keeps
#: sorted keys instead
_DENSE_BYTES = 160 * 2**20
#: A dense block past this size must have at least this fraction of its cells filled
_SPARSE_BYTES = 32 * 2**20
_MIN_FILL = 0.05
#: (design, offset) verdicts per block of the window engine: its (M, K) path arrays are
#: a few hundred bytes per row
_EVAL_ROWS = 250_000


class _Cache:
    """Results keyed by (unique id, lattice index), for vectorised look-up.

    With ``n_ids`` (ids are ``0 .. n_ids - 1``) the results sit in a dense block of ids x
    the lattice offsets asked so far (a column per offset, in the order first asked; a
    table maps an offset to its column), grown as needed, so a look-up is two indexings;
    when the block would exceed ``_DENSE_BYTES`` (or without ``n_ids``) the keys are kept
    sorted with a pointer into an append-only value store, so adding results never moves
    the stored values.  Both forms compute each distinct miss of a call once, in one
    batch, and return the same values (every computation here gives a key's values
    independently of the batch and of its order).
    """

    def __init__(self, n_fields: int, limit: int | None = None, n_ids: int | None = None):
        self.n_fields = n_fields
        self._lock = threading.Lock()
        self.keys = np.empty(0, dtype=np.int64)
        self.ptr = np.empty(0, dtype=np.int64)
        self.store = np.empty((1024, n_fields))
        self.n = 0
        # at most this many entries are kept (the cache is emptied when a call would
        # exceed it); None: unbounded
        self.limit = limit
        # dense form: values (n_ids * cap, n_fields) and filled (n_ids * cap,) for ``cap``
        # columns; column of offset j: _col[j - _j0] (-1: none yet); offset of column c:
        # _j_of[c]
        self._n_ids = n_ids if limit is None else None
        self._vals: np.ndarray | None = None
        self._filled: np.ndarray | None = None
        self._slot: np.ndarray | None = None   # -1 per cell: finds a call's distinct misses
        self._col = np.empty(0, dtype=np.int64)
        self._j0 = 0
        self._j_of = np.empty(0, dtype=np.int64)
        self._cap = 0

    @staticmethod
    def _key(ids: np.ndarray, js: np.ndarray) -> np.ndarray:
        """Sorted-form keys: by id, then lattice offset."""
        return ids.astype(np.int64) * (1 << 32) + (js.astype(np.int64) + (1 << 31))

    @staticmethod
    def _rows(res) -> np.ndarray:
        """A compute's result (an array or a tuple of columns) as float rows."""
        return (res if isinstance(res, np.ndarray) else np.column_stack(res)).astype(float)

    def _lookup(self, key: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pos = np.searchsorted(self.keys, key)
        if not self.keys.size:
            return pos, np.zeros(key.shape, dtype=bool)
        return pos, (pos < self.keys.size) & (self.keys[np.minimum(pos, self.keys.size - 1)] == key)

    def get(self, ids: np.ndarray, js: np.ndarray, compute, col: int | None = None
            ) -> np.ndarray:
        """The results of ``(ids, js)``, rows (n, n_fields) or field ``col`` only (n,);
        ``compute(ids, offsets_mm)`` gives the missing ones."""
        return self.get_at(ids, js, lambda sel: compute(ids[sel], js[sel] * LATTICE_MM), col)

    def get_at(self, ids: np.ndarray, js: np.ndarray, compute, col: int | None = None
               ) -> np.ndarray:
        """As :meth:`get`, with ``compute(sel)`` given positions into ``ids``.

        Threads may share a cache: the look-up and the insertion hold its lock, the
        computation of the misses does not (two threads may compute one miss twice; the
        values are the same).
        """
        with self._lock:
            out, miss, first, inv = self._read(ids, js, col)
        if miss is None:
            return out
        if first is None:   # the sorted form: the distinct misses by a sort
            _, first, inv = np.unique(self._key(ids[miss], js[miss]), return_index=True,
                                      return_inverse=True)
        sel = miss[first]
        vals = self._rows(compute(sel))
        with self._lock:
            self._write(ids[sel], js[sel], vals)
        inv = inv.reshape(-1)
        out[miss] = vals[inv] if col is None else vals[inv, col]
        return out

    def _read(self, ids: np.ndarray, js: np.ndarray, col: int | None):
        """The stored results of ``(ids, js)`` (rows, or field ``col``; misses hold
        garbage), the positions of the misses (None: none) and, in the dense form, the
        positions among them of one miss per distinct key and each miss's index into
        those (else None, None)."""
        if self._n_ids is not None and ids.size:
            cols = self._cover(js)
            if cols is not None:
                flat = ids.astype(np.int64) * self._cap + cols
                have = self._filled[flat]
                out = self._vals[flat] if col is None else self._vals[flat, col]
                if have.all():
                    return out, None, None, None
                miss = np.flatnonzero(~have)
                # distinct misses by their cells, without a sort: each cell's slot takes
                # one of its misses' positions, then is cleared for the next call
                fm = flat[miss]
                at = np.arange(miss.size, dtype=np.int32)
                self._slot[fm] = at
                rep = self._slot[fm]
                self._slot[fm] = -1
                first = np.flatnonzero(rep == at)
                where = np.empty(miss.size, dtype=np.int64)
                where[first] = np.arange(first.size)
                return out, miss, first, where[rep]
        pos, hit = self._lookup(self._key(ids, js))
        out = np.empty((ids.size,) if col is not None else (ids.size, self.n_fields))
        if hit.any():
            p = self.ptr[pos[hit]]
            out[hit] = self.store[p] if col is None else self.store[p, col]
        return out, None if hit.all() else np.flatnonzero(~hit), None, None

    def _write(self, ids: np.ndarray, js: np.ndarray, vals: np.ndarray) -> None:
        """Store the results ``vals`` of distinct keys ``(ids, js)``."""
        if self._n_ids is not None:
            cols = self._cover(js)
            if cols is not None:
                flat = ids.astype(np.int64) * self._cap + cols
                self.n += int(np.count_nonzero(~self._filled[flat]))
                self._vals[flat] = vals
                self._filled[flat] = True
                return
        key = self._key(ids, js)
        if key.size > 1 and not np.all(key[1:] > key[:-1]):
            # the dense form's misses come unsorted (the block may have turned sorted
            # since they were read, in another thread)
            order = np.argsort(key, kind="stable")
            key, vals = key[order], vals[order]
        pos, hit = self._lookup(key)
        if hit.any():   # another thread stored them meanwhile
            key, vals = key[~hit], vals[~hit]
        m = key.size
        if not m:
            return
        if self.limit is not None and self.n + m > self.limit:
            self.keys = np.empty(0, dtype=np.int64)
            self.ptr = np.empty(0, dtype=np.int64)
            self.n = 0
        if self.n + m > self.store.shape[0]:
            # double, but not past the bound (the store of a bounded cache is most of a
            # ranking's memory)
            size = max(self.n + m, 2 * self.store.shape[0])
            if self.limit is not None:
                size = max(self.n + m, min(size, self.limit))
            store = np.empty((size, self.n_fields))
            store[:self.n] = self.store[:self.n]
            self.store = store
        self.store[self.n:self.n + m] = vals
        # key is sorted and new: a merge, not a sort
        at = np.searchsorted(self.keys, key)
        self.keys = np.insert(self.keys, at, key)
        self.ptr = np.insert(self.ptr, at, self.n + np.arange(m))
        self.n += m

    def _cover(self, js: np.ndarray) -> np.ndarray | None:
        """The dense block's columns of offsets ``js``, adding columns for new offsets;
        None (and the sorted form from now on) if the block would not fit."""
        j_lo, j_hi = int(js.min()), int(js.max())
        if not self._col.size or j_lo < self._j0 or j_hi >= self._j0 + self._col.size:
            lo = j_lo if not self._col.size else min(j_lo, self._j0)
            hi = j_hi if not self._col.size else max(j_hi, self._j0 + self._col.size - 1)
            table = np.full(hi - lo + 1, -1, dtype=np.int64)
            if self._col.size:
                table[self._j0 - lo:self._j0 - lo + self._col.size] = self._col
            self._col, self._j0 = table, lo
        cols = self._col[js - self._j0]
        unseen = cols < 0
        if not unseen.any():
            return cols
        new = np.unique(js[unseen])
        n_cols = self._j_of.size + new.size
        if n_cols > self._cap:
            cell = self._n_ids * (8 * self.n_fields + 5)   # values, filled, slot
            cap = max(n_cols, 2 * self._cap, 16)
            if cell * cap > _DENSE_BYTES:
                cap = n_cols
            # too big, or big and mostly empty (each id asked at a few offsets only): the
            # sorted form holds the entries alone
            sparse = cell * cap > _SPARSE_BYTES and self.n < _MIN_FILL * self._n_ids * cap
            if cell * cap > _DENSE_BYTES or sparse:
                self._to_sorted()
                return None
            vals = np.empty((self._n_ids, cap, self.n_fields))
            filled = np.zeros((self._n_ids, cap), dtype=bool)
            self._slot = np.full(self._n_ids * cap, -1, dtype=np.int32)
            if self._vals is not None:
                vals[:, :self._cap] = self._vals.reshape(self._n_ids, self._cap, -1)
                filled[:, :self._cap] = self._filled.reshape(self._n_ids, self._cap)
            self._vals, self._filled = vals.reshape(-1, self.n_fields), filled.reshape(-1)
            self._cap = cap
        self._col[new - self._j0] = self._j_of.size + np.arange(new.size)
        self._j_of = np.concatenate([self._j_of, new])
        return self._col[js - self._j0]

    def _to_sorted(self) -> None:
        """Move the dense block's entries to the sorted form and stay there."""
        self._n_ids = None
        if self._vals is None:
            return
        cells = np.flatnonzero(self._filled)
        ids, cols = np.divmod(cells, self._cap)
        key = self._key(ids, self._j_of[cols])
        order = np.argsort(key, kind="stable")
        self.keys = key[order]
        m = cells.size
        self.store = np.empty((max(1024, m), self.n_fields))
        self.store[:m] = self._vals[cells[order]]
        self.ptr = np.arange(m, dtype=np.int64)
        self.n = m
        self._vals = self._filled = self._slot = None


class _WindowEngine:
    """Offset responses of N designs on the offset lattice, with shared, cached parts.

    Its public methods take and give offsets of the caller's problem (lattice indices of
    ``LATTICE_MM``, mm).  Inside, it works on the model's problem (:func:`_model`, scaled
    by ``scale``), whose lattice is ``LATTICE_MM / scale`` of the caller's: windows are
    found on that finer lattice and rounded inward to ``LATTICE_MM``.
    """

    def __init__(self, problem: Problem, H0: np.ndarray, O: np.ndarray, closure_ok: np.ndarray,
                 resolution_deg: float, friction: np.ndarray, continuation: bool = True):
        problem, self.scale = _model(problem)
        if self.scale > 1:
            H0, O = H0 * self.scale, O * self.scale
        self.problem, self.fr = problem, friction
        self.stop: threading.Event | None = None   # set: the next evaluation raises _Stopped
        self.mu_t = np.unique(friction[:, 1])
        self.continuation = bool(continuation)
        self.H0, self.O, self.closure_ok = H0, O, closure_ok
        self._h_min = H0.min(axis=1)
        self.theta = _response_theta(problem, resolution_deg)
        # chord ends at each tip height: A and B share the right side, A' and B' the left
        self.hr, r = sorted_unique(H0[:, [0, 2]])
        self.hl, l_ = sorted_unique(H0[:, [1, 3]])
        self.ir, self.il = r.reshape(-1, 2), l_.reshape(-1, 2)
        # distinct rows by integer codes (the height ids are in the heights' order, so the
        # ids are those of np.unique(axis=0), which sorts records and is 10x slower)
        ip, self.pair = distinct_rows(self.ir[:, 0], self.il[:, 0])
        self.up = H0[ip][:, :2]
        # fixturing combinations: (drive height id, fixturing height id, offset)
        self.cb, self.bid = unique_rows(self.ir[:, 0], self.ir[:, 1], O[:, 0])
        self.cbp, self.bpid = unique_rows(self.il[:, 0], self.il[:, 1], O[:, 1])
        self._pc = _Cache(3, n_ids=len(self.up))
        self._bc, self._bpc = _Cache(2, n_ids=len(self.cb)), _Cache(2, n_ids=len(self.cbp))
        # path 1 of the continuation depends on (A, A') and F's combination only
        self.t1r, t1r = unique_rows(self.pair, self.bid)
        self.t1l, t1l = unique_rows(self.pair, self.bpid)
        self.it1 = np.column_stack([t1r, t1l])
        self._t1c = (_Cache(2, n_ids=len(self.t1r)), _Cache(2, n_ids=len(self.t1l)))
        # and so does what follows a stall at delta < 0 (squeezed up, or not settling)
        self._sqc = (_Cache(1, n_ids=len(self.t1r)), _Cache(1, n_ids=len(self.t1l)))
        self._spc = (_Cache(2, n_ids=len(self.t1r)), _Cache(2, n_ids=len(self.t1l)))
        # a caught stall (F's jaw-mate left, F2 caught the part) depends on F2's
        # combination and F's height: (B''s combination, B) for F = B, (B's, B') for B'
        self.cc = (unique_rows(self.bpid, self.ir[:, 1]), unique_rows(self.bid, self.il[:, 1]))
        self._chc = (_Cache(1, n_ids=len(self.cc[0][0])), _Cache(1, n_ids=len(self.cc[1][0])))
        # and its drop along path 2: (held, jaw opening) per point, as _spc for path 1
        self._c2p = (_Cache(2, n_ids=len(self.cc[0][0])), _Cache(2, n_ids=len(self.cc[1][0])))
        # path 2 depends on (F's side, F's height, F2's combination, where path 1 ended)
        self._n_fh = max(self.hr.size, self.hl.size)
        n_ids = 2 * _K1_MAX * self._n_fh * max(len(self.cb), len(self.cbp))
        self._p2c = _Cache(2) if n_ids < (1 << 31) else None
        # the paths' points, shared by the paths that pass them (_path_check's points):
        # keyed by the path's tips, its stride and the point's lattice offset
        n_rec = 3 + max(1, -(-4 * self.mu_t.size // _FLAG_BITS))
        self._e1 = (_Cache(n_rec), _Cache(n_rec)) if \
            max(len(self.t1r), len(self.t1l)) * _N_STRIDES < (1 << 31) else None
        self._e2 = _Cache(n_rec) if self._p2c is not None and \
            2 * self._n_fh * max(len(self.cb), len(self.cbp)) * _N_STRIDES < (1 << 31) else None
        # chord ends are whole theta rows: bound them (a recomputed row is cheap), else
        # they hold most of a big ranking's memory
        lim = max(64, _X_CACHE_FLOATS // self.theta.size)
        self._xr, self._xl = _Cache(self.theta.size, lim), _Cache(self.theta.size, lim)
        self._V = rotated_vertices(problem, self.theta)[None]

    def _x(self, side: str, ids: np.ndarray, js: np.ndarray) -> np.ndarray:
        T = self.theta.size
        hs, cache = (self.hr, self._xr) if side == "right" else (self.hl, self._xl)

        def compute(i: np.ndarray, d: np.ndarray):
            h = np.broadcast_to((hs[i] + d)[:, None], (i.size, T))
            return _chord_end(self._V, h, side)[0]
        return cache.get(ids, js, compute)

    def _contacts(self, side: str, i: np.ndarray, d: np.ndarray):
        c = self.cb[i] if side == "right" else self.cbp[i]
        js = np.rint(d / LATTICE_MM).astype(int)
        n1 = np.empty(i.size, dtype=int)
        ang = np.empty(i.size)
        step = max(1, _CONTACT_BLOCK // self.theta.size)  # whole theta rows: bounded blocks
        for a in range(0, i.size, step):
            b = min(i.size, a + step)
            xd = self._x(side, c[a:b, 0].astype(int), js[a:b])
            xf = self._x(side, c[a:b, 1].astype(int), js[a:b])
            n1[a:b], ang[a:b] = _first_contact(gap(xd, xf, c[a:b, 2:3], side), self.theta)
        return n1, ang

    def evaluate(self, rows: np.ndarray, js: np.ndarray):
        """Outcome codes, final angles (rad) and first contacts of designs ``rows`` at
        lattice offsets ``js`` (same shape), in blocks of ``_EVAL_ROWS``: the caches are
        shared, the temporaries bounded."""
        parts = [res for _, res in self._blocks(rows, js)]
        return parts[0] if len(parts) == 1 else tuple(np.concatenate(x) for x in zip(*parts))

    def _blocks(self, rows: np.ndarray, js: np.ndarray):
        """``(start, _evaluate of the block)`` for blocks of ``_EVAL_ROWS`` verdicts (one
        block when there are none), checking for a stop before each."""
        for a in range(0, max(rows.size, 1), _EVAL_ROWS):
            self._check_stop()
            yield a, self._evaluate(rows[a:a + _EVAL_ROWS], js[a:a + _EVAL_ROWS])

    def _check_stop(self) -> None:
        if self.stop is not None and self.stop.is_set():
            raise _Stopped

    def _evaluate(self, rows: np.ndarray, js: np.ndarray):
        p, th, fr = self.problem, self.theta, self.fr
        pc = self._pc.get(self.pair[rows], js, lambda i, d: _topple(
            p, self.up[i, 0] + d, self.up[i, 1] + d, th, fr,
            table=self.up.shape[0] >= 4 or i.size >= 8))
        bc = self._bc.get(self.bid[rows], js, self._contact_fn("right"))
        bpc = self._bpc.get(self.bpid[rows], js, self._contact_fn("left"))
        # min(h) + delta = min(h + delta) exactly (rounding is monotone)
        below = self._h_min[rows] + js * LATTICE_MM <= 0
        code, final, who = _classify(p, th, below, pc[:, 0].astype(bool), pc[:, 1].astype(int),
                                     pc[:, 2].astype(int), bc[:, 0].astype(int), bc[:, 1],
                                     bpc[:, 0].astype(int), bpc[:, 1], self.closure_ok[rows])
        th1 = np.minimum(bc[:, 1], bpc[:, 1])
        if self.continuation:
            neg = np.flatnonzero((js < 0) & (code == _CODE[ALIGNED]) & (who >= 0) & (th1 > 0))
            if neg.size:
                after = np.empty(neg.size)
                for side in (0, 1):
                    m = who[neg] == side
                    if m.any():
                        rr = rows[neg[m]]
                        after[m] = self._sqc[side].get(self.it1[rr, side], js[neg[m]],
                                                       self._below_fn(side), 0)
                code[neg] = np.where(after == 1, _CODE["squeezed up off the table"],
                                     np.where(after == 2,
                                              _CODE["held short of the pocket when lifted"],
                                              code[neg]))
                fB = who[neg] == 0
                code[neg], final[neg] = _leave_codes(
                    p, fB, np.where(after >= 3, after - 2, 0),
                    np.where(fB, bpc[neg, 1], bc[neg, 1]), code[neg], final[neg],
                    lambda c, rr=rows[neg], jj=js[neg], fb=fB: self._caught(rr[c], jj[c], fb[c]))
        go = np.flatnonzero(_continues(js, who, th1, code) & self.continuation)
        if go.size:
            r = rows[go]
            s, pj, ok = _path_lattice(js[go])
            tB = self._path_angles(self._bc, "right", self.bid[r], js[go], pj)
            tBp = self._path_angles(self._bpc, "left", self.bpid[r], js[go], pj)
            w = who[go]
            t1 = np.empty((go.size, 2))
            for side in (0, 1):
                m = w == side
                if m.any():
                    t1[m] = self._t1c[side].get(self.it1[r[m], side], js[go][m],
                                                self._t1_fn(side))
            c2, f2, _, _ = _continue(p, js[go] * LATTICE_MM, s, ok, tB, tBp, w, self.H0[r],
                                     self.mu_t,
                                     (t1[:, 0].astype(int), t1[:, 1].astype(int)),
                                     self._path2_fn(r, js[go], w, pj), inplace=True)
            keep = self.closure_ok[r] | (c2 != _CODE[ALIGNED])
            code[go] = np.where(keep, c2, code[go])
            final[go] = np.where(keep, f2, final[go])
        return code, final, who

    def _path_angles(self, cache: _Cache, side: str, ids: np.ndarray, js: np.ndarray,
                     pj: np.ndarray) -> np.ndarray:
        """First-contact angles (rad) along the paths of rows with fixturing combinations
        ``ids`` at offsets ``js`` (path points ``pj``, (M, K)): looked up once per distinct
        (combination, offset), which many designs share."""
        K = pj.shape[1]
        first, inv = distinct_rows(ids, js, table_max=0)
        th = cache.get(np.repeat(ids[first], K), pj[first].ravel(), self._contact_fn(side), 1)
        return th.reshape(-1, K)[inv]

    def _path2_fn(self, r: np.ndarray, js: np.ndarray, who: np.ndarray, pj: np.ndarray):
        """Path 2 of designs ``r`` at lattice offsets ``js`` (F: B where ``who`` is 0; path
        points at lattice offsets ``pj``, :func:`_path_s`), cached by what it depends on;
        None when the ids would not fit the cache's keys."""
        if self._p2c is None:
            return None
        K = pj.shape[1]
        code = _stride_code(js * LATTICE_MM)

        def path2(c, k1, check):
            fB = who[c] == 0
            fh = np.where(fB, self.ir[r[c], 1], self.il[r[c], 1])
            f2 = np.where(fB, self.bpid[r[c]], self.bid[r[c]])
            ids = ((f2 * self._n_fh + fh) * _K1_MAX + k1) * 2 + fB
            if self._e2 is None:
                return self._unstack(self._p2c.get_at(ids, js[c], lambda sel: np.column_stack(
                    check(sel))))
            # path 2 starts where path 1 ended (as _continue shifts it)
            pj2 = pj[c[:, None], np.minimum(k1[:, None] + np.arange(K), K - 1)]
            eid = ((f2 * self._n_fh + fh) * 2 + fB) * _N_STRIDES + code[c]

            def compute(sel):
                return np.column_stack(check(sel, self._points(self._e2, eid[sel], pj2[sel])))
            return self._unstack(self._p2c.get_at(ids, js[c], compute))
        return path2

    @staticmethod
    def _points(cache: _Cache, eid: np.ndarray, pj: np.ndarray) -> Callable:
        """:func:`_path_check`'s ``points``: the records of rows with path-point keys ``eid``
        (M,) (tips and stride) at lattice offsets ``pj`` (M, K), from ``cache``."""
        return lambda m, k, compute: cache.get_at(eid[m], pj[m, k], compute)

    @staticmethod
    def _unstack(out: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return out[:, 0].astype(int), out[:, 1].astype(int)

    def _path1(self, side: int, i: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Path 1 of ids ``i`` (toppling pair and F's combination, F = B for side 0): F's
        combination ids and the nominal heights of A, A' and F (mm)."""
        u = (self.t1r if side == 0 else self.t1l)[i]
        comb = self.cb[u[:, 1]] if side == 0 else self.cbp[u[:, 1]]
        hs = self.hr if side == 0 else self.hl
        pr = self.up[u[:, 0]]
        return u[:, 1], pr[:, 0], pr[:, 1], hs[comb[:, 1].astype(int)]

    @staticmethod
    def _path1_sides(side: int, n: int) -> np.ndarray:
        """Sides (3, n) of path 1's tips A, A', F: right, left, right for F = B (side 0)."""
        return np.stack([np.ones(n, bool), np.zeros(n, bool), np.full(n, side == 0)])

    def _t1_fn(self, side: int):
        def compute(i: np.ndarray, d: np.ndarray):
            fid, dA, dAp, dF = self._path1(side, i)
            jd = np.rint(d / LATTICE_MM).astype(np.int64)
            s, pj, ok = _path_lattice(jd)
            th = self._path_angles(self._bc if side == 0 else self._bpc,
                                   "right" if side == 0 else "left", fid, jd, pj)
            points = None if self._e1 is None else \
                self._points(self._e1[side], i * _N_STRIDES + _stride_code(d), pj)
            return _t1(self.problem, th, s, ok, d, dA, dAp, dF, np.full(i.size, side == 0),
                       self.mu_t, points)
        return compute

    def _below_fn(self, side: int):
        """What follows a stall at offsets d < 0 of path-1 ids (the toppling pair and F's
        combination, F = B for side 0), as a column for a :class:`_Cache`: 0 the part
        settles into the pocket when lifted, 1 closing squeezes it up off the table
        (:func:`_squeezed`), 2 it is held short of the pocket (:func:`_settles`), 3 F's
        jaw-mate leaves, 4 the other driving tip leaves (:func:`_stall_leaves`)."""
        def compute(i: np.ndarray, d: np.ndarray):
            fid, dA, dAp, dF = self._path1(side, i)
            cache = self._bc if side == 0 else self._bpc
            fn = self._contact_fn("right" if side == 0 else "left")
            jd = np.rint(d / LATTICE_MM).astype(np.int64)
            th_a = cache.get(fid, jd, fn, 1)
            th_b = cache.get(fid, jd - _SQUEEZE_STEPS, fn, 1)
            h0 = np.stack([dA, dAp, dF])
            right = self._path1_sides(side, i.size)
            out = _squeezed(self.problem, th_a, th_b, d, h0, right, self.mu_t).astype(float)
            go = np.flatnonzero(out == 0)
            if go.size:
                lv = _stall_leaves(self.problem, th_a[go], d[go], h0[:, go], right[:, go])
                out[go] = np.where(lv > 0, 2.0 + lv, 0.0)
                go = go[lv == 0]
            if go.size:
                out[go] = 2.0 * _settles(*self._drop_rows(self._spc[side], i[go], d[go],
                                                          self._drop_fn(side)))
            return out[:, None]
        return compute

    @staticmethod
    def _drop_rows(cache: _Cache, ids: np.ndarray, d: np.ndarray, fn
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The drop's points from stalls at offsets ``d`` < 0 (mm) of ``ids`` (:func:`_settle_s`),
        their (held, jaw opening) from ``cache`` (computed by ``fn`` where missing): ``held``,
        ``w`` and the mask ``ok`` (n, K), as :func:`_settles` takes them."""
        _, pj, ok = _settle_s(d)
        m, k = np.nonzero(ok)
        pts = cache.get(ids[m], pj[m, k], fn)
        held, w = np.zeros(ok.shape, dtype=bool), np.full(ok.shape, np.nan)
        held[m, k], w[m, k] = pts[:, 0] != 0, pts[:, 1]
        return held, w, ok

    def _caught(self, rows: np.ndarray, js: np.ndarray, fB: np.ndarray) -> np.ndarray:
        """:func:`_caught_holds` of designs ``rows`` at lattice offsets ``js`` (F = B
        where ``fB``), cached per (F2's combination, F's height)."""
        out = np.zeros(rows.size, dtype=int)
        for side in (0, 1):
            m = fB if side == 0 else ~fB
            if m.any():
                ids = self.cc[side][1][rows[m]]
                out[m] = self._chc[side].get(ids, js[m], self._caught_fn(side), 0)
        return out

    def _caught_stall(self, side: int, i: np.ndarray, jd: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray]:
        """Caught-stall ids ``i`` (``self.cc[side]``) at lattice offsets ``jd``: F2's
        first-contact angles (rad) and the nominal heights (n, 4) of A, A', B, B' (NaN for
        X, which is not a tip of the caught stall)."""
        c = self.cc[side][0][i]
        H = np.full((i.size, 4), np.nan)
        if side == 0:    # F = B, F2 = B' (with A'), D' = A'
            f2 = self.cbp[c[:, 0]]
            H[:, 1], H[:, 3] = self.hl[f2[:, 0].astype(int)], self.hl[f2[:, 1].astype(int)]
            H[:, 2] = self.hr[c[:, 1]]
            th = self._bpc.get(c[:, 0], jd, self._contact_fn("left"), 1)
        else:            # F = B', F2 = B (with A), D' = A
            f2 = self.cb[c[:, 0]]
            H[:, 0], H[:, 2] = self.hr[f2[:, 0].astype(int)], self.hr[f2[:, 1].astype(int)]
            H[:, 3] = self.hl[c[:, 1]]
            th = self._bc.get(c[:, 0], jd, self._contact_fn("right"), 1)
        return th, H

    def _caught_fn(self, side: int):
        """:func:`_caught_holds` of caught-stall ids (``self.cc[side]``) at offsets d < 0
        (mm), as a column for a :class:`_Cache`; the drop's points are cached per id
        (:meth:`_caught_drop_fn`)."""
        def compute(i: np.ndarray, d: np.ndarray):
            th, H = self._caught_stall(side, i, np.rint(d / LATTICE_MM).astype(np.int64))

            def drop(go):
                return self._drop_rows(self._c2p[side], i[go], d[go], self._caught_drop_fn(side))
            fB = np.full(i.size, side == 0)
            return _caught_holds(self.problem, th, d, H, fB, drop)[:, None]
        return compute

    def _caught_drop_fn(self, side: int):
        """:func:`_settle_points` of caught-stall ids along path 2 (D', F, F2) at the
        drop's points (offsets d <= 0, mm), as two columns (held, jaw opening)."""
        def compute(i: np.ndarray, d: np.ndarray):
            th, H = self._caught_stall(side, i, np.rint(d / LATTICE_MM).astype(np.int64))
            h0, right = _caught_tips(H, np.full(i.size, side == 0))
            held, w = _settle_points(self.problem, th, d, h0, right)
            return np.column_stack([held, w])
        return compute

    def _drop_fn(self, side: int):
        """:func:`_settle_points` of path-1 ids at the drop's points (offsets d <= 0, mm),
        as two columns (held, jaw opening) for a :class:`_Cache`: the points are shared by
        the drops from every stall below them."""
        def compute(i: np.ndarray, d: np.ndarray):
            fid, dA, dAp, dF = self._path1(side, i)
            th = (self._bc if side == 0 else self._bpc).get(
                fid, np.rint(d / LATTICE_MM).astype(np.int64),
                self._contact_fn("right" if side == 0 else "left"), 1)
            right = self._path1_sides(side, i.size)
            held, w = _settle_points(self.problem, th, d, np.stack([dA, dAp, dF]), right)
            return np.column_stack([held, w])
        return compute

    def _contact_fn(self, side: str):
        return lambda i, d: self._contacts(side, i, d)

    def aligned(self, rows: np.ndarray, js: np.ndarray) -> np.ndarray:
        """Whether designs ``rows`` are aligned at lattice offsets ``js`` (of
        ``LATTICE_MM``), bool."""
        return self._aligned(rows, np.asarray(js) * self.scale)

    def _aligned(self, rows: np.ndarray, js: np.ndarray) -> np.ndarray:
        """:meth:`aligned` at offsets ``js`` of the model's lattice, in blocks (only the
        verdicts are kept: the memory of a large scan)."""
        out = np.empty(rows.size, dtype=bool)
        for a, (code, _, _) in self._blocks(rows, js):
            out[a:a + code.size] = code == _CODE[ALIGNED]
        return out

    def windows(self, max_mm: float, rows: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
        """``(lo, hi)`` in mm: the lattice interval of aligned offsets around 0, for the
        designs ``rows`` (default all; the others get (0, 0))."""
        N = self.H0.shape[0]
        jmax = int(max_mm * self.scale / LATTICE_MM + 1e-9)   # 0.35 / 0.005 is 69.99...
        ok0 = self._aligned_at_0(rows)
        n_rows = N if rows is None else len(rows)
        out = []
        for sign in (-1, 1):
            last = np.zeros(N, dtype=int)      # last aligned lattice index (in steps of sign)
            bad = np.full(N, -1)
            alive = np.flatnonzero(ok0)
            m = 1
            # coarse steps a block at a time: one call for many offsets shares the work
            block = max(1, 64 // max(n_rows, 1))
            while alive.size and m * _COARSE <= jmax:
                ms = np.arange(m, min(m + block, jmax // _COARSE + 1))
                rr = np.repeat(alive, ms.size)
                al = self._aligned(rr, np.tile(sign * ms * _COARSE, alive.size))
                al = al.reshape(alive.size, ms.size)
                first_bad = np.where(al.all(axis=1), ms.size, np.argmin(al, axis=1))
                last[alive] = np.where(first_bad > 0, ms[np.maximum(first_bad - 1, 0)],
                                       last[alive] // _COARSE) * _COARSE
                done = first_bad < ms.size
                bad[alive[done]] = ms[first_bad[done]] * _COARSE
                alive = alive[~done]
                m = int(ms[-1]) + 1
            a = last.copy()
            todo = np.flatnonzero(bad > 0)
            a[todo] = self._bisect(todo, sign, last[todo], bad[todo])
            out.append(np.where(ok0, np.round(sign * (a // self.scale) * LATTICE_MM, 9), 0.0))
        return out[0], out[1]

    def _bisect(self, rows: np.ndarray, sign: int, a: np.ndarray, b: np.ndarray, *,
                progress: Callable[[np.ndarray], object] | None = None) -> np.ndarray:
        """Last aligned model lattice index (in steps of ``sign``) of designs ``rows``, between
        an aligned ``a`` and a non-aligned ``b`` (arrays like ``rows``); ``progress(i)``:
        called with the positions in ``rows`` of the designs found in each round."""
        a, b = a.copy(), b.copy()
        todo = np.arange(rows.size)
        gap = int(np.max(b - a, initial=0))
        if 2 < gap and rows.size * (gap - 1) <= _SPECULATE_KEYS:
            # few designs: one call for every lattice point inside (a, b) costs less than
            # the bisection's calls (each pays a fixed cost); the bisection below then
            # reads those verdicts, so the answer is the bisection's
            t = np.arange(1, gap)
            inside = t[None, :] < (b - a)[:, None]                      # (R, gap - 1)
            r_i, t_i = np.nonzero(inside)
            known = np.zeros(inside.shape, dtype=bool)
            known[r_i, t_i] = self._aligned(rows[r_i], sign * (a[r_i] + t[t_i]))
            a0 = a.copy()

            def aligned(i: np.ndarray, mid: np.ndarray) -> np.ndarray:
                return known[i, mid - a0[i] - 1]
        else:
            def aligned(i: np.ndarray, mid: np.ndarray) -> np.ndarray:
                return self._aligned(rows[i], sign * mid)
        while todo.size:
            found = b[todo] - a[todo] <= 1
            if progress is not None:
                progress(todo[found])
            todo = todo[~found]
            if not todo.size:
                break
            mid = (a[todo] + b[todo]) // 2
            al = aligned(todo, mid)
            a[todo] = np.where(al, mid, a[todo])
            b[todo] = np.where(al, b[todo], mid)
        return a


    def _aligned_at_0(self, rows: np.ndarray | None) -> np.ndarray:
        """Aligned at offset 0, bool (N,); False outside ``rows`` (None: all designs)."""
        N = self.H0.shape[0]
        rows = np.arange(N) if rows is None else np.asarray(rows, dtype=int)
        ok0 = np.zeros(N, dtype=bool)
        ok0[rows] = self._aligned(rows, np.zeros(rows.size, dtype=int))
        return ok0

    def aligned_both_ways(self, j: int) -> np.ndarray:
        """Whether each design is aligned at both lattice offsets ``+-j``, bool (N,)."""
        N = self.H0.shape[0]
        # the low end first: its responses are cheaper (no path above 0), and a design
        # that fails there needs no response above 0
        ok = self.aligned(np.arange(N), np.full(N, -j))
        rows = np.flatnonzero(ok)
        ok[rows] = self.aligned(rows, np.full(rows.size, j))
        return ok

    def half_widths(self, max_mm: float, rows: np.ndarray | None = None, *,
                    top: bool = False, progress: Callable[[float], object] | None = None
                    ) -> np.ndarray:
        """``max(0, min(-lo, hi))`` of :meth:`windows` (mm), the same numbers for less
        work: both sides are scanned together, and only the side(s) that fail first are
        bisected (the other end lies beyond that coarse step, so it cannot be nearer).
        ``rows``: only these designs (default all; the others get 0).  ``top``: only the
        largest half-width and its ties are wanted (an argmax); a design whose coarse scan
        fails at or before the coarse step that another design passes keeps that lower
        bound unbisected, which is strictly below the largest.  ``progress(units)``, if
        given, is called as designs finish: 2 units per design of ``rows`` in all (its scan,
        then its ends)."""
        N = self.H0.shape[0]
        R = np.arange(N) if rows is None else np.asarray(rows, dtype=int)
        out = np.zeros(N)
        out[R] = self._half_widths_of(max_mm, R, top, progress)
        return out

    def _half_widths_of(self, max_mm: float, R: np.ndarray, top: bool,
                        progress: Callable[[float], object] | None) -> np.ndarray:
        """:meth:`half_widths` of designs ``R`` (mm), an array like ``R``."""
        tick = progress if progress is not None else (lambda units: None)
        jmax = int(max_mm * self.scale / LATTICE_MM + 1e-9)   # 0.35 / 0.005 is 69.99...
        n = R.size
        ok0 = self._aligned(R, np.zeros(n, dtype=int))
        last = np.zeros(n, dtype=int)              # last coarse index aligned on both sides
        fail_m = np.zeros(n, dtype=int)            # first coarse index where a side fails
        fail_side = np.zeros((n, 2), dtype=bool)   # (minus, plus) side fails there
        alive = np.flatnonzero(ok0)
        tick(n - alive.size)
        m = 1
        block = max(1, 32 // max(n, 1))
        while alive.size and m * _COARSE <= jmax:
            ms = np.arange(m, min(m + block, jmax // _COARSE + 1))
            js = np.concatenate([-ms, ms]) * _COARSE
            al = self._aligned(np.repeat(R[alive], js.size), np.tile(js, alive.size))
            al = al.reshape(alive.size, 2, ms.size)
            both = al.all(axis=1)
            fb = np.where(both.all(axis=1), ms.size, np.argmin(both, axis=1))
            last[alive] = np.where(fb > 0, ms[np.maximum(fb - 1, 0)], last[alive])
            done = np.flatnonzero(fb < ms.size)
            fail_m[alive[done]] = ms[fb[done]]
            fail_side[alive[done]] = ~al[done, :, fb[done]]
            alive = np.delete(alive, done)
            m = int(ms[-1]) + 1
            tick(done.size)
        tick(alive.size)
        hw = last * _COARSE                        # lattice steps; capped rows keep this
        failed = np.flatnonzero(fail_m > 0)
        if top and failed.size:
            # hw < fail_m * _COARSE <= max(last) * _COARSE <= the largest half-width
            failed = failed[fail_m[failed] > last[ok0].max(initial=0)]
        tick(n - failed.size)
        hw[failed] = np.iinfo(np.int64).max
        # a design's ends: half a unit per side bisected, or one for its only side
        share = 1.0 / np.maximum(fail_side.sum(axis=1), 1)
        for side, sign in ((0, -1), (1, 1)):
            sub = failed[fail_side[failed, side]]
            a = self._bisect(R[sub], sign, (fail_m[sub] - 1) * _COARSE, fail_m[sub] * _COARSE,
                             progress=None if progress is None else
                             (lambda i, sub=sub: tick(float(share[sub[i]].sum()))))
            hw[sub] = np.minimum(hw[sub], a)
        return np.where(ok0, np.round((hw // self.scale) * LATTICE_MM, 9), 0.0)


def _default_reach_mm(problem: Problem) -> float:
    """How far (mm) a window is scanned by default: the part's height plus its width,
    past which no gripper offset leaves a tip on the part."""
    return float(np.ptp(problem.vertices[:, 1]) + np.ptp(problem.vertices[:, 0]))


def _grasp_fault(design: Design) -> str | None:
    """Why the four-tip grasp does not hold the part: "no form closure", "slips when
    lifted" (the jaw force cannot hold it off the table, ``closure.lift_forces``), or None."""
    W = design.wrench()
    if not form_closure_minors(W):
        return "no form closure"
    lam = lift_forces(W, design.problem.jaw_force_weights)
    return None if bool(np.min(lam) > LIFT_TOL) else "slips when lifted"


def _closure_ok(design: Design) -> bool:
    """The four tips hold the part: form closure, and held when lifted."""
    return _grasp_fault(design) is None


def window_batch(problem: Problem, designs: list[Design], *,
                 resolution_deg: float = DEFAULT_RESOLUTION_DEG,
                 friction: np.ndarray | None = None, max_mm: float | None = None,
                 closure_ok: np.ndarray | None = None, continuation: bool = True
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Offset windows of many designs of one problem, sharing work (mm).

    ``closure_ok`` (N,) may pass the designs' form-closure verdicts when known;
    ``continuation`` as in :func:`offset_response`.
    """
    H0, O, ok = _design_arrays(designs, closure_ok)
    return _window_arrays(problem, H0, O, ok, resolution_deg=resolution_deg, friction=friction,
                          max_mm=max_mm, continuation=continuation)


def half_width_batch(problem: Problem, designs: list[Design], *,
                     max_mm: float | None = None, closure_ok: np.ndarray | None = None
                     ) -> np.ndarray:
    """``max(0, min(-lo, hi))`` of :func:`window_batch` (mm), without scanning the farther
    end of each window (what ranking needs); arguments as there."""
    H0, O, ok = _design_arrays(designs, closure_ok)
    return _half_width_arrays(problem, H0, O, ok, max_mm=max_mm)


def _engine(problem: Problem, designs: list[Design], closure_ok: np.ndarray | None = None
            ) -> _WindowEngine:
    """A window engine for many designs of one problem (default grid and friction), for a
    caller that asks it several questions (verdicts at offsets, half-widths, windows)
    sharing its caches."""
    return _engine_arrays(problem, *_design_arrays(designs, closure_ok))


def _engine_arrays(problem: Problem, H0: np.ndarray, O: np.ndarray,
                   closure_ok: np.ndarray | None = None) -> _WindowEngine:
    """:func:`_engine` for designs given as heights (N, 4) and jaw offsets (N, 2) (mm),
    e.g. :meth:`RankedDesigns.arrays`; ``closure_ok`` default: form closure holds for all."""
    ok = np.ones(H0.shape[0], dtype=bool) if closure_ok is None else closure_ok
    return _WindowEngine(problem, H0, O, ok, DEFAULT_RESOLUTION_DEG, problem.friction.grid())


def _design_arrays(designs: list[Design], closure_ok: np.ndarray | None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Heights (N, 4), jaw offsets (N, 2) and form-closure verdicts (N,) of designs."""
    H0 = np.array([d.arrays()[0] for d in designs])
    O = np.array([d.arrays()[1] for d in designs])
    ok = closure_ok if closure_ok is not None else np.array([_closure_ok(d) for d in designs])
    return H0, O, ok


def _window_arrays(problem: Problem, H0: np.ndarray, O: np.ndarray, closure_ok: np.ndarray, *,
                   resolution_deg: float = DEFAULT_RESOLUTION_DEG,
                   friction: np.ndarray | None = None, max_mm: float | None = None,
                   continuation: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """:func:`window_batch` for designs given as heights ``H0`` (N, 4) and offsets ``O`` (N, 2)."""
    fr = problem.friction.grid() if friction is None else np.atleast_2d(friction)
    if max_mm is None:
        max_mm = _default_reach_mm(problem)
    if H0.shape[0] == 0:
        return np.zeros(0), np.zeros(0)
    return _WindowEngine(problem, H0, O, closure_ok, resolution_deg, fr,
                         continuation).windows(max_mm)


class _Stopped(Exception):
    """A window engine was asked to stop (another worker was interrupted)."""


#: Designs per worker below which the half-widths are found in the calling thread
_PARALLEL_MIN = 20_000


def _half_width_arrays(problem: Problem, H0: np.ndarray, O: np.ndarray,
                       closure_ok: np.ndarray, *, resolution_deg: float = DEFAULT_RESOLUTION_DEG,
                       friction: np.ndarray | None = None, max_mm: float | None = None,
                       progress: Callable[[float], object] | None = None, workers: int = 1
                       ) -> np.ndarray:
    """Window half-widths (mm) of designs given as arrays: ``max(0, min(-lo, hi))`` of
    :func:`_window_arrays`, computed without scanning the farther end; ``progress`` as in
    :meth:`_WindowEngine.half_widths`.

    ``workers`` > 1: one engine, its caches shared (under their locks), and that many
    threads (numpy releases the GIL in its loops), each with a share of the designs by A'
    height.  Each design's half-width depends on that design only, so the numbers are
    those of one thread.
    """
    fr = problem.friction.grid() if friction is None else np.atleast_2d(friction)
    if max_mm is None:
        max_mm = _default_reach_mm(problem)
    N = H0.shape[0]
    if N == 0:
        return np.zeros(0)
    workers = max(1, min(int(workers), N // _PARALLEL_MIN))
    if workers == 1:
        return _WindowEngine(problem, H0, O, closure_ok, resolution_deg, fr).half_widths(
            max_mm, progress=progress)
    with ThreadPoolExecutor(max_workers=1) as pool:
        # the toppling table's envelopes (about a second) while the engine is built
        warm = pool.submit(lambda: rolling_table(
            problem, _response_theta(problem, resolution_deg), fr)._envelopes())
        eng = _WindowEngine(problem, H0, O, closure_ok, resolution_deg, fr)
        warm.result()
    # one share per worker: consecutive A' heights (designs with one A' height share
    # toppling pairs, B' contacts and paths, so a share reads its caches' blocks near
    # each other).  Measured on many_vertices k = 40, alternating runs: ranked 25.5-25.9 s,
    # against 26.1 s for heights dealt out in turn and 26.8-27.7 s for shares of equal size
    # by the largest height groups first; smaller shares taken as workers free up cost
    # more than they balance (8 shares in one thread: 52.4 s against 45.2 s for one; the
    # bounded chord-end cache is refilled per share)
    shares = np.array_split(np.argsort(H0[:, 1], kind="stable"), workers)
    lock = threading.Lock()

    def tick(units: float) -> None:
        with lock:
            progress(units)

    def run(rows: np.ndarray) -> np.ndarray:
        return eng._half_widths_of(max_mm, rows, False, None if progress is None else tick)

    # Ctrl-C here or a worker's error: the other workers stop at their next block
    eng.stop = threading.Event()
    hw = np.zeros(N)
    for rows, h in zip(shares, thread_map(run, shares, workers, on_error=eng.stop.set)):
        hw[rows] = h
    return hw


def offset_response(problem: Problem, design: Design, delta: float, *,
                    resolution_deg: float = DEFAULT_RESOLUTION_DEG,
                    continuation: bool = True) -> OffsetOutcome:
    """Predict the outcome when the whole gripper is shifted by ``delta`` mm in height.

    Rule (formulations/offset_response.md): A and A' topple the part with heights
    ``d + delta`` up to the first fixturing contact ``theta_1``.  For ``delta <= 0`` the
    jaws stall there (P on the table): aligned iff ``|theta_1 - theta_d|`` is within the
    orientation tolerance ("settled" for ``delta < 0``), and for ``delta < 0`` closing
    does not squeeze the part up off the table instead and, lifted, the part drops into
    the four-tip pocket: no three tips hold it short of it at any tip friction ("held
    short of the pocket when lifted").  For ``delta > 0`` P is free to
    rise: the part follows the path of A, A' and the first fixturing tip (a quasi-static
    force balance, worst case over the tip friction) into the four-tip pocket raised by
    ``delta`` ("strict"), or a tip leaves ("A leaves after first contact", ...), or the
    jaws stall on the way.  Aligned also needs the four tips' form closure (a rigid shift
    of the gripper leaves the four-tip grasp unchanged).  Any ``delta`` is allowed (it is
    not rounded to the lattice).

    Parameters
    ----------
    problem, design
    delta : float
        Gripper offset (mm), positive up.
    resolution_deg : float
        Theta step (deg) of every check.
    continuation : bool
        False: the earlier rule for every delta -- the jaws stall at ``theta_1`` (what the
        optimiser's NLP models; kept for comparisons).

    Returns
    -------
    OffsetOutcome

    Examples
    --------
    >>> from gripalign_opt import load_problem, example_design
    >>> p = load_problem("fig11")
    >>> offset_response(p, example_design("fig12"), 0.0).outcome
    'aligned'
    """
    fault = _grasp_fault(design)   # the four-tip grasp is scale-free: the caller's part
    problem, f = _model(problem)
    fr = problem.friction.grid()
    theta = _response_theta(problem, resolution_deg)
    (dA, dAp, dB, dBp), (xAB, xApBp) = (f * np.asarray(v, dtype=float)
                                        for v in design.arrays())
    d = float(delta) * f
    a = np.array
    push_bad, kf, why = _topple(problem, a([dA + d]), a([dAp + d]), theta, fr)
    nB, thB = _contact(problem, a([dA + d]), a([dB + d]), a([xAB]), "right", theta)
    nBp, thBp = _contact(problem, a([dAp + d]), a([dBp + d]), a([xApBp]), "left", theta)
    below = a([min(dA, dAp, dB, dBp) + d <= 0])
    code, final, who = _classify(problem, theta, below, push_bad, kf, why, nB, thB, nBp, thBp,
                                 a([fault is None]))
    w = int(who[0])
    th1 = float(min(thB[0], thBp[0]))
    align = 1 if d == 0.0 else 2
    lift = 0.0
    if continuation and d < 0 and w >= 0 and th1 > 0 and int(code[0]) == _CODE[ALIGNED]:
        # does closing squeeze the part up off the table instead of stalling?
        fB = w == 0
        dX, dF, off = (dA, dB, xAB) if fB else (dAp, dBp, xApBp)
        sb = d - PATH_STEP_MM
        th_b = _contact(problem, a([dX + sb]), a([dF + sb]), a([off]),
                        "right" if fB else "left", theta)[1]
        h0, right = a([[dA], [dAp], [dF]]), a([[True], [False], [fB]])

        def drop(dJ: float, dT: float, off_T: float, side: str, tips: np.ndarray,
                 sides: np.ndarray) -> tuple[np.ndarray, ...]:
            # the drop's points: tip T's first contact with its jaw-mate J at each shift,
            # the three tips ``tips`` (3, 1) on ``sides`` touching; as _settles takes them
            s, _, ok = _settle_s(a([d]))
            K = s.shape[1]
            thT = _contact(problem, dJ + s[0], dT + s[0], np.full(K, off_T), side, theta)[1]
            held, wo = _settle_points(problem, thT, s[0], np.repeat(tips, K, axis=1),
                                      np.repeat(sides, K, axis=1))
            return held[None], wo[None], ok

        if _squeezed(problem, a([th1]), th_b, a([d]), h0, right, fr[:, 1])[0]:
            code = a([_CODE["squeezed up off the table"]])
        elif (lv := _stall_leaves(problem, a([th1]), a([d]), h0, right))[0]:
            # caught: the drop runs along path 2, F2 with D' on its jaw
            H = a([[dA, dAp, dB, dBp]])
            dD, dF2, off2 = (dAp, dBp, xApBp) if fB else (dA, dB, xAB)
            path2 = (dD, dF2, off2, "left" if fB else "right", *_caught_tips(H, a([fB])))
            code, final = _leave_codes(
                problem, a([fB]), lv, thBp if fB else thB, code, final,
                lambda c: _caught_holds(problem, (thBp if fB else thB)[c], a([d])[c], H[c],
                                        a([fB])[c], lambda go: drop(*path2)))
        elif _settles(*drop(dX, dF, off, "right" if fB else "left", h0, right))[0]:
            # lifted along path 1, the part does not slide into the pocket
            code = a([_CODE["held short of the pocket when lifted"]])
    if continuation and _continues(d, w, th1, int(code[0])):
        s, _, ok = _path_s(a([d]))
        sk = s[0]
        K = sk.size
        tB = _contact(problem, dA + sk, dB + sk, np.full(K, xAB), "right", theta)[1]
        tBp = _contact(problem, dAp + sk, dBp + sk, np.full(K, xApBp), "left", theta)[1]
        c2, f2, al2, l2 = _continue(problem, a([d]), s, ok, tB[None], tBp[None], a([w]),
                                    a([[dA, dAp, dB, dBp]]), fr[:, 1])
        if fault is None or c2[0] != _CODE[ALIGNED]:
            code, final, align, lift = c2, f2, int(al2[0]), float(l2[0])
    name = {0: "B", 1: "B_prime"}.get(w)
    out = OUTCOMES[int(code[0])]
    if out == "no form closure" and fault is not None:
        out = fault
    return OffsetOutcome(float(delta), out, math.degrees(float(final[0])), name,
                         None if name is None else math.degrees(th1),
                         None if out != ALIGNED else ("strict" if align == 1 else "settled"),
                         lift / f)


def _continues(delta, who, th1, code) -> bool:
    """Whether the continuation after the first fixturing contact decides the outcome:
    delta > 0, a fixturing tip met after theta = 0, the toppling phase fine up to it and the
    first contact not past theta_d + tol (formulations/offset_response.md, item 5)."""
    return (np.asarray(delta) > 0) & (np.asarray(who) >= 0) & (np.asarray(th1) > 0) & \
        ((np.asarray(code) == _CODE[ALIGNED]) | (np.asarray(code) == _CODE["jammed early"]))


def offset_window(problem: Problem, design: Design, *,
                  resolution_deg: float = DEFAULT_RESOLUTION_DEG,
                  max_mm: float | None = None, continuation: bool = True
                  ) -> tuple[float, float]:
    """The largest interval ``[lo, hi]`` (mm) of aligned offsets around 0.

    Offsets on a lattice of ``LATTICE_MM`` (0.005 mm): scan outward in 0.05 mm steps to
    the first non-aligned offset, then bisect on the lattice, so the window is good to
    0.01 mm; a run of non-aligned offsets narrower than 0.05 mm inside it can be stepped
    over (fig11's optimised design has one at +0.905 ... +0.920 mm, where the simulation
    aligns: formulations/offset_response.md, "Known disagreement").  A part smaller than
    ``MODEL_LENGTH_MM`` is judged on its scaled-up copy (steps ``1 / f`` as long), the
    window rounded inward to the lattice.
    ``(0, 0)`` when delta = 0 is not aligned.  ``max_mm`` caps the scan (default: the
    part's width plus height); ``continuation`` as in :func:`offset_response`.

    Examples
    --------
    >>> from gripalign_opt import load_problem, example_design
    >>> lo, hi = offset_window(load_problem("fig11"), example_design("fig12"))
    >>> round(lo, 2), round(hi, 2)
    (-0.81, 0.63)
    """
    lo, hi = window_batch(problem, [design], resolution_deg=resolution_deg, max_mm=max_mm,
                          continuation=continuation)
    return float(lo[0]), float(hi[0])
