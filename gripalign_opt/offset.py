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

from .accessibility import clearance_B, clearance_B_prime
from .closure import form_closure_minors
from .design import Design
from .geometry import com_position, vertex_functions
from .problem import Problem
from .toppling import pushing_slack, toppling_slacks

__all__ = ["OffsetOutcome", "OUTCOMES", "offset_response", "offset_window", "LATTICE_MM",
           "DEFAULT_RESOLUTION_DEG"]

#: Default theta step (deg) of every check; tests show refining it changes no verdict.
DEFAULT_RESOLUTION_DEG = 0.05
#: Offsets are evaluated on this lattice (mm): windows are exact to it.
LATTICE_MM = 0.005
_COARSE = 10  # scan outward every 10 lattice steps (0.05 mm), then bisect on the lattice

ALIGNED = "aligned"
OUTCOMES = (ALIGNED, "tip below table", "tips over while pushing", "jammed early",
            "over-rotated", "stalls: rolling condition (15) fails",
            "ejected: A passes over the part (16)", "A' leaves e_n",
            "falls away from A (theta_T/theta_E)", "no form closure")
_CODE = {name: i for i, name in enumerate(OUTCOMES)}
_TOPPLE_CODES = np.array([_CODE["ejected: A passes over the part (16)"],
                          _CODE["stalls: rolling condition (15) fails"],
                          _CODE["A' leaves e_n"], _CODE["falls away from A (theta_T/theta_E)"]])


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


def _first(mask: np.ndarray) -> np.ndarray:
    """Index of the first True along the last axis, or the length when none."""
    any_ = mask.any(axis=-1)
    return np.where(any_, np.argmax(mask, axis=-1), mask.shape[-1])


def _response_theta(problem: Problem, resolution_deg: float) -> np.ndarray:
    th_max = min(problem.theta_d + problem.orientation_tolerance + math.radians(0.5),
                 problem.theta_l * (1 - 1e-6))
    return theta_grid(th_max, resolution_deg)


def _topple(problem: Problem, dA: np.ndarray, dAp: np.ndarray, theta: np.ndarray,
            friction: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Toppling phase of N (A, A') pairs: (pushing fails, first failure index, its code)."""
    N, T = dA.size, theta.size
    push_bad = np.asarray(pushing_slack(problem, dAp, friction)) <= 0
    kf = np.full(N, T)
    why = np.full(N, _CODE[ALIGNED])
    chunk = max(1, int(1_500_000 // (T * friction.shape[0])))
    for a in range(0, N, chunk):
        b = min(N, a + chunk)
        th = np.tile(theta, b - a)
        hA, hAp = np.repeat(dA[a:b], T), np.repeat(dAp[a:b], T)
        tr = toppling_slacks(problem, th, hA, hAp, friction)
        sAp = vertex_functions(problem, th)[:, -1] - hAp          # A' stays on e_n
        # theta_T (COM above A') and the worst-case theta_E = theta_C (COM above P;
        # mu_s = 0 is in every friction box): past either the part falls away from A
        sF = com_position(problem, th)[:, 0] - np.maximum(0.0, hAp / np.tan(problem.omega + th))
        # (16) first: a tip above the part also fails (15), for want of a contact edge
        fails = np.stack([_first(v.reshape(b - a, T) <= 0)
                          for v in (tr["s16"], tr["s15"], sAp, sF)])
        kf[a:b] = fails.min(axis=0)
        why[a:b] = _TOPPLE_CODES[fails.argmin(axis=0)]
    return push_bad, kf, why


def _contact(problem: Problem, d_drive: np.ndarray, d_fix: np.ndarray, offset: np.ndarray,
             side: str, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First contact of N fixturing tips: (grid index of the first gap <= 0, angle rad).

    The angle is interpolated linearly between grid points; ``inf`` when no contact.
    """
    N, T = d_drive.size, theta.size
    th = np.tile(theta, N)
    hd, hf, off = np.repeat(d_drive, T), np.repeat(d_fix, T), np.repeat(offset, T)
    f = clearance_B if side == "right" else clearance_B_prime
    gap = f(problem, th, hd, hf, off).reshape(N, T)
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


class _WindowEngine:
    """Offset responses of N designs on the offset lattice, with shared, cached parts."""

    def __init__(self, problem: Problem, H0: np.ndarray, O: np.ndarray, closure_ok: np.ndarray,
                 resolution_deg: float, friction: np.ndarray):
        self.problem, self.fr = problem, friction
        self.H0, self.O, self.closure_ok = H0, O, closure_ok
        self.theta = _response_theta(problem, resolution_deg)
        self.up, self.pair = np.unique(H0[:, :2], axis=0, return_inverse=True)
        ub = np.column_stack([H0[:, 0], H0[:, 2], O[:, 0]])
        self.ub, self.bid = np.unique(ub, axis=0, return_inverse=True)
        ubp = np.column_stack([H0[:, 1], H0[:, 3], O[:, 1]])
        self.ubp, self.bpid = np.unique(ubp, axis=0, return_inverse=True)
        self.pair, self.bid, self.bpid = (a.reshape(-1) for a in (self.pair, self.bid, self.bpid))
        self._pc: dict[tuple[int, int], tuple[bool, int, int]] = {}
        self._bc: dict[tuple[int, int], tuple[int, float]] = {}
        self._bpc: dict[tuple[int, int], tuple[int, float]] = {}

    def _fill(self, cache: dict, ids: np.ndarray, js: np.ndarray, compute) -> None:
        keys = set(zip(ids.tolist(), js.tolist())) - cache.keys()
        if not keys:
            return
        k = np.array(sorted(keys))
        vals = compute(k[:, 0], k[:, 1] * LATTICE_MM)
        for row, key in enumerate(map(tuple, k)):
            cache[key] = tuple(v[row] for v in vals)

    def evaluate(self, rows: np.ndarray, js: np.ndarray):
        """Outcome codes etc. of designs ``rows`` at lattice offsets ``js`` (same shape)."""
        p, th, fr = self.problem, self.theta, self.fr
        pid, bid, bpid = self.pair[rows], self.bid[rows], self.bpid[rows]
        self._fill(self._pc, pid, js, lambda i, d: _topple(p, self.up[i, 0] + d,
                                                            self.up[i, 1] + d, th, fr))
        self._fill(self._bc, bid, js, lambda i, d: _contact(
            p, self.ub[i, 0] + d, self.ub[i, 1] + d, self.ub[i, 2], "right", th))
        self._fill(self._bpc, bpid, js, lambda i, d: _contact(
            p, self.ubp[i, 0] + d, self.ubp[i, 1] + d, self.ubp[i, 2], "left", th))
        pc = np.array([self._pc[(a, j)] for a, j in zip(pid.tolist(), js.tolist())], dtype=float)
        bc = np.array([self._bc[(a, j)] for a, j in zip(bid.tolist(), js.tolist())], dtype=float)
        bpc = np.array([self._bpc[(a, j)] for a, j in zip(bpid.tolist(), js.tolist())], dtype=float)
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
            while alive.size and m * _COARSE <= jmax:
                al = self.aligned(alive, np.full(alive.size, sign * m * _COARSE))
                last[alive[al]] = m * _COARSE
                bad[alive[~al]] = m * _COARSE
                alive = alive[al]
                m += 1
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
            out.append(np.where(ok0, sign * a * LATTICE_MM, 0.0))
        return out[0], out[1]


def _closure_ok(design: Design) -> bool:
    return bool(form_closure_minors(design.wrench()))


def window_batch(problem: Problem, designs: list[Design], *,
                 resolution_deg: float = DEFAULT_RESOLUTION_DEG,
                 friction: np.ndarray | None = None, max_mm: float | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Offset windows of many designs of one problem, sharing work (mm)."""
    fr = problem.friction.grid() if friction is None else np.atleast_2d(friction)
    H0 = np.array([d.arrays()[0] for d in designs])
    O = np.array([d.arrays()[1] for d in designs])
    ok = np.array([_closure_ok(d) for d in designs])
    if max_mm is None:
        max_mm = float(np.ptp(problem.vertices[:, 1]) + np.ptp(problem.vertices[:, 0]))
    return _WindowEngine(problem, H0, O, ok, resolution_deg, fr).windows(max_mm)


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
