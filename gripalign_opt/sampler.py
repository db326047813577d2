"""The paper's exhaustive sampler (Sec. VII): the baseline and an oracle.

Sampling convention (comparable across runs): at theta_d an edge of length L carries k
interior points ``w_m = eps + (L - 2 eps)(m + 1)/(k + 1)``, ``m = 0..k-1``; A' is sampled
on e_n, A and B on the edges visible at theta_d, B' on the invisible ones.  A tip's height
is its sample point's height at theta_d.  Stages, as in the paper: toppling pairs
(d_A', d_A) -> accessible fixturing tips for each -> form closure of each four-contact
set.  Every solution is then judged by the one judge (the array form of
:func:`certify_many`, in blocks of bounded size) and ranked by offset-window half-width,
then ``margin_mm``, then ``closure_margin``; designs and certificates are built only when
a user touches them (:class:`RankedDesigns`).

Two implementations share the condition functions of the certificate: a plain-loop
reference that follows the paper's steps one candidate at a time
(``implementation="naive"``) and the vectorised one (default).
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass
from collections.abc import Sequence
from typing import Any, Callable

import numpy as np

from .certificate import (DEFAULT_RESOLUTION_DEG, _access_conditions,
                          _closure_columns, _grasp_arrays, _heights_offsets, _judge,
                          _lift_columns, _pair_conditions, _PAIR_CONDITIONS, _Verdicts,
                          _wrench_columns)
from ._progress import progress_bar
from ._threads import default_workers, thread_map
from .closure import LIFT_TOL
from .offset import LATTICE_MM, theta_grid
from .design import Contact, Design
from .errors import GripAlignError
from .geometry import chord, rotated_vertices, theta_T, vertex_functions, visible_edges
from .problem import Problem
from .toppling import pushing_slack, rolling_bounds, theta_E
from .wedge import wedge_slacks_grid

__all__ = ["SamplerStats", "SampleResult", "RankedDesigns", "sample_points", "sample_designs"]

STAGES = ("toppling pairs", "accessible B", "accessible B'", "form closure")


@dataclass(frozen=True)
class SamplerStats:
    """How many candidates reached each stage, so a user sees where designs die."""

    k: int
    candidates: dict[str, int]
    pairs_tested: int
    pairs_feasible: int
    B_accessible: int
    B_prime_accessible: int
    closure_checks: int
    solutions: int
    emptied_at: str | None
    time_s: float
    interrupted: bool = False

    def to_dict(self) -> dict[str, Any]:
        return {"k": self.k, "candidates": dict(self.candidates),
                "pairs_tested": self.pairs_tested, "pairs_feasible": self.pairs_feasible,
                "B_accessible": self.B_accessible, "B_prime_accessible": self.B_prime_accessible,
                "closure_checks": self.closure_checks, "solutions": self.solutions,
                "emptied_at": self.emptied_at, "time_s": round(self.time_s, 4),
                "interrupted": self.interrupted}


@dataclass(frozen=True, eq=False)
class SampleResult:
    """Solutions of the sampler, ranked; each design carries its certificate.

    Attributes
    ----------
    status : str
        ``"solved"``, ``"no solution"`` or ``"interrupted"`` (Ctrl-C: what was found).
    success : bool
        At least one certified solution.
    designs : RankedDesigns
        All solutions, best first (ranked by half-width, margin_mm, closure_margin): a
        read-only sequence of Design whose items are built on access.
    stats : SamplerStats
    message : str
        A sentence for the user (which stage emptied the set, when none is found).
    """

    problem: Problem
    status: str
    success: bool
    designs: "RankedDesigns"
    stats: SamplerStats
    implementation: str
    message: str = ""

    @property
    def best(self) -> Design | None:
        return self.designs[0] if self.designs else None

    def to_dict(self) -> dict[str, Any]:
        return {"status": self.status, "success": self.success, "message": self.message,
                "implementation": self.implementation, "stats": self.stats.to_dict(),
                "designs": [d.to_dict() for d in self.designs[:]]}


@dataclass(frozen=True)
class _Points:
    """Sample points at theta_d: role candidates as arrays (x, z, edge0, w)."""

    x: np.ndarray
    z: np.ndarray
    edge: np.ndarray
    w: np.ndarray

    def __len__(self) -> int:
        return self.x.size

    def contact(self, i: int) -> Contact:
        return Contact(float(self.x[i]), float(self.z[i]), int(self.edge[i]) + 1, float(self.w[i]))


def sample_points(problem: Problem, k: int) -> dict[str, _Points]:
    """The sample points of each role at theta_d (the convention in the module docstring)."""
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
        raise GripAlignError(f"k: must be a whole number >= 1, got {k!r}")
    V = rotated_vertices(problem, problem.theta_d)[0]
    ev = np.roll(V, -1, axis=0) - V
    L, eps = problem.lengths, problem.clearance
    vis = visible_edges(problem, problem.theta_d)[0]
    m = np.arange(k)

    def on(edges: list[int]) -> _Points:
        E = np.repeat(np.array(edges, dtype=int), k)
        w = eps + (L[E] - 2 * eps) * (np.tile(m, len(edges)) + 1) / (k + 1)
        P = V[E] + (w / L[E])[:, None] * ev[E]
        return _Points(P[:, 0], P[:, 1], E, w)

    right = [i for i in range(problem.n) if vis[i]]
    left = [i for i in range(problem.n) if not vis[i]]
    return {"A": on(right), "A_prime": on([problem.n - 1]), "B": on(right), "B_prime": on(left)}


def _design(problem: Problem, pts: dict[str, _Points], iA: int, iAp: int, iB: int, iBp: int,
            method: str) -> Design:
    tips = {"A": pts["A"].contact(iA), "A_prime": pts["A_prime"].contact(iAp),
            "B": pts["B"].contact(iB), "B_prime": pts["B_prime"].contact(iBp)}
    return Design(problem, tips, method)


def _pair_ok(pc: dict, n: int) -> np.ndarray:
    ok = np.ones(n, dtype=bool)
    for name in _PAIR_CONDITIONS:
        ok &= pc[name][0] > 0
    return ok


def _fast(problem: Problem, pts: dict[str, _Points], theta: np.ndarray, fr: np.ndarray,
          progress: Callable[[int], None] | None, workers: int = 1):
    """The stages vectorised: all (A', A) pairs at once, the accessibility of every B and
    B' for the A and A' that appear in a feasible pair, then form closure of every
    (pair, B, B') combination, in blocks on ``workers`` threads.  Returns the solutions as
    an (S, 4) index array, the stage counts and what the judge can reuse
    (:class:`_SearchMemo`)."""
    A, Ap, B, Bp = pts["A"], pts["A_prime"], pts["B"], pts["B_prime"]
    iAp, iA = (g.ravel() for g in np.meshgrid(np.arange(len(Ap)), np.arange(len(A)), indexing="ij"))
    pos = (A.z[iA] > 0) & (Ap.z[iAp] > 0)
    pc = _pair_conditions(problem, A.z[iA], Ap.z[iAp], theta, fr, screen=True, workers=workers)
    feas = _pair_ok(pc, iA.size) & pos
    if progress:
        progress(1)
    pairs = np.flatnonzero(feas)
    uA = np.unique(iA[pairs])
    uAp = np.unique(iAp[pairs])
    # accessible B for each A that appears in a feasible pair (likewise B' for A')
    gA, gB = (g.ravel() for g in np.meshgrid(uA, np.arange(len(B)), indexing="ij"))
    condB = _access_conditions(problem, A.z[gA], B.z[gB], B.x[gB] - A.x[gA], "right", theta,
                               workers=workers)
    okB = (condB[0] > 0) & (B.z[gB] > 0)
    okB = okB.reshape(uA.size, len(B))
    accB = {int(a): np.flatnonzero(okB[r]) for r, a in enumerate(uA)}
    gAp, gBp = (g.ravel() for g in np.meshgrid(uAp, np.arange(len(Bp)), indexing="ij"))
    condBp = _access_conditions(problem, Ap.z[gAp], Bp.z[gBp], Bp.x[gBp] - Ap.x[gAp], "left",
                                theta, workers=workers)
    okBp = (condBp[0] > 0) & (Bp.z[gBp] > 0)
    okBp = okBp.reshape(uAp.size, len(Bp))
    accBp = {int(a): np.flatnonzero(okBp[r]) for r, a in enumerate(uAp)}
    if progress:
        progress(1)
    # form closure: the wrench column of every sample point once, then every combination
    # of a feasible pair with its accessible B and B' in one call (the judge's arithmetic,
    # element by element)
    cols = {r: _wrench_columns(problem, np.column_stack([P.x, P.z]), P.edge)
            for r, P in pts.items()}
    # every (pair, B, B') combination as flat index arrays, B outer and B' inner per pair,
    # in blocks of consecutive pairs (bounded temporaries; the blocks run on threads)
    blocks: list[list] = [[]]
    size = nB = nBp = 0
    for p in pairs:
        a, ap = int(iA[p]), int(iAp[p])
        bs, bps = accB[a], accBp[ap]
        nB += bs.size
        nBp += bps.size
        if bs.size and bps.size:
            if size >= _CLOSURE_BLOCK:
                blocks.append([])
                size = 0
            blocks[-1].append((a, ap, bs, bps))
            size += bs.size * bps.size

    def closes(block: list) -> tuple[np.ndarray, np.ndarray]:
        ca, cap, cb, cbp = (np.concatenate(c) for c in zip(*(
            (np.full(bs.size * bps.size, a), np.full(bs.size * bps.size, ap),
             np.repeat(bs, bps.size), np.tile(bps, bs.size)) for a, ap, bs, bps in block)))
        four = [tuple(c[i] for c in cols[r]) for r, i in
                (("A", ca), ("A_prime", cap), ("B", cb), ("B_prime", cbp))]
        ok, margin = _closure_columns(*four)
        lift = _lift_columns(*four, problem.jaw_force_weights, ok)
        ok &= lift > LIFT_TOL
        return np.column_stack([ca, cap, cb, cbp])[ok].astype(np.int32), margin[ok], lift[ok]

    blocks = [b for b in blocks if b]
    checks = sum(bs.size * bps.size for b in blocks for _, _, bs, bps in b)
    found = thread_map(closes, blocks, workers)
    out = np.concatenate([f[0] for f in found]) if found else np.zeros((0, 4), dtype=np.int32)
    closure_margin = np.concatenate([f[1] for f in found]) if found else np.zeros(0)
    lift = np.concatenate([f[2] for f in found]) if found else np.zeros(0)
    if progress:
        progress(1)
    memo = _SearchMemo(theta, fr, len(A), pc, _positions(uA, len(A)), len(B), condB,
                       _positions(uAp, len(Ap)), len(Bp), condBp, out, closure_margin, lift)
    return out, iA.size, int(feas.sum()), int(nB), int(nBp), int(checks), memo


def _positions(rows: np.ndarray, n: int) -> np.ndarray:
    """Position of each of ``n`` sample points in ``rows`` (-1 where absent)."""
    pos = np.full(n, -1, dtype=np.int64)
    pos[rows] = np.arange(rows.size)
    return pos


@dataclass(frozen=True, eq=False)
class _SearchMemo:
    """The conditions the fast search evaluated, for the judge: the pair conditions of
    every (A', A) pair (pair index ``ap * n_A + a``) and the accessibility of every B (B')
    tried with an A (A') of a feasible pair, and the form-closure margins and lift forces
    of the solutions ``sols`` (in their order).  They are the outputs of the judge's own functions on the
    judge's grid (the closure test element by element), so the judge takes them instead
    of evaluating them again (:func:`~gripalign_opt.certificate._judge`'s ``known``)."""

    theta: np.ndarray
    friction: np.ndarray
    n_A: int
    pc: dict
    pos_A: np.ndarray
    n_B: int
    acc_B: tuple
    pos_A_prime: np.ndarray
    n_B_prime: int
    acc_B_prime: tuple
    sols: np.ndarray
    closure_margin: np.ndarray
    lift: np.ndarray

    def known(self, sols: np.ndarray, theta: np.ndarray, friction: np.ndarray,
              start: int | None = None) -> dict | None:
        """``known`` for the judge on solutions ``sols`` (S, 4); None if the grid or the
        friction values differ from the search's.  ``start``: where ``sols`` begins in
        the search's solutions, if it is a run of them (their closure is known then)."""
        if not (np.array_equal(theta, self.theta) and np.array_equal(friction, self.friction)):
            return None
        a, ap, b, bp = (sols[:, j].astype(np.int64) for j in range(4))
        out = {"pair": (ap * self.n_A + a, self.pc),
               "B": (self.pos_A[a] * self.n_B + b, self.acc_B),
               "B_prime": (self.pos_A_prime[ap] * self.n_B_prime + bp, self.acc_B_prime)}
        n = sols.shape[0]
        if start is not None and np.array_equal(self.sols[start:start + n], sols):
            out["closure"] = (np.ones(n, dtype=bool), self.closure_margin[start:start + n])
            out["lift"] = self.lift[start:start + n]
        return out


class _TopplingFunction:
    """The paper's toppling function for one A' height (Sec. VII, "for each d_A', we
    construct the corresponding toppling function"): everything that depends on d_A'
    alone, computed once, then asked about each toppling-tip height in turn.

    Holds the A'-only conditions (pushing phase, theta_T, theta_E, A' on e_n) and the
    worst-case rolling bounds ``H_i*`` on every edge and angle (the direct formula,
    :func:`~gripalign_opt.toppling.rolling_bounds`).
    """

    def __init__(self, problem: Problem, d_A_prime: float, theta: np.ndarray, fr: np.ndarray):
        td = problem.theta_d
        self.problem, self.theta, self.d, self.fr = problem, theta, float(d_A_prime), fr
        Vn = vertex_functions(problem, theta)
        self.ok = bool(self.d > 0 and pushing_slack(problem, self.d, fr) > 0
                       and theta_T(problem, self.d) - td > 0
                       and theta_E(problem, self.d, fr) - td > 0
                       and np.min(Vn[:, -1] - self.d) > 0)
        self.top = Vn.max(axis=1)
        if self.ok:
            rb = rolling_bounds(problem, theta, np.full(theta.size, self.d), fr)
            self.lo, self.hi = rb.lo, rb.hi

    def admits(self, d_A: float) -> bool:
        """Conditions (15), (16) and (15w) for a toppling tip at ``d_A`` (mm), with this A'."""
        if not (self.ok and d_A > 0):
            return False
        rows = np.arange(self.theta.size)
        e = chord(self.problem, self.theta, d_A).edge_right
        ee = np.maximum(e, 0)
        s15 = np.where(e >= 0, np.minimum(d_A - self.lo[rows, ee], self.hi[rows, ee] - d_A),
                       -np.inf)
        if not (np.min(s15) > 0 and np.min(self.top - d_A) > 0):
            return False
        # (15w): no wedged jam of A, A', P (depends on the pair only, like (15))
        sw = wedge_slacks_grid(self.problem, self.theta, np.array([float(d_A)]),
                               np.array([self.d]), self.fr)
        return bool(np.min(sw) > 0)


def _fixture_ok(problem, drive, fix, i, j, side, theta) -> bool:
    one = np.ones(1)
    return bool(fix.z[j] > 0 and _access_conditions(
        problem, drive.z[i] * one, fix.z[j] * one, (fix.x[j] - drive.x[i]) * one, side,
        theta)[0][0] > 0)


def _closes(problem, pts, a, ap, b, bp) -> bool:
    A, Ap, B, Bp = pts["A"], pts["A_prime"], pts["B"], pts["B_prime"]
    P = np.array([[[A.x[a], A.z[a]], [Ap.x[ap], Ap.z[ap]], [B.x[b], B.z[b]], [Bp.x[bp], Bp.z[bp]]]])
    E = np.array([[A.edge[a], Ap.edge[ap], B.edge[b], Bp.edge[bp]]])
    ok, _, lift = _grasp_arrays(problem, P, E)
    return bool(ok[0] and lift[0] > LIFT_TOL)


def _candidate_ok(problem: Problem, pts: dict[str, _Points], a: int, ap: int, b: int, bp: int,
                  theta: np.ndarray, fr: np.ndarray,
                  top: _TopplingFunction | None = None) -> bool:
    """The sampler's verdict on one sampled four-tip candidate (the naive stages).  ``top``:
    the toppling function of A' ``ap`` on ``theta``, ``fr``, when the caller has it."""
    if top is None:
        top = _TopplingFunction(problem, pts["A_prime"].z[ap], theta, fr)
    return (top.admits(pts["A"].z[a])
            and _fixture_ok(problem, pts["A"], pts["B"], a, b, "right", theta)
            and _fixture_ok(problem, pts["A_prime"], pts["B_prime"], ap, bp, "left", theta)
            and _closes(problem, pts, a, ap, b, bp))


def _naive(problem: Problem, pts: dict[str, _Points], theta: np.ndarray, fr: np.ndarray,
           progress: Callable[[int], None] | None):
    """The paper's steps with plain loops (the reference): for each A' its toppling
    function, then each A against it; for each feasible pair each B and each B' by the
    exact accessibility test; then each (B, B') by the signed minors."""
    A, Ap, B, Bp = pts["A"], pts["A_prime"], pts["B"], pts["B_prime"]
    sols = []
    tested = feasible = nB = nBp = checks = 0
    for ap in range(len(Ap)):
        top = _TopplingFunction(problem, Ap.z[ap], theta, fr)
        for a in range(len(A)):
            tested += 1
            if not top.admits(A.z[a]):
                continue
            feasible += 1
            bs = [b for b in range(len(B)) if _fixture_ok(problem, A, B, a, b, "right", theta)]
            bps = [b for b in range(len(Bp))
                   if _fixture_ok(problem, Ap, Bp, ap, b, "left", theta)]
            nB += len(bs)
            nBp += len(bps)
            for b, bp in itertools.product(bs, bps):
                checks += 1
                if _closes(problem, pts, a, ap, b, bp):
                    sols.append((a, ap, b, bp))
        if progress:
            progress(0)
    return sols, tested, feasible, nB, nBp, checks, None


_JUDGE_CHUNK = 200_000  # designs per block of the judge: bounds the memory of a run
_CLOSURE_BLOCK = 500_000  # (pair, B, B') combinations per block of the search's closure test
_FILL_BLOCK = 512       # designs whose full windows one batch finds when iterating


def _judge_solutions(problem: Problem, pts: dict[str, _Points], sols: np.ndarray, *,
                     window: bool, resolution_deg: float, friction: np.ndarray,
                     bar=None, memo: _SearchMemo | None = None, workers: int = 1
                     ) -> list[_Verdicts]:
    """The one judge on every sampled solution, in blocks: the certificate's conditions
    (:func:`~gripalign_opt.certificate._judge`, what :func:`certify_many` runs) and, with
    ``window``, the offset windows.  ``memo``: the conditions the search evaluated
    already; ``workers``: threads that judge the blocks and find the windows.  Returns
    one :class:`_Verdicts` per block."""
    theta = theta_grid(problem.theta_d, resolution_deg)

    def judge(a: int) -> _Verdicts:
        block = sols[a:a + _JUDGE_CHUNK]
        P, E, W = _solution_arrays(pts, block)
        known = memo.known(block, theta, friction, a) if memo is not None else None
        v = _judge(problem, P, E, W, resolution_deg=resolution_deg, friction=friction,
                   known=known)
        if bar:
            bar.update(block.shape[0])
        return v

    out = thread_map(judge, range(0, sols.shape[0], _JUDGE_CHUNK), workers)
    if window:  # ranking needs the half-widths; full windows are found on access
        _Verdicts.add_half_widths(out, friction, progress=bar.update if bar else None,
                                  workers=workers)
    return out


def _solution_arrays(pts: dict[str, _Points], sols: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Contact points (S, 4, 2), 0-based edges (S, 4) and distances (S, 4) of solutions."""
    S = sols.shape[0]
    P = np.empty((S, 4, 2))
    E = np.empty((S, 4), dtype=np.int64)
    W = np.empty((S, 4))
    for k, r in enumerate(("A", "A_prime", "B", "B_prime")):
        idx = sols[:, k]
        P[:, k, 0], P[:, k, 1] = pts[r].x[idx], pts[r].z[idx]
        E[:, k], W[:, k] = pts[r].edge[idx], pts[r].w[idx]
    return P, E, W


class RankedDesigns(Sequence):
    """The sampler's solutions, best first, as a read-only sequence of :class:`Design`.

    A design (with its certificate) is built when it is accessed, so a run with millions
    of solutions holds index arrays and the judge's arrays, not millions of objects.
    ``half_width_mm``, ``margin_mm`` and ``closure_margin`` are the ranking figures as
    arrays in rank order (``half_width_mm`` NaN when the run was not ranked by window).
    A ranked run holds the half-widths only; a design's full window is found when it is
    accessed (slices and iteration find them in batches).
    """

    def __init__(self, problem: Problem, pts: dict[str, _Points], sols: np.ndarray,
                 verdicts: list[_Verdicts], order: np.ndarray, method: str):
        self._problem, self._pts, self._sols = problem, pts, sols
        self._verdicts, self._order, self._method = verdicts, order, method
        self._starts = np.cumsum([0] + [len(v) for v in verdicts])

        def cat(f):
            arrs = [f(v) for v in verdicts]
            return (np.concatenate(arrs) if arrs else np.zeros(0))[order]
        self.half_width_mm = cat(lambda v: v.half_width())
        self.margin_mm = cat(lambda v: v.margin_mm)
        self.closure_margin = cat(lambda v: v.closure_margin)

    def __len__(self) -> int:
        return int(self._order.size)

    def __getitem__(self, i):
        if isinstance(i, slice):
            idx = range(*i.indices(len(self)))
            self._fill(idx)
            return tuple(self[j] for j in idx)
        n = len(self)
        i = int(i)
        if i < 0:
            i += n
        if not 0 <= i < n:
            raise IndexError("design index out of range")
        g = int(self._order[i])
        c = int(np.searchsorted(self._starts, g, side="right") - 1)
        a, ap, b, bp = (int(v) for v in self._sols[g])
        d = _design(self._problem, self._pts, a, ap, b, bp, self._method)
        return d.with_certificate(self._verdicts[c].certificate(g - int(self._starts[c])))

    def __iter__(self):
        for a in range(0, len(self), _FILL_BLOCK):
            yield from self[a:a + _FILL_BLOCK]

    def _fill(self, ranks: Sequence[int]) -> None:
        """Full offset windows of the designs at these ranks, one batch per block (a
        ranked run holds only half-widths until a design is accessed)."""
        g = self._order[np.asarray(list(ranks), dtype=int)]
        c = np.searchsorted(self._starts, g, side="right") - 1
        for b in np.unique(c):
            self._verdicts[b].fill_windows(g[c == b] - self._starts[b])

    def __eq__(self, other: object) -> bool:
        if isinstance(other, (tuple, list)) and not other:
            return len(self) == 0
        return self is other

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"<{len(self)} ranked designs>"

    def tip_indices(self) -> np.ndarray:
        """(S, 4) sample-point indices of the solutions in rank order (roles A, A', B, B')."""
        return self._sols[self._order]

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """Heights ``(d_A, d_A', d_B, d_B')`` (S, 4) and jaw offsets ``(x_AB, x_A'B')``
        (S, 2) of the solutions in rank order (mm), as :meth:`Design.arrays` gives them,
        without building the designs."""
        return _heights_offsets(_solution_arrays(self._pts, self.tip_indices())[0])


_EMPTY = np.zeros((0, 4), dtype=np.int32)


def _rank_order(half_width_mm: np.ndarray, margin_mm: np.ndarray, closure_margin: np.ndarray
                ) -> np.ndarray:
    """Indices best first by DESIGN.md's ranking (half-width, then ``margin_mm``, then
    ``closure_margin``, all descending; ties keep their order).

    ``np.lexsort`` as stable sorts key by key; the half-widths, which lie on the offset
    lattice, are sorted by their lattice index where it fits 16 bits (a radix sort).
    """
    order = np.argsort(-closure_margin, kind="stable")
    order = order[np.argsort(-margin_mm[order], kind="stable")]
    key = -half_width_mm
    with np.errstate(invalid="ignore"):
        code = np.rint(half_width_mm / LATTICE_MM)
        if code.size and np.all((code >= 0) & (code < 2 ** 15)) and \
                np.array_equal(np.round(code * LATTICE_MM, 9), half_width_mm):
            key = (-code).astype(np.int16)   # the same order: one index per half-width
    return order[np.argsort(key[order], kind="stable")]


def sample_designs(problem: Problem, k: int = 10, *, implementation: str = "fast",
                   rank: bool = True, resolution_deg: float = DEFAULT_RESOLUTION_DEG,
                   progress: bool | None = None, workers: int | None = None) -> SampleResult:
    """The paper's exhaustive sampler: every sampled four-tip combination that works.

    Parameters
    ----------
    problem : Problem
    k : int
        Sample points per edge.
    implementation : {"fast", "naive"}
        Vectorised (default) or the plain-loop reference; both give the same solutions.
    rank : bool
        Certify every solution with its offset window and rank by it (else certify
        without the window and rank by margin_mm).
    resolution_deg : float
        Theta step of the checks (deg).
    progress : bool, optional
        Show a progress bar (tqdm); default: when stderr is a terminal.
    workers : int, optional
        Threads for the search's form-closure test, the certificate's blocks and the
        ranking by window (one engine, its caches shared, each thread a share of the
        designs); default: the usable cores, at most 4.  The result is the same for any
        number.  Rankings of fewer than 40 000 solutions use one thread.

    Returns
    -------
    SampleResult
        ``designs`` is a :class:`RankedDesigns` sequence (designs built on access).
        Ctrl-C stops the run cleanly; the result then holds what was certified so far
        (``status == "interrupted"``).

    Examples
    --------
    >>> from gripalign_opt import load_problem
    >>> res = sample_designs(load_problem("fig11"), k=3, rank=False, progress=False)
    >>> res.success, res.best.certificate.valid
    (True, True)
    """
    if implementation not in ("fast", "naive"):
        raise GripAlignError(f"implementation: must be 'fast' or 'naive', got {implementation!r}")
    if not resolution_deg > 0:
        raise GripAlignError(f"resolution_deg: must be > 0, got {resolution_deg}")
    if workers is None:
        workers = default_workers()
    elif isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise GripAlignError(f"workers: must be a positive integer, got {workers!r}")
    workers = int(workers)
    t0 = time.perf_counter()
    pts = sample_points(problem, k)
    theta = theta_grid(problem.theta_d, resolution_deg)
    fr = problem.friction.grid()
    bar = progress_bar(progress, total=3 if implementation == "fast" else len(pts["A_prime"]),
                       desc=f"sampling k={k}")
    interrupted = False
    try:
        tick = (lambda _: bar.update(1)) if bar else None
        if implementation == "fast":
            found = _fast(problem, pts, theta, fr, tick, workers=workers)
        else:
            found = _naive(problem, pts, theta, fr, tick)
        sols, tested, feas, nB, nBp, checks, memo = found
    except KeyboardInterrupt:
        interrupted = True
        sols, tested, feas, nB, nBp, checks, memo = _EMPTY, 0, 0, 0, 0, 0, None
    finally:
        if bar:
            bar.close()
    sols = np.asarray(sols, dtype=np.int32).reshape(-1, 4)
    method = f"sample k={k}"
    verdicts: list[_Verdicts] = []
    # units: one per design certified, two per design ranked (its window's scan and ends)
    bar = progress_bar(progress and sols.shape[0] > 200 if progress is not None else None,
                       total=sols.shape[0] * (3 if rank else 1),
                       desc=f"certifying{' and ranking' if rank else ''} {sols.shape[0]} solutions",
                       unit="design")
    if sols.shape[0] and not interrupted:
        kw = {"resolution_deg": resolution_deg, "friction": fr, "memo": memo}
        try:
            verdicts = _judge_solutions(problem, pts, sols, window=rank, bar=bar,
                                        workers=workers, **kw)
        except KeyboardInterrupt:
            interrupted = True
            verdicts = _judge_solutions(problem, pts, sols, window=False, workers=workers,
                                        **kw)
    if bar:
        bar.close()
    if not verdicts:
        sols = _EMPTY
    valid = np.concatenate([v.valid for v in verdicts]) if verdicts else np.zeros(0, bool)
    if not valid.all():  # the pre-filter and the judge must agree
        raise RuntimeError(f"sampler: {int((~valid).sum())} sampled solutions failed "
                           "certification (a bug: please report it)")

    def cat(f):
        return np.concatenate([f(v) for v in verdicts]) if verdicts else np.zeros(0)
    half = cat(lambda v: v.half_width() if v.half is not None else np.zeros(len(v)))
    order = _rank_order(half, cat(lambda v: v.margin_mm), cat(lambda v: v.closure_margin))
    designs = RankedDesigns(problem, pts, sols, verdicts, order, method)
    n_sol = len(designs)
    counts = [("toppling pairs", feas), ("accessible B", nB), ("accessible B'", nBp),
              ("form closure", n_sol)]
    emptied = None if n_sol else next((name for name, c in counts if c == 0), None)
    stats = SamplerStats(k, {r: len(p) for r, p in pts.items()}, tested, feas, nB, nBp, checks,
                         n_sol, emptied, time.perf_counter() - t0, interrupted)
    if interrupted:
        status, msg = "interrupted", f"interrupted: kept {n_sol} certified solutions"
    elif n_sol:
        status, msg = "solved", f"{n_sol} solutions"
    else:
        status, msg = "no solution", _no_solution_message(emptied, stats)
    return SampleResult(problem, status, bool(n_sol), designs, stats, implementation, msg)


def _no_solution_message(stage: str | None, s: SamplerStats) -> str:
    why = {
        "toppling pairs": f"none of the {s.pairs_tested} (A', A) height pairs topples the part "
                          "to theta_d for every friction value in the bounds",
        "accessible B": "every B tip would be hit by the part before theta_d",
        "accessible B'": "every B' tip would be hit by the part before theta_d",
        "form closure": f"none of the {s.closure_checks} four-tip sets gives form closure "
                        "that holds the lifted part at the jaw force",
    }
    return "no solution: " + why.get(stage, "no candidate survived")
