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

import math
from dataclasses import dataclass

import numpy as np

from .accessibility import gap, gap_grid
from .closure import form_closure_minors
from .design import Design
from .geometry import com_position, rotated_vertices, vertex_functions
from .problem import Problem
from .toppling import pushing_slack, toppling_slacks_grid
from .wedge import wedge_slacks_grid

__all__ = ["OffsetOutcome", "OUTCOMES", "offset_response", "offset_window", "LATTICE_MM",
           "DEFAULT_RESOLUTION_DEG"]

#: Default theta step (deg) of every check; tests show refining it changes no verdict.
DEFAULT_RESOLUTION_DEG = 0.05
#: Offsets are evaluated on this lattice (mm): windows are exact to it.
LATTICE_MM = 0.005
_COARSE = 10  # scan outward every 10 lattice steps (0.05 mm), then bisect on the lattice
_X_CACHE_FLOATS = 8_000_000   # per side: 64 MB of cached chord ends
_CONTACT_BLOCK = 2_000_000     # floats per block of first-contact evaluations

ALIGNED = "aligned"
OUTCOMES = (ALIGNED, "tip below table", "tips over while pushing", "jammed early",
            "over-rotated", "stalls: rolling condition (15) fails",
            "ejected: A passes over the part (16)", "A' leaves e_n",
            "falls away from A (theta_T/theta_E)", "no form closure",
            "stalls: wedged jam (15w)")
_CODE = {name: i for i, name in enumerate(OUTCOMES)}
_TOPPLE_CODES = np.array([_CODE["ejected: A passes over the part (16)"],
                          _CODE["stalls: rolling condition (15) fails"],
                          _CODE["A' leaves e_n"], _CODE["falls away from A (theta_T/theta_E)"],
                          _CODE["stalls: wedged jam (15w)"]])


@dataclass(frozen=True)
class OffsetOutcome:
    """What the model predicts when the whole gripper is shifted by ``delta`` mm."""

    delta: float
    outcome: str
    final_theta_deg: float | None
    first_contact: str | None = None

    @property
    def aligned(self) -> bool:
        return self.outcome == ALIGNED


def theta_grid(theta_max: float, resolution_deg: float) -> np.ndarray:
    """Equally spaced angles from 0 to ``theta_max`` (rad), at most ``resolution_deg`` apart."""
    n = max(int(math.ceil(math.degrees(theta_max) / resolution_deg)), 8) + 1
    return np.linspace(0.0, theta_max, n)


def _chord_x(problem: Problem, P: np.ndarray, h: np.ndarray, side: str) -> np.ndarray:
    """One end of the chord at heights ``h`` (N, T) on rotated vertices ``P`` (1, T, n, 2):
    the ``x_right`` (or ``x_left``) of :func:`~gripalign_opt.geometry.chord_grid`, with
    the same arithmetic, without computing the other end."""
    a, b = P, np.roll(P, -1, axis=-2)
    za, zb = a[..., 1], b[..., 1]
    hh = h[..., None]
    dz = zb - za
    if side == "right":
        mask = (dz > 0) & (za < hh) & (hh <= zb)
    else:
        mask = (dz < 0) & (zb <= hh) & (hh < za)
    any_ = mask.any(axis=-1)
    ee = np.where(any_, np.argmax(mask, axis=-1), 0)[..., None]
    ax, bx = np.broadcast_to(a[..., 0], mask.shape), np.broadcast_to(b[..., 0], mask.shape)
    zae = np.take_along_axis(np.broadcast_to(za, mask.shape), ee, -1)[..., 0]
    dze = np.take_along_axis(np.broadcast_to(dz, mask.shape), ee, -1)[..., 0]
    axe = np.take_along_axis(ax, ee, -1)[..., 0]
    bxe = np.take_along_axis(bx, ee, -1)[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (h - zae) / dze
    return np.where(any_, axe + s * (bxe - axe), np.nan)


def _first(mask: np.ndarray) -> np.ndarray:
    """Index of the first True along the last axis, or the length when none."""
    any_ = mask.any(axis=-1)
    return np.where(any_, np.argmax(mask, axis=-1), mask.shape[-1])


def _response_theta(problem: Problem, resolution_deg: float) -> np.ndarray:
    th_max = min(problem.theta_d + problem.orientation_tolerance + math.radians(0.5),
                 problem.theta_l * (1 - 1e-6))
    return theta_grid(th_max, resolution_deg)


def _topple(problem: Problem, dA: np.ndarray, dAp: np.ndarray, theta: np.ndarray,
            friction: np.ndarray, table: bool | None = None, prune: bool | None = None
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Toppling phase of N (A, A') pairs: (pushing fails, first failure index, its code)."""
    N, T = dA.size, theta.size
    push_bad = np.asarray(pushing_slack(problem, dAp, friction)) <= 0
    kf = np.full(N, T)
    why = np.full(N, _CODE[ALIGNED])
    chunk = max(1, int(400_000 // T))
    Vn = vertex_functions(problem, theta)[:, -1]
    t = com_position(problem, theta)[:, 0]
    for a in range(0, N, chunk):
        b = min(N, a + chunk)
        tr = toppling_slacks_grid(problem, theta, dA[a:b], dAp[a:b], friction, table=table,
                                  prune=prune)
        sAp = Vn[None, :] - dAp[a:b, None]                         # A' stays on e_n
        # theta_T (COM above A') and the worst-case theta_E = theta_C (COM above P;
        # mu_s = 0 is in every friction box): past either the part falls away from A
        sF = t[None, :] - np.maximum(0.0, dAp[a:b, None] / np.tan(problem.omega + theta)[None, :])
        # (15w): a sticking equilibrium of A, A', P at the jaw force stalls the jaws
        sW = wedge_slacks_grid(problem, theta, dA[a:b], dAp[a:b], friction)
        # (16) first: a tip above the part also fails (15), for want of a contact edge
        fails = np.stack([_first(v <= 0) for v in (tr["s16"], tr["s15"], sAp, sF, sW)])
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


class _Cache:
    """Results keyed by (unique id, lattice index), for vectorised look-up.

    Keys are kept sorted with a pointer into an append-only value store, so adding
    results never moves the stored values.
    """

    def __init__(self, n_fields: int, limit: int | None = None):
        self.keys = np.empty(0, dtype=np.int64)
        self.ptr = np.empty(0, dtype=np.int64)
        self.store = np.empty((1024, n_fields))
        self.n = 0
        # at most this many entries are kept (the cache is emptied when a call would
        # exceed it); None: unbounded
        self.limit = limit

    def _lookup(self, key: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pos = np.searchsorted(self.keys, key)
        if not self.keys.size:
            return pos, np.zeros(key.shape, dtype=bool)
        return pos, (pos < self.keys.size) & (self.keys[np.minimum(pos, self.keys.size - 1)] == key)

    def get(self, ids: np.ndarray, js: np.ndarray, compute) -> np.ndarray:
        key = ids.astype(np.int64) * (1 << 32) + (js.astype(np.int64) + (1 << 31))
        pos, hit = self._lookup(key)
        if not hit.all() and self.limit is not None and \
                self.n + int(np.unique(key[~hit]).size) > self.limit:
            self.keys = np.empty(0, dtype=np.int64)
            self.ptr = np.empty(0, dtype=np.int64)
            self.n = 0
            pos, hit = self._lookup(key)
        if not hit.all():
            new, first = np.unique(key[~hit], return_index=True)
            sel = np.flatnonzero(~hit)[first]
            res = compute(ids[sel], js[sel] * LATTICE_MM)
            vals = (res if isinstance(res, np.ndarray) else np.column_stack(res)).astype(float)
            m = vals.shape[0]
            while self.n + m > self.store.shape[0]:
                self.store = np.concatenate([self.store, np.empty_like(self.store)])
            self.store[self.n:self.n + m] = vals
            keys = np.concatenate([self.keys, new])
            ptr = np.concatenate([self.ptr, self.n + np.arange(m)])
            order = np.argsort(keys, kind="stable")
            self.keys, self.ptr = keys[order], ptr[order]
            self.n += m
            pos, hit = self._lookup(key)
        return self.store[self.ptr[pos]]


class _WindowEngine:
    """Offset responses of N designs on the offset lattice, with shared, cached parts."""

    def __init__(self, problem: Problem, H0: np.ndarray, O: np.ndarray, closure_ok: np.ndarray,
                 resolution_deg: float, friction: np.ndarray):
        self.problem, self.fr = problem, friction
        self.H0, self.O, self.closure_ok = H0, O, closure_ok
        self.theta = _response_theta(problem, resolution_deg)
        self.up, self.pair = np.unique(H0[:, :2], axis=0, return_inverse=True)
        self.pair = self.pair.reshape(-1)
        # chord ends at each tip height: A and B share the right side, A' and B' the left
        self.hr, r = np.unique(H0[:, [0, 2]], return_inverse=True)
        self.hl, l_ = np.unique(H0[:, [1, 3]], return_inverse=True)
        self.ir, self.il = r.reshape(-1, 2), l_.reshape(-1, 2)
        # fixturing combinations: (drive height id, fixturing height id, offset)
        self.cb, bid = np.unique(np.column_stack([self.ir, O[:, 0]]), axis=0, return_inverse=True)
        self.cbp, bpid = np.unique(np.column_stack([self.il, O[:, 1]]), axis=0,
                                   return_inverse=True)
        self.bid, self.bpid = bid.reshape(-1), bpid.reshape(-1)
        self._pc, self._bc, self._bpc = _Cache(3), _Cache(2), _Cache(2)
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
            return _chord_x(self.problem, self._V, h, side)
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
        """Outcome codes etc. of designs ``rows`` at lattice offsets ``js`` (same shape)."""
        p, th, fr = self.problem, self.theta, self.fr
        pc = self._pc.get(self.pair[rows], js, lambda i, d: _topple(
            p, self.up[i, 0] + d, self.up[i, 1] + d, th, fr,
            table=self.up.shape[0] >= 4 or i.size >= 8))
        bc = self._bc.get(self.bid[rows], js, lambda i, d: self._contacts("right", i, d))
        bpc = self._bpc.get(self.bpid[rows], js, lambda i, d: self._contacts("left", i, d))
        below = np.any(self.H0[rows] + (js * LATTICE_MM)[:, None] <= 0, axis=1)
        return _classify(p, th, below, pc[:, 0].astype(bool), pc[:, 1].astype(int),
                         pc[:, 2].astype(int), bc[:, 0].astype(int), bc[:, 1],
                         bpc[:, 0].astype(int), bpc[:, 1], self.closure_ok[rows])

    def aligned(self, rows: np.ndarray, js: np.ndarray) -> np.ndarray:
        return self.evaluate(rows, js)[0] == _CODE[ALIGNED]

    def windows(self, max_mm: float) -> tuple[np.ndarray, np.ndarray]:
        """``(lo, hi)`` in mm: the lattice interval of aligned offsets around 0."""
        N = self.H0.shape[0]
        jmax = int(max_mm / LATTICE_MM)
        ok0 = self.aligned(np.arange(N), np.zeros(N, dtype=int))
        out = []
        for sign in (-1, 1):
            last = np.zeros(N, dtype=int)      # last aligned lattice index (in steps of sign)
            bad = np.full(N, -1)
            alive = np.flatnonzero(ok0)
            m = 1
            # coarse steps a block at a time: one call for many offsets shares the work
            block = 16 if N <= 4 else 1
            while alive.size and m * _COARSE <= jmax:
                ms = np.arange(m, min(m + block, jmax // _COARSE + 1))
                rr = np.repeat(alive, ms.size)
                al = self.aligned(rr, np.tile(sign * ms * _COARSE, alive.size))
                al = al.reshape(alive.size, ms.size)
                first_bad = np.where(al.all(axis=1), ms.size, np.argmin(al, axis=1))
                last[alive] = np.where(first_bad > 0, ms[np.maximum(first_bad - 1, 0)],
                                       last[alive] // _COARSE) * _COARSE
                done = first_bad < ms.size
                bad[alive[done]] = ms[first_bad[done]] * _COARSE
                alive = alive[~done]
                m = int(ms[-1]) + 1
            todo = np.flatnonzero(bad > 0)
            a, b = last.copy(), bad.copy()
            while todo.size:
                todo = todo[b[todo] - a[todo] > 1]
                if not todo.size:
                    break
                mid = (a[todo] + b[todo]) // 2
                al = self.aligned(todo, sign * mid)
                a[todo] = np.where(al, mid, a[todo])
                b[todo] = np.where(al, b[todo], mid)
            out.append(np.where(ok0, np.round(sign * a * LATTICE_MM, 9), 0.0))
        return out[0], out[1]


def _closure_ok(design: Design) -> bool:
    return bool(form_closure_minors(design.wrench()))


def window_batch(problem: Problem, designs: list[Design], *,
                 resolution_deg: float = DEFAULT_RESOLUTION_DEG,
                 friction: np.ndarray | None = None, max_mm: float | None = None,
                 closure_ok: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Offset windows of many designs of one problem, sharing work (mm).

    ``closure_ok`` (N,) may pass the designs' form-closure verdicts when known.
    """
    H0 = np.array([d.arrays()[0] for d in designs])
    O = np.array([d.arrays()[1] for d in designs])
    ok = closure_ok if closure_ok is not None else np.array([_closure_ok(d) for d in designs])
    return _window_arrays(problem, H0, O, ok, resolution_deg=resolution_deg, friction=friction,
                          max_mm=max_mm)


def _window_arrays(problem: Problem, H0: np.ndarray, O: np.ndarray, closure_ok: np.ndarray, *,
                   resolution_deg: float = DEFAULT_RESOLUTION_DEG,
                   friction: np.ndarray | None = None, max_mm: float | None = None
                   ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`window_batch` for designs given as heights ``H0`` (N, 4) and offsets ``O`` (N, 2)."""
    fr = problem.friction.grid() if friction is None else np.atleast_2d(friction)
    if max_mm is None:
        max_mm = float(np.ptp(problem.vertices[:, 1]) + np.ptp(problem.vertices[:, 0]))
    if H0.shape[0] == 0:
        return np.zeros(0), np.zeros(0)
    return _WindowEngine(problem, H0, O, closure_ok, resolution_deg, fr).windows(max_mm)


def offset_response(problem: Problem, design: Design, delta: float, *,
                    resolution_deg: float = DEFAULT_RESOLUTION_DEG) -> OffsetOutcome:
    """Predict the outcome when the whole gripper is shifted by ``delta`` mm in height.

    Rule (formulations/offset_response.md): A and A' topple the part with heights
    ``d + delta``; the jaws stall at the first fixturing contact ``theta_1``; the result
    is aligned iff toppling holds up to ``theta_1``, ``|theta_1 - theta_d|`` is within the
    orientation tolerance and the four tips give form closure (a rigid shift of the
    gripper leaves the four-tip grasp unchanged).  Any ``delta`` is allowed (it is not
    rounded to the lattice).

    Examples
    --------
    >>> from gripalign_opt import load_problem, example_design
    >>> p = load_problem("fig11")
    >>> offset_response(p, example_design("fig12"), 0.0).outcome
    'aligned'
    """
    fr = problem.friction.grid()
    theta = _response_theta(problem, resolution_deg)
    (dA, dAp, dB, dBp), (xAB, xApBp) = design.arrays()
    d = float(delta)
    a = np.array
    push_bad, kf, why = _topple(problem, a([dA + d]), a([dAp + d]), theta, fr)
    nB, thB = _contact(problem, a([dA + d]), a([dB + d]), a([xAB]), "right", theta)
    nBp, thBp = _contact(problem, a([dAp + d]), a([dBp + d]), a([xApBp]), "left", theta)
    below = a([min(dA, dAp, dB, dBp) + d <= 0])
    code, final, who = _classify(problem, theta, below, push_bad, kf, why, nB, thB, nBp, thBp,
                                 a([_closure_ok(design)]))
    w = {0: "B", 1: "B_prime"}.get(int(who[0]))
    return OffsetOutcome(d, OUTCOMES[int(code[0])], math.degrees(float(final[0])), w)


def offset_window(problem: Problem, design: Design, *,
                  resolution_deg: float = DEFAULT_RESOLUTION_DEG,
                  max_mm: float | None = None) -> tuple[float, float]:
    """The largest interval ``[lo, hi]`` (mm) of aligned offsets around 0.

    Offsets on a lattice of ``LATTICE_MM`` (0.005 mm): scan outward in 0.05 mm steps to
    the first non-aligned offset, then bisect on the lattice, so the window is good to
    0.01 mm (an aligned gap narrower than 0.05 mm inside it could be missed).
    ``(0, 0)`` when delta = 0 is not aligned.  ``max_mm`` caps the scan (default: the
    part's width plus height).

    Examples
    --------
    >>> from gripalign_opt import load_problem, example_design
    >>> lo, hi = offset_window(load_problem("fig11"), example_design("fig12"))
    >>> round(lo, 2), round(hi, 2)
    (-0.81, 0.63)
    """
    lo, hi = window_batch(problem, [design], resolution_deg=resolution_deg, max_mm=max_mm)
    return float(lo[0]), float(hi[0])
