"""The paper's exhaustive sampler (Sec. VII): the baseline and an oracle.

Sampling convention (comparable across runs): at theta_d an edge of length L carries k
interior points ``w_m = eps + (L - 2 eps)(m + 1)/(k + 1)``, ``m = 0..k-1``; A' is sampled
on e_n, A and B on the edges visible at theta_d, B' on the invisible ones.  A tip's height
is its sample point's height at theta_d.  Stages, as in the paper: toppling pairs
(d_A', d_A) -> accessible fixturing tips for each -> form closure of each four-contact
set.  Every solution is then judged by :func:`certify_many` (the one judge) and ranked by
offset-window half-width, then ``margin_mm``, then ``closure_margin``.

Two implementations share the condition functions of the certificate: a plain-loop
reference that follows the paper's steps one candidate at a time
(``implementation="naive"``) and the vectorised one (default).
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from .certificate import (DEFAULT_RESOLUTION_DEG, Certificate, _access_conditions,
                          _closure_arrays, _pair_conditions, _PAIR_CONDITIONS,
                          certify_many)
from .offset import theta_grid
from .design import Contact, Design
from .errors import GripAlignError
from .geometry import rotated_vertices, visible_edges
from .problem import Problem

__all__ = ["SamplerStats", "SampleResult", "sample_points", "sample_designs"]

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
    designs : tuple of Design
        All solutions, best first (ranked by half-width, margin_mm, closure_margin).
    stats : SamplerStats
    message : str
        A sentence for the user (which stage emptied the set, when none is found).
    """

    problem: Problem
    status: str
    success: bool
    designs: tuple[Design, ...]
    stats: SamplerStats
    implementation: str
    message: str = ""

    @property
    def best(self) -> Design | None:
        return self.designs[0] if self.designs else None

    def to_dict(self) -> dict[str, Any]:
        return {"status": self.status, "success": self.success, "message": self.message,
                "implementation": self.implementation, "stats": self.stats.to_dict(),
                "designs": [d.to_dict() for d in self.designs]}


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
          progress: Callable[[int], None] | None):
    A, Ap, B, Bp = pts["A"], pts["A_prime"], pts["B"], pts["B_prime"]
    iAp, iA = (g.ravel() for g in np.meshgrid(np.arange(len(Ap)), np.arange(len(A)), indexing="ij"))
    pos = (A.z[iA] > 0) & (Ap.z[iAp] > 0)
    pc = _pair_conditions(problem, A.z[iA], Ap.z[iAp], theta, fr)
    feas = _pair_ok(pc, iA.size) & pos
    if progress:
        progress(1)
    pairs = np.flatnonzero(feas)
    uA = np.unique(iA[pairs])
    uAp = np.unique(iAp[pairs])
    # accessible B for each A that appears in a feasible pair
    gA, gB = (g.ravel() for g in np.meshgrid(uA, np.arange(len(B)), indexing="ij"))
    okB = (_access_conditions(problem, A.z[gA], B.z[gB], B.x[gB] - A.x[gA], "right", theta)[0] > 0) \
        & (B.z[gB] > 0)
    accB = {a: gB[(gA == a) & okB] for a in uA}
    gAp, gBp = (g.ravel() for g in np.meshgrid(uAp, np.arange(len(Bp)), indexing="ij"))
    okBp = (_access_conditions(problem, Ap.z[gAp], Bp.z[gBp], Bp.x[gBp] - Ap.x[gAp], "left",
                               theta)[0] > 0) & (Bp.z[gBp] > 0)
    accBp = {a: gBp[(gAp == a) & okBp] for a in uAp}
    if progress:
        progress(1)
    # form closure of every (pair, B, B') combination
    sols = []
    checks = 0
    for p in pairs:
        a, ap = iA[p], iAp[p]
        bs, bps = accB[a], accBp[ap]
        if not bs.size or not bps.size:
            continue
        bb, bbp = (g.ravel() for g in np.meshgrid(bs, bps, indexing="ij"))
        n = bb.size
        checks += n
        P = np.stack([np.broadcast_to([A.x[a], A.z[a]], (n, 2)),
                      np.broadcast_to([Ap.x[ap], Ap.z[ap]], (n, 2)),
                      np.column_stack([B.x[bb], B.z[bb]]),
                      np.column_stack([Bp.x[bbp], Bp.z[bbp]])], axis=1)
        E = np.column_stack([np.full(n, A.edge[a]), np.full(n, Ap.edge[ap]), B.edge[bb], Bp.edge[bbp]])
        ok, _ = _closure_arrays(problem, P, E)
        for j in np.flatnonzero(ok):
            sols.append((int(a), int(ap), int(bb[j]), int(bbp[j])))
    if progress:
        progress(1)
    nB = int(sum(accB[iA[p]].size for p in pairs))
    nBp = int(sum(accBp[iAp[p]].size for p in pairs))
    return sols, iA.size, int(feas.sum()), nB, nBp, checks


def _pair_feasible(problem, A, Ap, a, ap, theta, fr) -> bool:
    one = np.ones(1)
    if not (A.z[a] > 0 and Ap.z[ap] > 0):
        return False
    return bool(_pair_ok(_pair_conditions(problem, A.z[a] * one, Ap.z[ap] * one, theta, fr), 1)[0])


def _fixture_ok(problem, drive, fix, i, j, side, theta) -> bool:
    one = np.ones(1)
    return bool(fix.z[j] > 0 and _access_conditions(
        problem, drive.z[i] * one, fix.z[j] * one, (fix.x[j] - drive.x[i]) * one, side,
        theta)[0][0] > 0)


def _closes(problem, pts, a, ap, b, bp) -> bool:
    A, Ap, B, Bp = pts["A"], pts["A_prime"], pts["B"], pts["B_prime"]
    P = np.array([[[A.x[a], A.z[a]], [Ap.x[ap], Ap.z[ap]], [B.x[b], B.z[b]], [Bp.x[bp], Bp.z[bp]]]])
    E = np.array([[A.edge[a], Ap.edge[ap], B.edge[b], Bp.edge[bp]]])
    return bool(_closure_arrays(problem, P, E)[0][0])


def _candidate_ok(problem: Problem, pts: dict[str, _Points], a: int, ap: int, b: int, bp: int,
                  theta: np.ndarray, fr: np.ndarray) -> bool:
    """The sampler's verdict on one sampled four-tip candidate (the naive stages)."""
    return (_pair_feasible(problem, pts["A"], pts["A_prime"], a, ap, theta, fr)
            and _fixture_ok(problem, pts["A"], pts["B"], a, b, "right", theta)
            and _fixture_ok(problem, pts["A_prime"], pts["B_prime"], ap, bp, "left", theta)
            and _closes(problem, pts, a, ap, b, bp))


def _naive(problem: Problem, pts: dict[str, _Points], theta: np.ndarray, fr: np.ndarray,
           progress: Callable[[int], None] | None):
    """The paper's steps with plain loops, one candidate at a time (the reference)."""
    A, Ap, B, Bp = pts["A"], pts["A_prime"], pts["B"], pts["B_prime"]
    sols = []
    tested = feasible = nB = nBp = checks = 0
    for ap in range(len(Ap)):
        for a in range(len(A)):
            tested += 1
            if not _pair_feasible(problem, A, Ap, a, ap, theta, fr):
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
    return sols, tested, feasible, nB, nBp, checks


def sample_designs(problem: Problem, k: int = 10, *, implementation: str = "fast",
                   rank: bool = True, resolution_deg: float = DEFAULT_RESOLUTION_DEG,
                   progress: bool | None = None) -> SampleResult:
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

    Returns
    -------
    SampleResult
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
    t0 = time.perf_counter()
    pts = sample_points(problem, k)
    theta = theta_grid(problem.theta_d, resolution_deg)
    fr = problem.friction.grid()
    bar = _bar(progress, total=3 if implementation == "fast" else len(pts["A_prime"]),
               desc=f"sampling k={k}")
    interrupted = False
    try:
        fn = _fast if implementation == "fast" else _naive
        sols, tested, feas, nB, nBp, checks = fn(problem, pts, theta, fr,
                                                  (lambda _: bar.update(1)) if bar else None)
    except KeyboardInterrupt:
        interrupted = True
        sols, tested, feas, nB, nBp, checks = [], 0, 0, 0, 0, 0
    finally:
        if bar:
            bar.close()
    method = f"sample k={k}"
    designs = [_design(problem, pts, a, ap, b, bp, method) for a, ap, b, bp in sols]
    certs: list[Certificate] = []
    bar = _bar(progress and len(designs) > 200 if progress is not None else None, total=1,
               desc=f"certifying and ranking {len(designs)} solutions")
    if designs and not interrupted:
        try:
            certs = certify_many(problem, designs, resolution_deg=resolution_deg, window=rank)
        except KeyboardInterrupt:
            interrupted = True
            certs = certify_many(problem, designs, resolution_deg=resolution_deg, window=False)
    if bar:
        bar.update(1)
        bar.close()
    judged = [d.with_certificate(c) for d, c in zip(designs, certs) if c.valid]
    if len(judged) != len(certs):  # the pre-filter and the judge must agree
        raise RuntimeError(f"sampler: {len(certs) - len(judged)} sampled solutions failed "
                           "certification (a bug: please report it)")
    judged.sort(key=lambda d: (-_half(d.certificate), -d.certificate.margin_mm,
                               -d.certificate.closure_margin))
    counts = [("toppling pairs", feas), ("accessible B", nB), ("accessible B'", nBp),
              ("form closure", len(judged))]
    emptied = None if judged else next((name for name, c in counts if c == 0), None)
    stats = SamplerStats(k, {r: len(p) for r, p in pts.items()}, tested, feas, nB, nBp, checks,
                         len(judged), emptied, time.perf_counter() - t0, interrupted)
    if interrupted:
        status, msg = "interrupted", f"interrupted: kept {len(judged)} certified solutions"
    elif judged:
        status, msg = "solved", f"{len(judged)} solutions"
    else:
        status, msg = "no solution", _no_solution_message(emptied, stats)
    return SampleResult(problem, status, bool(judged), tuple(judged), stats, implementation, msg)


def _half(c: Certificate) -> float:
    return c.half_width_mm if c.offset_window_mm is not None else 0.0


def _no_solution_message(stage: str | None, s: SamplerStats) -> str:
    why = {
        "toppling pairs": f"none of the {s.pairs_tested} (A', A) height pairs topples the part "
                          "to theta_d for every friction value in the bounds",
        "accessible B": "every B tip would be hit by the part before theta_d",
        "accessible B'": "every B' tip would be hit by the part before theta_d",
        "form closure": f"none of the {s.closure_checks} four-tip sets gives form closure",
    }
    return "no solution: " + why.get(stage, "no candidate survived")


def _bar(progress: bool | None, total: int, desc: str):
    import sys

    if progress is None:
        progress = sys.stderr.isatty()
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="stage", leave=False)
