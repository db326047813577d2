"""Robust jaw design: the NLP for the tip heights, the LP for the closure margin, the judge.

``optimize_design`` (formulations/robust_design.md):

1. **Starts.**  A coarse scan of toppling pairs (d_A, d_A') on the NLP's theta grid picks,
   for each visible edge that A may touch at theta_d, the pair with the largest toppling
   margin (and fallbacks); each is combined with every fixturing branch (B on a visible
   edge, B' on an invisible one) whose fixturing heights, on a coarse grid of exact
   accessibility, can give form closure (the closure LP decides where the grid cannot).
2. **NLP** (:class:`nlp.HeightsNLP`, IPOPT) from each start: maximise the robust half-width.
3. **LP** (:class:`lp.PositionClosureLP`, Clarabel): keeping the other heights, move B and
   B' within the ranges where the NLP's rows still hold at the half-width found (less
   ``window_slack_mm``) so as to maximise the form-closure margin.
4. **Judge.**  ``certify`` the results of the best four NLP solutions, keep the best
   certified; if all fail (grid or smoothing error), refine the NLP (finer grid, larger
   margin) from them and solve again; a design that fails is never returned.
5. **Polish** (:func:`_polish`).  A pattern search on the four heights judged by the
   certificate alone, whose offset rule for delta > 0 the NLP does not model.
6. **Second start** (:func:`_sampler_seed`, ``seed_k``).  The sampler's best design over
   the k of ``seed_k``, 6, 3 with few enough solutions to rank, polished the same way; the
   better certified design of the two is returned (``stats.start``).  It does not depend
   on the NLP, so it runs beside steps 1-5, in a helper process (:mod:`._worker`).
"""

from __future__ import annotations

import itertools
import math
import threading
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .certificate import Certificate, _access_conditions, _closure_arrays, certify, certify_many
from .design import Design, _jaw_offsets
from .errors import GripAlignError
from .geometry import chord, rotated_vertices
from .closure import normals_span, signed_minors
from .lp import PositionClosureLP, closure_data
from .nlp import COPIES, Branch, HeightsNLP, NLPSolution, _edge_params
from .offset import (_COARSE, LATTICE_MM, _Stopped, _default_reach_mm, _engine,
                     _engine_arrays, _model, theta_grid)
from ._worker import Background
from ._progress import progress_bar
from ._threads import default_workers
from .problem import Problem
from .toppling import pushing_slack, toppling_slacks_grid

__all__ = ["OptimizeResult", "OptimizeStats", "optimize_design"]


@dataclass(frozen=True)
class OptimizeStats:
    """Where the time went and what the solvers did."""

    time_s: float
    build_s: float
    nlp_s: float
    lp_s: float
    certify_s: float
    starts: int
    nlp_iterations: int
    outer_iterations: int
    nlp_statuses: tuple[str, ...]
    lp_status: str
    refinements: int
    theta_grid: int
    copies: int
    margin_mm: float
    polish_s: float = 0.0
    polish_rounds: int = 0
    polish_gain_mm: float = 0.0
    seed_s: float = 0.0
    start: str = "NLP"
    #: of ``seed_s``, the time the caller waited for the second start (the rest ran beside
    #: the NLP and the polish, in a helper process or on a thread: :mod:`._worker`)
    seed_wait_s: float = 0.0
    #: the judge's scale of the part (``offset._model``): above 1, the design was optimised
    #: on the part scaled up by it, and brought back
    model_scale: int = 1

    def to_dict(self) -> dict[str, Any]:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}


@dataclass(frozen=True, eq=False)
class OptimizeResult:
    """Outcome of :func:`optimize_design`.

    ``design`` is certified (``design.certificate.valid``) whenever ``success``; otherwise
    it is ``None`` and ``message`` says why in terms of the part.  ``s_nlp_mm`` is the
    half-width the NLP imposed on its grid; the certified figures are in ``certificate``.
    """

    success: bool
    status: str
    message: str
    design: Design | None
    s_nlp_mm: float
    stats: OptimizeStats
    candidates: tuple[Design, ...] = field(default=(), repr=False)
    branch: Branch | None = None
    nlp_solution: NLPSolution | None = field(default=None, repr=False)
    limiting: tuple[str, ...] = ()

    @property
    def certificate(self) -> Certificate | None:
        return None if self.design is None else self.design.certificate

    @property
    def offset_window_mm(self) -> tuple[float, float] | None:
        c = self.certificate
        return None if c is None else c.offset_window_mm

    @property
    def half_width_mm(self) -> float:
        c = self.certificate
        return 0.0 if c is None else c.half_width_mm

    def to_dict(self) -> dict[str, Any]:
        return {"success": self.success, "status": self.status, "message": self.message,
                "s_nlp_mm": self.s_nlp_mm, "stats": self.stats.to_dict(),
                "design": None if self.design is None else self.design.to_dict()}


# ----------------------------------------------------------------------------- cache
_NLPS: dict[tuple, HeightsNLP] = {}


def _task_key(problem: Problem) -> tuple:
    """Everything of a problem that the NLP depends on (canonical data), so that equal tasks
    loaded twice share one built NLP."""
    f = problem.friction
    return (problem.vertices.tobytes(), problem.com.tobytes(), problem.theta_d,
            (f.mu_s_max, f.mu_t_min, f.mu_t_max), problem.clearance,
            problem.orientation_tolerance)


def _nlp_for(problem: Problem, n_theta: int, margin: float) -> tuple[HeightsNLP, float]:
    key = (_task_key(problem), n_theta, margin)
    nlp = _NLPS.get(key)
    if nlp is not None:
        return nlp, 0.0
    t0 = time.perf_counter()
    if len(_NLPS) > 16:
        _NLPS.clear()
    nlp = HeightsNLP(problem, n_theta=n_theta, margin_mm=margin, compile=False)
    _lp_beside()
    nlp.compile()
    _NLPS[key] = nlp
    return nlp, time.perf_counter() - t0


_LP: PositionClosureLP | None = None
_LP_LOCK = threading.Lock()


def _lp() -> PositionClosureLP:
    """The closure LP, built once per process (the first build imports cvxpy: 0.65 s)."""
    global _LP
    with _LP_LOCK:
        if _LP is None:
            _LP = PositionClosureLP()
    return _LP


def _lp_beside() -> None:
    """Build the closure LP on a thread, where there is a second core: the caller is about
    to compile its NLP, C++ that releases the GIL (fig11's first call, with the helper
    started after the build: 4.6 -> 4.4 s).  An error there is left for the caller's own
    :func:`_lp` to raise."""
    if _LP is not None or default_workers() < 2:
        return

    def build() -> None:
        try:
            _lp()
        except Exception:
            pass

    # not a daemon: an exit mid-import waits for it (at most the import)
    threading.Thread(target=build, name="gripalign-lp").start()


# ----------------------------------------------------------------------------- helpers
def _edges_at_theta_d(problem: Problem) -> tuple[list[int], list[int]]:
    """Visible and invisible edges at theta_d that are longer than 2 epsilon."""
    V = rotated_vertices(problem, problem.theta_d)[0]
    dz = np.roll(V[:, 1], -1) - V[:, 1]
    long_ = problem.lengths > 2 * problem.clearance
    vis = [e for e in range(problem.n) if dz[e] > 1e-9 and long_[e]]
    inv = [e for e in range(problem.n) if dz[e] < -1e-9 and long_[e]]   # e_n too (beside A')
    return vis, inv


def _edges_span(problem: Problem, edges: tuple[int, ...]) -> bool:
    """Whether the inward normals of these edges (0-based) positively span the plane, as
    form closure needs of contacts on them (:func:`closure.normals_span`; a rotation of the
    part turns all normals alike)."""
    d = problem.edge_vectors[list(edges)]
    return normals_span(np.column_stack([-d[:, 1], d[:, 0]]))


def _height_range(problem: Problem, e: int) -> tuple[float, float]:
    """Heights (mm) of the points of edge ``e`` at theta_d at least epsilon from its ends."""
    P = _edge_params(problem, problem.theta_d, e)
    eps = problem.clearance
    h1, h2 = (eps - P[4]) / P[5], (P[6] - eps - P[4]) / P[5]
    return (min(h1, h2), max(h1, h2))


def _toppling_starts(problem: Problem, nlp: HeightsNLP, vis: list[int]
                     ) -> tuple[dict[int, list[tuple[float, float]]], str]:
    """Toppling pairs (d_A, d_A') per edge of A at theta_d, from a coarse scan: the one
    with the largest toppling margin, then the best of each third of the feasible d_A'
    range (fallback starts)."""
    lo, hi = nlp.push
    if not math.isfinite(lo):
        return {}, "no height of A' pushes the part without tipping it over v2"
    hA_e = {e: _height_range(problem, e) for e in vis}
    ap_lo, ap_hi = _height_range(problem, problem.n - 1)
    ap_lo, ap_hi = max(ap_lo, lo), min(ap_hi, hi)
    if ap_hi <= ap_lo:
        return {}, "no height of A' on e_n both clears its vertices and pushes without tipping"
    hp = np.linspace(ap_lo, ap_hi, 41)[1:-1]
    starts: dict[int, list[tuple[float, float]]] = {}
    best_fail = -np.inf
    th = nlp.th_T
    for e, (a, b) in hA_e.items():
        h = np.linspace(a, b, 32)[1:-1]
        HA, HP = np.meshgrid(h, hp, indexing="ij")
        tr = toppling_slacks_grid(problem, th, HA.ravel(), HP.ravel(), table=True)
        sAp = rotated_vertices(problem, th)[:, -1, 1][None, :] - HP.ravel()[:, None]
        marg = np.minimum(np.minimum(tr["s15"], tr["s16"]), sAp).min(axis=1)
        marg = np.minimum(marg, np.asarray(pushing_slack(problem, HP.ravel())))
        k = int(np.argmax(marg))
        best_fail = max(best_fail, float(marg[k]))
        if marg[k] > 0:
            ha, hpp = HA.ravel(), HP.ravel()
            pick = [k]
            ok = marg > 0
            edges_ = np.linspace(hpp[ok].min(), hpp[ok].max() + 1e-9, 4)
            for q in range(3):
                inb = ok & (hpp >= edges_[q]) & (hpp < edges_[q + 1])
                if inb.any():
                    kb = int(np.flatnonzero(inb)[np.argmax(marg[inb])])
                    if kb not in pick:
                        pick.append(kb)
            starts[e] = [(float(ha[i]), float(hpp[i])) for i in pick]
    why = "" if starts else ("no pair of toppling-tip heights keeps the part rolling about P "
                             "from 0 to theta_d (conditions (15)-(16) fail on every pair "
                             "scanned)")
    return starts, why


def _position_lp(problem: Problem, x: np.ndarray, br: Branch, wr: np.ndarray):
    """The closure LP over B and B' on their branch edges, with ``w`` (mm along the edge)
    in the rows of ``wr`` and A, A' at the heights x[0], x[1]: the LP result and the heights
    of its B and B' (None when it finds no closure)."""
    d = Design.from_heights(problem, x[0], x[1], x[0], x[1])  # A and A' points only
    edges = {"A": br.e_A, "A_prime": problem.n - 1, "B": br.e_B, "B_prime": br.e_B_prime}
    pts = {r: np.array([d.tips[r].x, d.tips[r].z]) for r in ("A", "A_prime")}
    res = _lp().solve(*closure_data(problem, edges, pts), wr)
    if not res.success or not res.margin > 0:
        return res, None
    pB, pBp = (_edge_params(problem, problem.theta_d, e) for e in (br.e_B, br.e_B_prime))
    return res, ((res.w_B - pB[4]) / pB[5], (res.w_B_prime - pBp[4]) / pBp[5])


def _closure_possible(problem: Problem, x: np.ndarray, br: Branch) -> tuple[float, int]:
    """The closure LP's value with B and B' anywhere on their edges (clearance kept), and
    the sign of the signed minors at its optimum."""
    eps = problem.clearance
    L = problem.lengths
    wr = np.array([[eps, L[br.e_B] - eps], [eps, L[br.e_B_prime] - eps]])
    res, hh = _position_lp(problem, x, br, wr)
    if hh is None:
        return -1.0, 1
    lam = signed_minors(Design.from_heights(problem, x[0], x[1], *hh).wrench())
    return res.margin, int(np.sign(lam.sum()))


def _fixture_start(nlp: HeightsNLP, x: np.ndarray, br: Branch, n: int = 15
                   ) -> tuple[np.ndarray, float, bool]:
    """A start for (d_B, d_B') at the toppling pair x[:2]: on ``n`` heights per edge, the
    exact accessibility slack of each tip (``certificate._access_conditions``, 0.5 deg
    steps); among the pairs in form closure with the branch's sign, the one with the largest
    smaller slack.  Returns the start, that slack (>= 0: a nominal design) and whether the
    start is in form closure."""
    p = nlp.problem
    td = p.theta_d
    theta = theta_grid(td, 0.5)
    out = []
    for e, side, drive in ((br.e_B, "right", x[0]), (br.e_B_prime, "left", x[1])):
        a, b = _height_range(p, e)
        h = np.linspace(a, b, n + 2)[1:-1]
        ch = chord(p, td, np.concatenate([[drive], h]))
        xs = ch.x_right if side == "right" else ch.x_left
        es = ch.edge_right if side == "right" else ch.edge_left
        on = es[1:] == e
        sl = np.full(h.size, -np.inf)
        if on.any():
            hh = h[on]
            sl[on] = _access_conditions(p, np.full(hh.size, drive), hh, xs[1:][on] - xs[0],
                                        side, theta)[0]
        out.append((h, sl))
    (hB, sB), (hBp, sBp) = out
    HB, HBp = np.meshgrid(hB, hBp, indexing="ij")
    score = np.minimum(sB[:, None], sBp[None, :])
    # form closure of each pair, by the signed minors (closed form)
    d0 = Design.from_heights(p, x[0], x[1], x[0], x[1])
    P = np.zeros(HB.shape + (4, 2))
    E = np.zeros(HB.shape + (4,), dtype=int)
    for k, r in enumerate(("A", "A_prime")):
        P[..., k, :] = (d0.tips[r].x, d0.tips[r].z)
        E[..., k] = d0.tips[r].edge - 1
    cb = chord(p, td, HB.ravel())
    cbp = chord(p, td, HBp.ravel())
    P[..., 2, 0], P[..., 2, 1] = cb.x_right.reshape(HB.shape), HB
    P[..., 3, 0], P[..., 3, 1] = cbp.x_left.reshape(HB.shape), HBp
    E[..., 2], E[..., 3] = br.e_B, br.e_B_prime
    E[..., 0] = br.e_A
    ok, _ = _closure_arrays(p, np.nan_to_num(P.reshape(-1, 4, 2)), E.reshape(-1, 4))
    ok = ok.reshape(HB.shape)
    if ok.any():
        score = np.where(ok, score, -np.inf)
    k = np.unravel_index(int(np.argmax(score)), score.shape)
    return np.array([x[0], x[1], HB[k], HBp[k]]), float(score[k]), bool(ok[k])


_RANGE_BAND = 24   # grid heights each side of the NLP's own that _fixture_ranges asks first


def _fixture_ranges(nlp: HeightsNLP, x: np.ndarray, s: float, br: Branch
                    ) -> np.ndarray:
    """Ranges (2, 2) of d_B and d_B' where the NLP's rows hold at half-width ``s``."""
    out = np.zeros((2, 2))
    for j, idx, e in ((0, 2, br.e_B), (1, 3, br.e_B_prime)):
        a, b = _height_range(nlp.problem, e)
        h = np.linspace(a, b, 161)
        X = np.repeat(x[:, None], h.size, axis=1)
        X[idx] = h
        k = int(np.argmin(np.abs(h - x[idx])))
        # only the run of grid heights around k is needed (often empty): ask for k, then a
        # band around it, then all; rows_hold takes its toppling data from the first
        # column, so h[0] leads every call and the verdicts are those of the full grid
        for half in (0, _RANGE_BAND, h.size):
            cols = np.unique(np.r_[0, max(k - half, 0):min(k + half, h.size - 1) + 1])
            known = np.zeros(h.size, dtype=bool)
            known[cols] = True
            ok = np.zeros(h.size, dtype=bool)
            ok[cols] = nlp.rows_hold(X[:, cols], s, br)
            lo, hi = _run(ok, k)
            if not ok[k] or ((lo == 0 or known[lo - 1])
                             and (hi == h.size - 1 or known[hi + 1])):
                break
        out[j] = (h[lo], h[hi]) if ok[k] else (x[idx], x[idx])
    return out


def _run(ok: np.ndarray, k: int) -> tuple[int, int]:
    """Ends of the run of True in ``ok`` that holds index ``k`` (``(k, k)`` if none)."""
    lo = hi = k
    if not ok[k]:
        return lo, hi
    while lo > 0 and ok[lo - 1]:
        lo -= 1
    while hi < ok.size - 1 and ok[hi + 1]:
        hi += 1
    return lo, hi


def _with_best_closure(problem: Problem, nlp: HeightsNLP, x: np.ndarray, s: float,
                       br: Branch) -> tuple[np.ndarray, str, float]:
    """Move B, B' within their ranges to the closure LP's optimum."""
    rng = _fixture_ranges(nlp, x, s, br)
    PB, PBp = (_edge_params(problem, problem.theta_d, e) for e in (br.e_B, br.e_B_prime))
    wr = np.array([sorted(P[4] + P[5] * rng[j]) for j, P in enumerate((PB, PBp))])
    res, hh = _position_lp(problem, x, br, wr)
    if hh is None:
        return x, res.status, res.solve_time
    xn = x.copy()
    xn[2], xn[3] = hh
    # the two ranges were found one tip at a time: step back toward x until both hold
    for t in (1.0, 0.75, 0.5, 0.25, 0.0):
        xt = x + t * (xn - x)
        if nlp.rows_hold(xt[:, None], s, br)[0]:
            return xt, res.status, res.solve_time
    return x, res.status, res.solve_time


def _lp_design_at(problem: Problem, nlp: HeightsNLP, x: np.ndarray, s: float, br: Branch
                  ) -> Design | None:
    """The closure-maximising design at half-width ``s`` (uncertified), or None."""
    xx, _, _ = _with_best_closure(problem, nlp, x, s, br)
    try:
        return Design.from_heights(problem, *xx, method="optimize")
    except GripAlignError:
        return None


# ----------------------------------------------------------------------------- main
#: Steps (mm) of the certified pattern search on the four heights (:func:`_polish`).  With
#: 0.2 mm first, fig11 stopped at 1.430 mm, a fixed point of the pattern where moves of three
#: or four heights at once still gain (formulations/robust_design.md, "The coarse step").
POLISH_STEPS_MM = (0.3, 0.1, 0.05)
#: A step is repeated while it improves, at most this many times in a sweep of the steps.
POLISH_ROUNDS = 20
#: The steps are swept again until each has failed from the current heights, at most this
#: many sweeps (a search cut short at a coarse step can gain at it again after the finer
#: ones: fig11 went from 1.400 to 1.425 mm, formulations/robust_design.md).
POLISH_SWEEPS = 3
#: One jaw moved: (d_A, d_B) or (d_A', d_B') together, the other jaw kept.  B's and B''s
#: early contacts depend on their own jaw's two heights (formulations/robust_design.md,
#: "Where the low end comes from"), and a single height's move can cross a cliff of the
#: window that the jaw's move keeps clear of.
_JAWS = (np.array([1.0, 0.0, 1.0, 0.0]), np.array([0.0, 1.0, 0.0, 1.0]))


def _polish(problem: Problem, design: Design, *, window: tuple[float, float] | None = None,
            steps: tuple[float, ...] = POLISH_STEPS_MM, max_rounds: int = POLISH_ROUNDS,
            target_mm: float = math.inf) -> tuple[Design, int]:
    """Improve a certified design by a pattern search on its four heights, judged by the
    exact certificate (window half-width, then ``margin_mm``, then ``closure_margin``).

    The NLP models the stall rule on its grid; the certificate follows the part past the
    first fixturing contact for delta > 0 (formulations/offset_response.md), which can cut
    one end of the window.  So the candidates are the window's centring shift (all four
    heights moved by its midpoint), +-step along each height and +-step of each jaw (its
    two heights together); every candidate of a round is judged in one batch, and only
    an improvement is kept (:func:`_search`).  A step is repeated while it improves (at
    most ``max_rounds`` times), and the steps are swept again until each has failed from
    the current heights (at most ``POLISH_SWEEPS`` sweeps).  The design returned is
    certified in full.  Returns it and the number of improving rounds.
    ``window``: the start's window (mm) when its certificate has none (a capped scan);
    ``target_mm``: stop once the half-width reaches it.
    """
    w = design.certificate.offset_window_mm if window is None else window
    best, rounds, _, _ = _search(problem, design, w, steps, max_rounds, target_mm)
    return _certified(problem, design, best, rounds, max(0.0, min(-w[0], w[1])))


def _scan_cap(hw_mm: float, target_mm: float) -> float:
    """How far (mm) windows are scanned to rank candidates against a half-width ``hw_mm``:
    a little beyond what a polish can add to it (four of its largest steps, plus 0.5 mm),
    never beyond ``target_mm``."""
    return min(hw_mm + 4 * max(POLISH_STEPS_MM) + 0.5, target_mm)


def _rank(cert: Certificate, half_width_mm: float | None = None) -> tuple[float, float, float]:
    """The ranking key of DESIGN.md: (half-width, ``margin_mm``, ``closure_margin``), the
    half-width the certificate's unless given (a window scanned only so far)."""
    hw = cert.half_width_mm if half_width_mm is None else half_width_mm
    return (hw, cert.margin_mm, cert.closure_margin)


def _search(problem: Problem, design: Design, window: tuple[float, float],
            steps: tuple[float, ...], max_rounds: int, target_mm: float = math.inf,
            stop: threading.Event | None = None
            ) -> tuple[Design, int, float, tuple[float, float]]:
    """The polish's pattern search from a valid design with the given window (mm).
    The windows of a round are scanned only a little beyond the best half-width (enough
    to rank them) and never beyond ``target_mm``, where the search stops.  Returns the
    best design (certified without a window), the number of improving rounds, its
    half-width and window as scanned (mm).  ``stop``: set, a round's window engine raises
    ``_Stopped`` at its next block."""
    best, c0 = design, design.certificate
    lo, hi = window
    best_key = _rank(c0, max(0.0, min(-lo, hi)))
    x = np.array(design.arrays()[0], dtype=float)
    rounds = 0
    stale = 0   # steps in a row that found nothing better from the current heights

    def winner(moves: list[np.ndarray]):
        H = x[None, :] + np.array(moves)
        O, on = _jaw_offsets(problem, H)
        H, O = H[on], O[on]     # a height off the part: not a candidate
        # one window engine for the batch's questions: they share its caches (its
        # verdicts do not depend on the batch).  A window wider than the best is aligned
        # just beyond both of its ends: two offset responses rule most candidates out, so
        # only the others are built and judged at nominal (the same set as judging all
        # first: a candidate counts only if both hold)
        eng = _engine_arrays(problem, H, O, np.ones(len(H), dtype=bool))
        eng.stop = stop
        rows = np.flatnonzero(eng.aligned_both_ways(int(round(best_key[0] / LATTICE_MM)) + 1))
        cands = {int(i): Design.from_heights(problem, *H[i], method="optimize") for i in rows}
        certs = dict(zip(cands, certify_many(problem, list(cands.values()), window=False)))
        rows = np.array([i for i in rows if certs[i].valid], dtype=int)
        if not rows.size:
            return None
        cap = _scan_cap(best_key[0], target_mm)
        hws = eng.half_widths(cap, rows, top=True)
        keys = {int(i): _rank(certs[i], float(hws[i])) for i in rows}
        j = max(keys, key=lambda i: keys[i])
        if not keys[j][0] > best_key[0] + 1e-9:
            return None
        wl, wh = eng.windows(cap, np.array([j]))  # the winner's ends
        return cands[j].with_certificate(certs[j]), keys[j], (float(wl[j]), float(wh[j]))

    for h in itertools.islice(itertools.cycle(steps), POLISH_SWEEPS * len(steps)):
        if stale == len(steps) or best_key[0] >= target_mm:
            break   # every step failed from here: another sweep would repeat them
        for _ in range(max_rounds):
            if best_key[0] >= target_mm:
                break
            moves = [np.full(4, 0.5 * (lo + hi))] if abs(lo + hi) > 0.02 else []
            moves += [sg * h * np.eye(4)[i] for i in range(4) for sg in (1.0, -1.0)]
            moves += [sg * h * v for v in _JAWS for sg in (1.0, -1.0)]
            won = winner(moves)
            if won is None:
                break
            best, best_key, (lo, hi) = won
            x = np.array(best.arrays()[0], dtype=float)
            rounds += 1
            stale = 0
        else:
            continue    # still improving when its rounds ran out: not stale
        stale += 1
    return best, rounds, best_key[0], (lo, hi)


#: A lopsided candidate gets its own polish only if its window, centred, would be this
#: many times the winner's half-width (a polish costs seconds; on fig11 a 1.44x start
#: gained nothing, on many_vertices a 1.8x start went from 0.5 to 2.8 mm).
WIDE_PROMISE = 1.5


def _wide_starts(problem: Problem, designs: list[Design], hw_best: float, reach_mm: float,
                 n: int = 2) -> list[tuple[Design, tuple[float, float]]]:
    """Up to ``n`` certified designs (form closure holds, distinct heights) whose windows,
    centred, would be at least ``WIDE_PROMISE`` times ``hw_best`` (mm), widest first, with
    their windows.
    Each end is scanned to ``max(2 hw_best, reach_mm) + 1`` mm (``reach_mm``: how far the
    NLP's solutions promise to reach), enough to tell and to rank."""
    if not designs:
        return []
    lo, hi = _engine(problem, designs, np.ones(len(designs), dtype=bool)).windows(
        max(2.0 * hw_best, reach_mm) + 1.0)
    half = 0.5 * (hi - lo)
    keep = [int(j) for j in np.argsort(-half, kind="stable")[:n]
            if half[j] >= WIDE_PROMISE * hw_best + LATTICE_MM]
    return [(designs[j], (float(lo[j]), float(hi[j]))) for j in keep]


def _certified(problem: Problem, start: Design, best: Design, rounds: int, hw0: float
               ) -> tuple[Design, int]:
    """``best`` certified in full if it beats the start's half-width ``hw0`` (mm), else the
    start: the full certificate is the claim."""
    if best is start:
        return start, 0
    c = certify(problem, best)
    if not (c.valid and c.half_width_mm > hw0):
        return start, 0
    return best.with_certificate(c), rounds


#: The sampler at this k gives the polish its second start (:func:`_sampler_seed`).
SEED_K = 10
#: The second start ranks the sampled solutions of each k of (seed_k, 6, 3) that has at
#: most this many (the ranking's cost; fig11 has 1149 at k = 10, many_vertices 4798); if
#: none has so few, those of the smallest k with solutions.
SEED_SOLUTIONS = 6000
#: The second start gets the polish's last step only if its coarse steps reach this
#: fraction of the NLP design's half-width.
SEED_PROMISE = 0.75


def _sampler_seed(problem: Problem, k_max: int, cap_mm: float | None = None, *,
                  stop: threading.Event | None = None
                  ) -> tuple[Design, tuple[float, float], int] | None:
    """The best design of the sampler at small k, as a start for the polish.

    The NLP models the stall rule, so its optimum can sit in another basin of the
    certificate's window than the best sampled designs (formulations/robust_design.md,
    "Second start").  Each k of (``k_max``, 6, 3) (those <= ``k_max``) with at most
    ``SEED_SOLUTIONS`` solutions is ranked, except one whose lattice a finer ranked k
    contains (k = 3 in 6); if none has so few, the smallest with solutions.  Solutions are
    ranked by half-widths scanned to ``cap_mm`` (mm, rounded up to a coarse step, so a
    capped tie is a window that reaches the cap; None: the default reach, every window
    to its ends).  Nothing here depends on the NLP, so it can run beside it.  Returns the
    best with its window (scanned a little beyond its half-width, :func:`_scan_cap`) and
    its k, or None when the sampler finds none.  ``stop``: set, the ranking raises
    ``_Stopped`` at its next block.
    """
    from .sampler import _rank_order, sample_designs

    coarse = _COARSE * LATTICE_MM
    cap_mm = _default_reach_mm(problem) if cap_mm is None else cap_mm
    cap_mm = math.ceil(cap_mm / coarse - 1e-9) * coarse
    ks = sorted({k_max, *(k for k in (6, 3) if k < k_max)}, reverse=True)
    found, ranked = [], []
    for k in ks:
        if any(r % k == 0 for r in ranked):
            continue
        res = sample_designs(problem, k, rank=False, progress=False)
        if res.success:
            found.append((k, res))
            if len(res.designs) <= SEED_SOLUTIONS:
                ranked.append(k)
    if not found:
        return None
    picks = [(k, r.designs) for k, r in ([kr for kr in found if kr[0] in ranked]
                                          or found[-1:])]
    # one window engine for all of them: its set-up and caches are shared
    arrs = [sd.arrays() for _, sd in picks]
    eng = _engine_arrays(problem, np.concatenate([a[0] for a in arrs]),
                         np.concatenate([a[1] for a in arrs]))
    eng.stop = stop
    hws = eng.half_widths(cap_mm, top=True)   # only the best is used
    j = int(_rank_order(hws, np.concatenate([sd.margin_mm for _, sd in picks]),
                        np.concatenate([sd.closure_margin for _, sd in picks]))[0])
    if hws[j] <= 0:
        return None
    wl, wh = eng.windows(min(cap_mm, _scan_cap(float(hws[j]), math.inf)), np.array([j]))
    window = (float(wl[j]), float(wh[j]))
    starts = np.cumsum([0] + [len(sd) for _, sd in picks])
    i = int(np.searchsorted(starts, j, side="right")) - 1
    k, sd = picks[i]
    return sd[j - int(starts[i])], window, k             # no designs built but the winner


def _second_start(problem: Problem, seed_k: int, target_mm: float,
                  stop: threading.Event | None = None) -> tuple | None:
    """The second start and its coarse polish, as plain data (it may run in a helper
    process, :mod:`._worker`): the sampler's best window (mm) and k
    (:func:`_sampler_seed`), then the heights (mm), improving rounds, half-width and
    window (mm) that :func:`_search` reaches from it with steps ``POLISH_STEPS_MM[:-1]``.
    None: no sampled design, or ``stop`` was set.  Independent of the NLP, so it runs
    beside it."""
    try:
        seed = _sampler_seed(problem, seed_k, target_mm if math.isfinite(target_mm) else None,
                             stop=stop)
        if seed is None:
            return None
        design, window, k = seed
        sp, rounds, hw, w2 = _search(problem, design, window, POLISH_STEPS_MM[:-1],
                                     POLISH_ROUNDS, target_mm, stop=stop)
        return window, k, tuple(float(v) for v in sp.arrays()[0]), rounds, hw, w2
    except _Stopped:
        return None


def _half_widths(problem: Problem, designs: list[Design], cap_mm: float | None) -> np.ndarray:
    """Window half-widths (mm) of certified designs (form closure holds), scanned to
    ``cap_mm`` (None: the default scan), in one batch, for an argmax: exact for the
    largest and its ties, lower bounds below them (``top`` of the engine)."""
    cap = _default_reach_mm(problem) if cap_mm is None else cap_mm
    eng = _engine(problem, designs, np.ones(len(designs), dtype=bool))
    return eng.half_widths(cap, top=True)


#: Defaults of :func:`optimize_design`'s ``margin_mm`` and ``window_slack_mm`` (mm), on
#: the judge's part (``offset._model``)
MARGIN_MM = 0.02
WINDOW_SLACK_MM = 0.005


def optimize_design(problem: Problem, *, n_theta: int = 29, margin_mm: float | None = None,
                    window_slack_mm: float | None = None, max_refine: int = 2,
                    keep_candidates: bool = False, polish: bool = True,
                    seed_k: int | None = SEED_K, target_mm: float | None = None,
                    progress: bool | None = None) -> OptimizeResult:
    """The robustness-maximising jaw design (widest certified offset window).

    Parameters
    ----------
    problem : Problem
    n_theta : int
        Angles of the NLP's theta grid (refinements double it).
    margin_mm : float, optional
        Slack the NLP demands of every row on its grid (mm); refinements double it.
        Default ``MARGIN_MM`` (0.02 mm) on the part the judge works on: for a part below
        ``offset.MODEL_LENGTH_MM`` that is its copy scaled up by f, so 0.02 / f mm here.
    window_slack_mm : float, optional
        Half-width (mm) the closure LP may give up to widen the fixturing ranges; default
        ``WINDOW_SLACK_MM`` (0.005 mm), on the judge's part like ``margin_mm``.
    max_refine : int
        Re-solves with a finer grid when a solution fails the certificate.
    keep_candidates : bool
        Also return every certified candidate (one per branch), e.g. for a Pareto plot.
    polish : bool
        Finish with a pattern search on the four heights judged by the exact certificate
        (:func:`_polish`; steps ``POLISH_STEPS_MM``): the NLP models the stall rule, the
        certificate the continuation past the first contact for delta > 0.
    seed_k : int or None
        With ``polish``, also polish the best design of the sampler at this k and at 6
        (at 3 when no k has at most ``SEED_SOLUTIONS`` solutions to rank; a second start,
        :func:`_sampler_seed`), and return the better of the two; None: the NLP's start
        only.  ``stats.start`` says which start the returned design came from.  Without
        a target the second start runs beside the NLP, in a helper process where there
        is a second core (``GRIPALIGN_WORKER=0``: on a thread).
    target_mm : float or None
        Half-width (mm) that is enough: the polish and the second start stop once a design
        reaches it, and windows are scanned no further while ranking candidates (the
        returned design is still certified in full, so its window can be wider).  None:
        as wide as the search finds.
    progress : bool, optional
        Show a progress bar (tqdm): a step per NLP solve, then the certificate, the polish
        and the second start; default: when stderr is a terminal.

    Returns
    -------
    OptimizeResult
        ``success`` with a certified design, or a message saying why no design was found.

    Examples
    --------
    >>> from gripalign_opt import load_problem, optimize_design
    >>> res = optimize_design(load_problem("fig11"))
    >>> res.success, res.design.certificate.valid, res.half_width_mm > 1.2
    (True, True, True)
    """
    if not isinstance(problem, Problem):
        raise GripAlignError("problem: expected a Problem (see load_problem)")
    if not (isinstance(n_theta, int) and n_theta >= 9):
        raise GripAlignError(f"n_theta: must be an integer >= 9, got {n_theta!r}")
    if margin_mm is not None and not margin_mm > 0:
        raise GripAlignError(f"margin_mm: must be > 0, got {margin_mm!r}")
    if window_slack_mm is not None and not window_slack_mm >= 0:
        raise GripAlignError(f"window_slack_mm: must be >= 0, got {window_slack_mm!r}")
    if seed_k is not None and (isinstance(seed_k, bool) or not isinstance(seed_k, int)
                               or seed_k < 1):
        raise GripAlignError(f"seed_k: must be None or an integer >= 1, got {seed_k!r}")
    if target_mm is not None and not (isinstance(target_mm, (int, float))
                                      and not isinstance(target_mm, bool) and target_mm > 0):
        raise GripAlignError(f"target_mm: must be None or a number > 0 (mm), got {target_mm!r}")
    model, f = _model(problem)
    if f > 1:
        # the optimiser's steps are lengths as well (margins, polish steps, the lattice),
        # set on parts of the model's size: it works on the model's copy of a small part
        # (lever: 0.26 mm half-width on the part itself, 0.29 on its copy), with its
        # defaults there (scaled, 0.1 mm of margin on a part of seed 20261213 at 1/5 size
        # left the NLP no design with a target) and the caller's lengths scaled
        t_start = time.perf_counter()
        res = optimize_design(model, n_theta=n_theta,
                              margin_mm=None if margin_mm is None else f * margin_mm,
                              window_slack_mm=None if window_slack_mm is None
                              else f * window_slack_mm, max_refine=max_refine,
                              keep_candidates=keep_candidates, polish=polish, seed_k=seed_k,
                              target_mm=None if target_mm is None else f * target_mm,
                              progress=progress)
        back = _scaled_back(problem, res, f, t_start)
        if back is not None:
            return back
        # the part's own certificate rejects the copy's design (round-off at a bound):
        # optimise the part itself
    margin_mm = MARGIN_MM if margin_mm is None else float(margin_mm)
    window_slack_mm = WINDOW_SLACK_MM if window_slack_mm is None else float(window_slack_mm)
    target = math.inf if target_mm is None else float(target_mm)
    t_start = time.perf_counter()
    second = None
    if polish and seed_k is not None:
        # the second start does not depend on the NLP, so without a target it starts now
        # and runs beside it, the NLP's build included; with one it may not be needed at all
        second = Background("gripalign_opt.optimize._second_start", (problem, seed_k, target),
                            eager=not math.isfinite(target))
    bar = progress_bar(progress, total=4, desc="optimise", unit="step")
    try:
        return _optimize(problem, n_theta, margin_mm, window_slack_mm, max_refine,
                         keep_candidates, polish, target, second, t_start, _Steps(bar))
    finally:
        if second is not None:
            second.cancel()     # a failure or an error: the thread stops at its next block
        if bar is not None:
            bar.close()


def _scaled_back(problem: Problem, res: OptimizeResult, f: int, t_start: float
                 ) -> OptimizeResult | None:
    """``res``, found on ``problem`` scaled by ``f``, for ``problem`` itself: lengths divided
    by ``f``, every design rebuilt on the part and certified there (the judge).  None when
    the returned design fails that certificate."""
    q = res.nlp_solution
    q = None if q is None else replace(q, heights=q.heights / f, s=q.s / f)

    def back(d: Design, window: bool) -> Design | None:
        dd = Design.from_heights(problem, *(np.asarray(d.arrays()[0]) / f), method=d.method)
        c = certify(problem, dd, window=window)
        return dd.with_certificate(c) if c.valid else None

    design = None
    if res.success:
        design = back(res.design, True)
        if design is None:
            return None
    cands = tuple(c for c in (back(d, True) for d in res.candidates) if c is not None)
    st = replace(res.stats, margin_mm=res.stats.margin_mm / f,
                 polish_gain_mm=res.stats.polish_gain_mm / f, model_scale=f,
                 time_s=time.perf_counter() - t_start)
    return replace(res, design=design, s_nlp_mm=res.s_nlp_mm / f, stats=st, candidates=cands,
                   nlp_solution=q)


class _Steps:
    """The optimiser's progress bar (or none): NLP solves are counted as they run (their
    number is known only at the end), each later phase is one step."""

    def __init__(self, bar):
        self.bar = bar

    def stage(self, what: str, *, steps_left: int = 0) -> None:
        if self.bar is not None:
            self.bar.set_postfix_str(what, refresh=False)
            # the remaining phases stay visible as steps still to do
            self.bar.total = max(self.bar.total, self.bar.n + steps_left)
            self.bar.refresh()

    def step(self) -> None:
        if self.bar is not None:
            self.bar.total = max(self.bar.total, self.bar.n + 1)
            self.bar.update(1)


def _optimize(problem: Problem, n_theta: int, margin_mm: float, window_slack_mm: float,
              max_refine: int, keep_candidates: bool, polish: bool, target: float,
              second: Background | None, t_start: float, steps: _Steps) -> OptimizeResult:
    """:func:`optimize_design` past its checks; ``second``: the second start, if any;
    ``steps``: the progress bar."""
    cap_rank = None if math.isinf(target) else target
    timers = {"build": 0.0, "nlp": 0.0, "lp": 0.0, "certify": 0.0}
    statuses: list[str] = []
    iters = outer = 0
    lp_status = "not run"

    def fail(status: str, message: str, n_starts: int = 0, refinements: int = 0,
             limiting: tuple[str, ...] = ()):
        st = OptimizeStats(time.perf_counter() - t_start, timers["build"], timers["nlp"],
                           timers["lp"], timers["certify"], n_starts, iters, outer,
                           tuple(statuses), lp_status, refinements, n_theta, COPIES.size,
                           margin_mm)
        return OptimizeResult(False, status, message, None, 0.0, st, limiting=limiting)

    if problem.theta_d >= problem.theta_C:
        return fail("infeasible", "theta_d is not below theta_C: with mu_s = 0 inside the "
                    "friction bounds the part falls away from A before theta_d (theta_E = "
                    "theta_C)", limiting=("theta_d >= theta_C",))
    vis, inv = _edges_at_theta_d(problem)
    if not inv:
        return fail("infeasible", "no edge other than e_n faces left at theta_d: B' has "
                    "nowhere to go", limiting=("no edge for B'",))

    best: tuple[tuple, Design, NLPSolution, Branch] | None = None
    refine = 0
    failed: list[tuple[NLPSolution, Branch]] = []
    best_start: tuple[np.ndarray, Branch] | None = None
    closure_seen = False
    candidates: list[Design] = []
    n_starts = 0
    why = ""
    nt, mg = n_theta, margin_mm
    for refine in range(max_refine + 1):
        nlp, tb = _nlp_for(problem, nt, mg)
        timers["build"] += tb
        sols: list[tuple[NLPSolution, Branch]] = []
        if refine == 0:
            starts, why = _toppling_starts(problem, nlp, vis)
            if not starts:
                return fail("infeasible", why, limiting=(
                    "pushing phase" if "A'" in why else "toppling (15)-(16)",))
            ready: list[list[tuple[np.ndarray, Branch, float]]] = []
            deferred: list[tuple[float, list[tuple[np.ndarray, Branch, float]]]] = []
            for eA, pairs in starts.items():
                for eB, eBp in itertools.product(vis, inv):
                    if not _edges_span(problem, (eA, problem.n - 1, eB, eBp)):
                        continue    # no heights on these edges hold the part (fig11: B' on e_n)
                    alts, worst_best, br = [], -np.inf, None
                    for hA, hAp in pairs:
                        x0 = np.array([hA, hAp, np.mean(_height_range(problem, eB)),
                                       np.mean(_height_range(problem, eBp))])
                        # a nominal start on a coarse grid of the fixturing heights (IPOPT
                        # converges fast from it); form closure on that grid, else by the
                        # exact LP over the edges
                        br = Branch(eA, eB, eBp)
                        t0 = time.perf_counter()
                        x0, worst, fc = _fixture_start(nlp, x0, br)
                        timers["nlp"] += time.perf_counter() - t0
                        if fc:
                            # the sign of the signed minors depends on more than the edges
                            # (A and B on one edge swap it with their order): the start's
                            lam = signed_minors(Design.from_heights(problem, *x0).wrench())
                            br = Branch(eA, eB, eBp, int(np.sign(lam[0])))
                        else:
                            t0 = time.perf_counter()
                            cl, sigma = _closure_possible(problem, x0, br)
                            timers["lp"] += time.perf_counter() - t0
                            if not cl > 1e-9:
                                continue
                            br = Branch(eA, eB, eBp, sigma)
                        closure_seen = True
                        alts.append((x0, br, worst))
                        worst_best = max(worst_best, worst)
                    if not alts:
                        continue
                    # branches with a feasible start first, the others only if none succeeds
                    if worst_best >= 0:
                        ready.append(alts)
                    else:
                        deferred.append((worst_best, alts))
        else:
            # refine from the solutions that failed the judge, on the finer grid
            ready, deferred = [[(q.heights, b, 0.0)] for q, b in failed], []
        deferred.sort(key=lambda t: -t[0])
        steps.stage("NLP", steps_left=len(ready) + 3)   # one solve per branch at least
        solved: dict[tuple[bytes, Branch], NLPSolution] = {}
        origin: dict[int, np.ndarray] = {}      # the start of each solution

        def run(x0: np.ndarray, br: Branch) -> NLPSolution:
            nonlocal n_starts, iters, outer
            key = (x0.tobytes(), br)
            if key in solved:   # two toppling pairs can give one start
                return solved[key]
            n_starts += 1
            steps.stage(f"NLP (A, B, B' on e{br.e_A + 1}, e{br.e_B + 1}, e{br.e_B_prime + 1})",
                        steps_left=4)   # this solve and the three phases after the NLP
            steps.step()
            t0 = time.perf_counter()
            sol = solved[key] = nlp.solve(x0, br)
            origin[id(sol)] = x0
            timers["nlp"] += time.perf_counter() - t0
            iters += sol.iterations
            outer += sol.outer
            statuses.append(sol.status)
            return sol

        def promised() -> bool:
            """An NLP solution already promises the target half-width."""
            return bool(sols) and max(q.s for q, _ in sols) >= target

        if refine == 0:
            # the least violated start, to say what rules designs out if all fail
            first = ready[0] if ready else (deferred[0][1] if deferred else None)
            best_start = first[0] if first else None
        for group in (ready, [a for _, a in deferred]):
            rest: list[tuple[float, list[tuple[np.ndarray, Branch, float]]]] = []
            for alts in group:
                if promised():
                    break
                for i, (x0, br, _) in enumerate(alts):  # fallback pairs until one succeeds
                    sol = run(x0, br)
                    if sol.success:
                        sols.append((sol, br))
                        rest.append((sol.s, alts[i + 1:]))
                        break
            # the two most promising branches also from their other toppling pairs: the
            # NLP is local, and another basin of one branch can be far better
            # (many_vertices: 1.77 mm from the first pair, 2.9 mm from the third)
            rest.sort(key=lambda t: -t[0])
            if promised():
                rest = []
            for _, more in rest[:2]:
                for x0, br, w0 in more:
                    if w0 < 0:
                        continue    # no nominally feasible start: likely a slow infeasible solve
                    sol = run(x0, br)
                    if sol.success:
                        sols.append((sol, br))
            if sols:
                break
        if refine == 0 and not closure_seen:
            return fail("infeasible", "no choice of fixturing edges gives form closure with the "
                        "toppling tips", n_starts, refine, limiting=("form closure",))
        if not sols:
            # a finer grid cannot make an infeasible NLP feasible: stop here
            why = ("the NLP found no design that topples the part and meets both fixturing "
                   "tips within the orientation tolerance, from any start")
            break
        sols.sort(key=lambda t: -t[0].s)
        if refine == 0:
            # the model without the catch rows, from the starts of the two best solutions:
            # where A stays on after the first contact the part needs no catching, and
            # those rows can cost half-width (formulations/robust_design.md, "Catching")
            # (and from every start of the best solution's branch: its basins differ most,
            # many_vertices: 2.31 mm from the best one's start, 3.25 mm from another's).
            # Branches whose best s ties the best to the lattice step count as best: which
            # of them sorts first is round-off (many_vertices has two at 0.903 mm, and the
            # wide basins are in the one a change of MUMPS ordering sorted second)
            lead = {replace(b, sigma=0) for q, b in sols if q.s >= sols[0][0].s - LATTICE_MM}
            picks = sols[:2] + [t for t in sols[2:] if replace(t[1], sigma=0) in lead]
            loose = [(origin[id(q)], replace(b, catch=False)) for q, b in picks]
            loose = [(run(x0, b), b) for x0, b in loose]
            loose = [(q, b) for q, b in loose if q.success]
            loose.sort(key=lambda t: -t[0].s)
        else:
            loose = []
        judge = sols + loose if keep_candidates else sols[:3] + loose[:2]
        steps.stage("certificate", steps_left=3)
        judged: list[tuple[Design, Certificate, NLPSolution, Branch]] = []
        for sol, br in judge:
            s_eff = max(sol.s - window_slack_mm, 0.0)
            t0 = time.perf_counter()
            x, lp_status, _ = _with_best_closure(problem, nlp, sol.heights, s_eff, br)
            timers["lp"] += time.perf_counter() - t0
            # the LP's design first; the NLP's own point if the LP's fails the judge
            for xx in (x, sol.heights):
                try:
                    dsg = Design.from_heights(problem, *xx, method="optimize")
                except GripAlignError:
                    continue
                t0 = time.perf_counter()
                # the windows of all candidates are found together below
                c = certify(problem, dsg, window=keep_candidates)
                timers["certify"] += time.perf_counter() - t0
                if not c.valid:
                    continue
                judged.append((dsg.with_certificate(c), c, sol, br))
                break
            # no early stop: the certified window can exceed the NLP's conservative s by
            # far (many_vertices: 0.3 mm in the NLP, 1.1 mm certified), so the best four
            # NLP solutions are all judged
        if judged:
            t0 = time.perf_counter()
            if keep_candidates:
                hws = [c.half_width_mm for _, c, _, _ in judged]
            else:  # rank by half-widths (no far ends scanned); certify the best in full
                hws = _half_widths(problem, [d for d, _, _, _ in judged], cap_rank)
            keys = [_rank(c, float(h)) for h, (_, c, _, _) in zip(hws, judged)]
            j = max(range(len(judged)), key=lambda i: keys[i])
            dc, _, sol, br = judged[j]
            judged_best = dc
            if not keep_candidates:
                dc = dc.with_certificate(certify(problem, dc))
            candidates.extend(d for d, _, _, _ in judged)
            best = (keys[j], dc, sol, br)
            timers["certify"] += time.perf_counter() - t0
            break
        why = "every NLP solution failed the exact certificate, even after refining the grid"
        failed = sols[:3]
        nt, mg = 2 * nt - 1, 2 * mg
    if best is None:
        lim: tuple[str, ...] = ("certificate",)
        if best_start is not None:
            lim = nlp.binding(best_start[0], 0.0, best_start[1])[:2] or lim
        return fail("failed", why, n_starts, refine, limiting=lim)
    steps.step()
    steps.stage("polish", steps_left=2)
    t0 = time.perf_counter()
    hw0 = best[1].certificate.half_width_mm
    polished, rounds = (_polish(problem, best[1], target_mm=target) if polish and hw0 < target
                        else (best[1], 0))
    if polished is not best[1]:
        candidates.append(polished)
        best = (best[0], polished, best[2], best[3])
    if polish and not keep_candidates and polished.certificate.half_width_mm < target:
        # Second polishes: an NLP solution that promises far more than the winner but
        # whose certified window is lopsided (the certificate's continuation for delta > 0
        # cut the top end the NLP's stall rule kept) can beat it once polished; its
        # closure-LP design and its own heights both (moving B, B' can cost that end).
        promise = WIDE_PROMISE * polished.certificate.half_width_mm
        pool: list[Design] = []
        seen: set[tuple] = set()    # heights already in the pool (the LP may leave them)

        def fresh(x: np.ndarray) -> bool:
            key = tuple(np.round(x, 6))
            new = key not in seen
            seen.add(key)
            return new
        for d, _, q, _ in judged:
            if q.s >= promise and d is not judged_best and fresh(d.arrays()[0]):
                pool.append(d)
        for _, _, q, _ in judged:
            if q.s < promise or not fresh(q.heights):
                continue
            try:
                dn = Design.from_heights(problem, *q.heights, method="optimize")
            except GripAlignError:
                continue
            cn = certify(problem, dn, window=False)
            if cn.valid:
                pool.append(dn.with_certificate(cn))
        for d_w, w in _wide_starts(problem, pool, polished.certificate.half_width_mm,
                                   max(q.s for _, _, q, _ in judged)):
            if polished.certificate.half_width_mm >= target:
                break
            alt, r_alt = _polish(problem, d_w, window=w, target_mm=target)
            if alt is not d_w and _rank(alt.certificate) > _rank(polished.certificate):
                polished, rounds = alt, r_alt
                candidates.append(polished)
                best = (best[0], polished, best[2], best[3])
    t_polish = time.perf_counter() - t0
    steps.step()
    steps.stage("second start", steps_left=1)
    t0 = time.perf_counter()
    start = "NLP"
    t_seed = t_wait = 0.0
    if second is not None and polished.certificate.half_width_mm < target:
        c = polished.certificate
        got = second.result()
        t_wait = time.perf_counter() - t0
        t0 = time.perf_counter()
        if got is not None:
            w_seed, k_seed, h2, r2, hw2, w2 = got
            sp = Design.from_heights(problem, *h2, method="optimize")
            sp = sp.with_certificate(certify_many(problem, [sp], window=False)[0])
            # the last step and the full certificate only for a start whose coarse steps
            # come near the NLP's design (they cost the most)
            if hw2 >= SEED_PROMISE * c.half_width_mm and hw2 < target:
                sp, r3, hw2, _ = _search(problem, sp, w2, POLISH_STEPS_MM[-1:], POLISH_ROUNDS,
                                         target)
                r2 += r3
            if hw2 > c.half_width_mm:
                cs = certify(problem, sp)
                if cs.valid and _rank(cs) > _rank(c):
                    sp = sp.with_certificate(cs)
                    candidates.append(sp)
                    hw0 = min(-w_seed[0], w_seed[1])
                    polished, rounds, start = sp, r2, f"sampler k={k_seed}"
                    best = (best[0], sp, best[2], best[3])
        t_seed = second.elapsed + time.perf_counter() - t0
        if second.where == "caller":
            t_wait = 0.0    # run here: its time is all in t_seed
    steps.step()
    st = OptimizeStats(time.perf_counter() - t_start, timers["build"], timers["nlp"],
                       timers["lp"], timers["certify"], n_starts, iters, outer,
                       tuple(statuses), lp_status, refine, nt, COPIES.size, mg,
                       t_polish, rounds, polished.certificate.half_width_mm - hw0,
                       t_seed, start, t_wait)
    # the NLP's binding rows describe the NLP's optimum, not a design from the sampler's start
    lim = nlp.binding(best[2].heights, best[2].s, best[3]) if start == "NLP" else ()
    return OptimizeResult(True, "optimal", "", best[1], best[2].s, st,
                          tuple(candidates) if keep_candidates else (), best[3], best[2], lim)
