"""Robust tip heights as a CasADi NLP (formulations/robust_design.md).

Decision variables: the four tip heights ``d = (d_A, d_A', d_B, d_B')`` and the robust
half-width ``s``.  The conditions of the model are imposed on shifted copies of the gripper,
heights ``d + c_j s`` for ``c_j`` in ``COPIES``, over a theta grid, and ``s`` is maximised.

Three non-smooth pieces are treated deliberately:

* **Which edge A touches** changes with theta and with its height.  At each grid angle and
  copy the feasible heights of A form intervals ("components") of consecutive visible edges;
  the component that holds the current iterate is a *branch*, and inside it every condition is
  linear in ``(d, s)``.  Branches are re-chosen at each outer iteration (a trust region keeps
  the step inside the region where the chosen lines are exact).
* **The rolling function** ``H_i^*`` is a maximum over friction values, cone edges and triangle
  vertices of bounds affine in ``d_A'`` (``toppling.RollingTable``): "``d_A >= max``" is split
  into one linear row per line that can be on the envelope in the trust region.
* **The chord end at a height** is a minimum (right side) or maximum (left side) over the
  supporting lines of the edges: replaced by a log-sum-exp with ``beta`` per mm, whose error is
  at most ``ln(m) / beta`` and of known sign; margins larger than that make the rows that
  matter conservative.

The raised copies also carry a row asking B' to catch the part by theta_d + tol (in case A
leaves after the first contact, which the certificate follows and the NLP does not); it is
conservative, so the optimiser solves the NLP with and without it (``Branch.catch``).

Everything the NLP decides is judged afterwards by :func:`gripalign_opt.certify`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .geometry import com_position, rotated_vertices, vertex_functions
from .problem import Problem
from .toppling import pushing_slack, rolling_table

__all__ = ["COPIES", "Branch", "HeightsNLP", "NLPSolution"]

COPIES = np.linspace(-1.0, 1.0, 7)
_BIG = 1.0e4


@dataclass(frozen=True)
class Branch:
    """Contact edges at theta_d (0-based): A and B visible, B' invisible; A' is on e_n.

    ``sigma`` is the common sign of the signed minors of the wrench matrix in form closure
    with these edges (``closure.signed_minors``).  ``catch``: the model variant with the
    rows "B' catches the part by theta_d + tol" on the raised copies (the NLP is solved
    with and without them, formulations/robust_design.md).
    """

    e_A: int
    e_B: int
    e_B_prime: int
    sigma: int = 1
    catch: bool = True


@dataclass(frozen=True)
class NLPSolution:
    """One solve of :class:`HeightsNLP` (after its outer branch iterations)."""

    success: bool
    status: str
    heights: np.ndarray          # (d_A, d_A', d_B, d_B') mm
    s: float                     # robust half-width imposed on the copies, mm
    iterations: int              # IPOPT iterations, summed over outer iterations
    outer: int                   # outer (branch / trust-region) iterations
    time_s: float


#: An outer iteration that raises s by less than this (mm; the certificate's lattice step)
#: ends the solve.
STALL_MM = 0.005


def _lines(V: np.ndarray, side: str) -> tuple[np.ndarray, np.ndarray]:
    """Supporting lines ``x = X0 + k h`` of the visible (right) or invisible (left) edges.

    ``V`` (T, n, 2).  Other edges get a line far outside, which the soft min/max ignore.
    """
    a, b = V, np.roll(V, -1, axis=1)
    dz = b[..., 1] - a[..., 1]
    mask = dz > 1e-12 if side == "right" else dz < -1e-12
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.where(mask, (b[..., 0] - a[..., 0]) / dz, 0.0)
    X0 = np.where(mask, a[..., 0] - k * a[..., 1], _BIG if side == "right" else -_BIG)
    return X0, k


def _edge_params(problem: Problem, theta: float, e: int) -> np.ndarray:
    """Linear data of edge ``e`` at ``theta``: x(h) = X0 + k h, rate(h) = r0 + r1 h,
    w(h) = w0 + w1 h (distance along the edge from its start), its length and its inward
    unit normal (nx, nz)."""
    V = rotated_vertices(problem, theta)[0]
    a, b = V[e], V[(e + 1) % problem.n]
    dz = b[1] - a[1]
    k = (b[0] - a[0]) / dz
    xi = theta + problem.psi[e]
    s2 = math.sin(xi) ** 2
    # eq. 18 corrected (accessibility._rate_on_edge): -Z - X cot(xi) - (h - Z)/sin^2(xi)
    r0 = -a[1] - a[0] * math.cos(xi) / math.sin(xi) + a[1] / s2
    L = float(problem.lengths[e])
    ex, ez = (b[0] - a[0]) / L, (b[1] - a[1]) / L
    return np.array([a[0] - k * a[1], k, r0, -1.0 / s2, -L * a[1] / dz, L / dz, L, -ez, ex])


def _det3(c1, c2, c3):
    """det[c1 c2 c3] of three 3-vectors (columns)."""
    return (c1[0] * (c2[1] * c3[2] - c3[1] * c2[2]) - c2[0] * (c1[1] * c3[2] - c3[1] * c1[2])
            + c3[0] * (c1[1] * c2[2] - c2[1] * c1[2]))


def _lse(V):
    """log(sum(exp(.))) of each row of V (n x L, SX), shifted by the row's max so that it
    never overflows; the shift cancels in value and gradient, and unlike casadi.logsumexp
    it expands to SX."""
    import casadi as cs
    L = V.size2()
    top = V[:, 0]
    for j in range(1, L):
        top = cs.fmax(top, V[:, j])
    return top + cs.log(cs.sum2(cs.exp(V - cs.repmat(top, 1, L))))


def _binding(c0: np.ndarray, c1: np.ndarray, width: float) -> np.ndarray:
    """Mask of the lines ``c0 + c1 u`` (last axis) that are the maximum for some u in
    [0, width]: the upper envelope, by the convex-hull sweep over slopes (exact up to
    1e-12 in the breakpoints).  Non-finite ``c0`` marks an absent line.

    Examples
    --------
    >>> _binding(np.array([[0.0, 1.0, -5.0]]), np.array([[1.0, 0.0, 0.0]]), 2.0).tolist()
    [[True, True, False]]
    """
    c0 = np.asarray(c0, dtype=float)
    c1 = np.asarray(c1, dtype=float)
    out = np.zeros(c0.shape, dtype=bool)
    K = c0.shape[-1]
    flat0 = c0.reshape(-1, K)
    flat1 = c1.reshape(-1, K)
    res = out.reshape(-1, K)
    fin = np.isfinite(flat0)
    cnt = fin.sum(axis=1)
    # most rows hold one or two lines (fig11: at most two): those without the sweep, by
    # the same arithmetic
    one = np.flatnonzero(cnt == 1)
    res[one] = fin[one]
    two = np.flatnonzero(cnt == 2)
    if two.size:
        pos = np.nonzero(fin[two])[1].reshape(-1, 2)             # the two lines, in order
        r2 = two[:, None]
        a0, a1 = flat0[r2, pos], flat1[r2, pos]
        # lexsort((-a0, a1)): by slope, then highest first, then by position
        swap = (a1[:, 1] < a1[:, 0]) | ((a1[:, 1] == a1[:, 0]) & (a0[:, 1] > a0[:, 0]))
        lo_i = np.where(swap, 1, 0)
        hi_i = 1 - lo_i
        rr = np.arange(two.size)
        f0, f1 = a0[rr, lo_i], a1[rr, lo_i]
        g0, g1 = a0[rr, hi_i], a1[rr, hi_i]
        par = f1 == g1                                           # equal slopes: the first
        with np.errstate(divide="ignore", invalid="ignore"):
            xs = (f0 - g0) / (g1 - f1)
        keep_lo = par | (xs >= -1e-12)
        keep_hi = ~par & (xs <= width + 1e-12)
        res[two, pos[rr, lo_i]] = keep_lo
        res[two, pos[rr, hi_i]] = keep_hi
    for r in np.flatnonzero(cnt > 2):
        idx = np.flatnonzero(fin[r])
        a0, a1 = flat0[r, idx], flat1[r, idx]
        # the lines at both ends of the interval are on the envelope; between them, the
        # hull of the lines sorted by slope (equal slopes: the highest only)
        order = np.lexsort((-a0, a1))
        hull: list[int] = []
        last_slope = None
        for k in order:
            if last_slope is not None and a1[k] == last_slope:
                continue
            last_slope = a1[k]
            while len(hull) >= 2:
                i, j = hull[-2], hull[-1]
                # j is useless if k overtakes i no later than j does
                x_ij = (a0[i] - a0[j]) / (a1[j] - a1[i])
                x_ik = (a0[i] - a0[k]) / (a1[k] - a1[i])
                if x_ik <= x_ij + 1e-12:
                    hull.pop()
                else:
                    break
            hull.append(int(k))
        # breakpoints of the hull; keep the pieces that meet [0, width]
        h = np.array(hull)
        if h.size > 1:
            xs = (a0[h[:-1]] - a0[h[1:]]) / (a1[h[1:]] - a1[h[:-1]])
            lo = np.concatenate([[-np.inf], xs])
            hi = np.concatenate([xs, [np.inf]])
            h = h[(hi >= -1e-12) & (lo <= width + 1e-12)]
        res[r, idx[h]] = True
    return out


def _rows3(ta: float, tb: np.ndarray, tc: np.ndarray) -> np.ndarray:
    """Rows ``(ta, tb_i, tc_i)`` of ``ta h + tb h' + tc >= 0``, one per line."""
    out = np.empty((tb.size, 3))
    out[:, 0], out[:, 1], out[:, 2] = ta, tb, tc
    return out


def _prune(rows: np.ndarray, a: float, b: float) -> np.ndarray:
    """Drop rows ``TA h + TB h' + TC >= 0`` (TA in {1, 0, -1}) that never bind for h' in
    [a, b]: per sign of TA the rest is a bound on h (or on h') by a line in h'; only lines on
    the envelope over [a, b] can bind."""
    keep = []
    for sa in (1.0, -1.0, 0.0):
        grp = rows[rows[:, 0] == sa]
        if grp.size == 0:
            continue
        if sa == 0.0:
            # TB h' + TC >= 0: constant rows that fail stay (infeasible); bounds on h' keep
            # the tightest of each direction
            const = grp[grp[:, 1] == 0]
            if np.any(const[:, 2] < 0):
                keep.append(const[np.argmin(const[:, 2])][None])
            for sgn in (1.0, -1.0):
                g = grp[np.sign(grp[:, 1]) == sgn]
                if g.size:
                    keep.append(g[np.argmax(-g[:, 2] / g[:, 1] * sgn)][None])
            continue
        # sa h >= -(TB h' + TC): lines c0 + c1 h' bounding h from below (sa = 1) or above
        c0, c1 = -grp[:, 2] * sa, -grp[:, 1] * sa
        sel = _binding(sa * (c0 + c1 * a), sa * c1, max(b - a, 1e-9))
        keep.append(np.unique(grp[sel], axis=0))
    return np.concatenate(keep) if keep else np.zeros((0, 3))


class HeightsNLP:
    """The robust-heights NLP of one problem, built once and re-solved (CasADi Opti, IPOPT).

    Parameters
    ----------
    problem : Problem
    n_theta : int
        Grid angles for the toppling rows (0 ... theta_top) and for the gaps (0 ... theta_d).
    beta : float
        Sharpness of the soft min/max of the chord ends (1/mm).
    margin_mm : float
        Slack required of every height row on the grid (absorbs the grid's error).
    rows : int
        Toppling rows per copy (after pruning); grown automatically.
    compile : bool
        Compile the solver now (:meth:`compile`); False: at the first solve, or when the
        caller calls :meth:`compile`.
    """

    def __init__(self, problem: Problem, *, n_theta: int = 29, beta: float = 200.0,
                 margin_mm: float = 0.02, rows: int = 24, trust_mm: float = 3.0,
                 closure_floor: float = 0.002, ipopt_options: dict | None = None,
                 compile: bool = True):
        self.problem = problem
        self.beta, self.margin, self.trust = float(beta), float(margin_mm), float(trust_mm)
        self.closure_floor = float(closure_floor)
        self.ipopt_options = dict(ipopt_options or {})
        p = problem
        td, tol = p.theta_d, p.orientation_tolerance
        self.theta_top = min(td + tol, p.theta_C - math.radians(0.05))
        # the contact angles theta_d - tol ... theta_top are grid points: a copy that meets a
        # fixturing tip at one of them needs toppling only up to there
        lo_c = max(td - tol, 0.5 * td)
        th_c = np.linspace(lo_c, td, 5)
        if self.theta_top > td + 1e-9:
            th_c = np.concatenate([th_c, np.linspace(td, self.theta_top, 5)[1:]])
        n_a = max(n_theta - th_c.size + 1, 5)
        self.th_T = np.concatenate([np.linspace(0.0, lo_c, n_a), th_c[1:]])
        self.g_c = np.arange(n_a - 1, self.th_T.size)          # grid index of each contact angle
        self.th_c = self.th_T[self.g_c]
        self.k_d = 4                                            # theta_d among them
        self.fr = p.friction.grid()
        self.table = rolling_table(p, self.th_T, self.fr)
        self.VT = rotated_vertices(p, self.th_T)
        # gaps: nominal on (0, theta_d); the copies must not touch a fixturing tip before
        # theta_d - tol: that angle is a grid point, and the grid is denser toward theta_d
        # where the gaps close
        n1 = max(int(round(n_theta * (td - tol) / td)), 4)
        th_F = np.concatenate([np.linspace(0.0, td - tol, n1),
                               np.linspace(td - tol, td, max(n_theta - n1, 4))[1:-1]])
        self.th_F = th_F
        self.copy_F = th_F <= td - tol + 1e-12
        self.push = self._pushing_interval()
        self.rows = int(rows)
        self._memo: dict = {}
        self._chains: dict[int, tuple] = {}       # per grid angle (:meth:`_chain`)
        self._gathers: dict[bool, tuple] = {}     # per side of the table (:meth:`_gather`)
        self._build()
        if compile:
            self.compile()

    # ----------------------------------------------------------------- constants
    def _pushing_interval(self) -> tuple[float, float]:
        """Heights of A' for which the pushing phase succeeds: one interval (lo, hi), mm."""
        p = self.problem
        top = float(p.vertices[-1, 1])
        h = np.linspace(0.0, top, 2001)[1:-1]
        ok = np.asarray(pushing_slack(p, h, self.fr)) > 0
        if not ok.any():
            return (math.nan, math.nan)
        # the largest run of good heights; its ends are refined by bisection
        idx = np.flatnonzero(ok)
        runs = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
        run = max(runs, key=len)
        lo, hi = h[run[0]], h[run[-1]]

        def edge(a: float, b: float) -> float:  # a good, b bad
            for _ in range(40):
                m = 0.5 * (a + b)
                if float(pushing_slack(p, m, self.fr)) > 0:
                    a = m
                else:
                    b = m
            return a
        lo = edge(lo, h[run[0] - 1]) if run[0] > 0 else lo
        hi = edge(hi, h[run[-1] + 1]) if run[-1] < h.size - 1 else hi
        return (float(lo), float(hi))

    # ----------------------------------------------------------------- the Opti
    def _build(self) -> None:
        import casadi as cs

        p, m = self.problem, self.margin
        J, R = COPIES.size, self.rows
        K = self.th_c.size
        self._gap_rows = [(c, g) for c in COPIES for g in range(self.th_F.size)
                          if c == 0 or self.copy_F[g]]
        nG = len(self._gap_rows)
        # the rows are built in SX (scalar graph, fast to build) and called once from the
        # Opti's MX; the shapes of d, s and the branch-data parameters
        shapes = [(4, 1), (1, 1), (J * R, 1), (J * R, 1), (J * R, 1), (9, 1), (9, 1), (9, 1),
                  (4, 1), (1, 1), (nG, 1), (nG, 1), (2 * J, K), (J * K, 1), (1, 1), (1, 1)]
        sx = [cs.SX.sym(f"a{i}", *sh) for i, sh in enumerate(shapes)]
        d, s, TA, TB, TC, PA, PB, PBp, x0, s0, SB, SBp, SF, SE, sigma, catch = sx
        td = p.theta_d
        cvec = cs.DM(COPIES)

        dA, dAp, dB, dBp = d[0], d[1], d[2], d[3]
        # --- toppling rows (branch data): TA h + TB h' + TC >= 0 on every copy and angle
        hA = cs.kron(dA + cvec * s, cs.DM.ones(R))
        hAp = cs.kron(dAp + cvec * s, cs.DM.ones(R))
        cons: list = []                           # every entry must be >= 0
        names: list[str] = []

        def add(expr, name: str) -> None:
            cons.append(expr)
            names.extend([name] * int(expr.numel()))

        for jc, c in enumerate(COPIES):
            sl = slice(jc * R, (jc + 1) * R)
            add(TA[sl] * hA[sl] + TB[sl] * hAp[sl] + TC[sl], f"toppling (15)-(16), copy {c:+.2f}")
        # --- A' stays on e_n and the COM stays right of A' (theta_T); theta < theta_C by grid
        Vn = vertex_functions(p, self.th_T)[:, -1]
        t = com_position(p, self.th_T)[:, 0]
        cot = np.cos(p.omega + self.th_T) / np.sin(p.omega + self.th_T)
        pos = cot > 0
        for c in (COPIES[0], COPIES[-1]):
            h = dAp + c * s
            add(cs.DM(Vn) - h - m, f"A' on e_n, copy {c:+.2f}")
            if pos.any():
                add(cs.DM(t[pos]) - h * cs.DM(cot[pos]) - m, f"theta_d < theta_T, copy {c:+.2f}")
        # --- pushing phase, tips above the table
        lo, hi = self.push
        if math.isfinite(lo):
            add(cs.vertcat(dAp - s - lo - m, hi - m - dAp - s), "pushing phase")
        else:
            add(-1.0 - s, "pushing phase")   # infeasible: no A' height pushes without tipping
        add(d - s - m, "tips above table")
        add(s, "s >= 0")
        # --- contacts at theta_d: clearance epsilon on the branch edges (and on e_n)
        eps = p.clearance
        PAp = _edge_params(p, td, p.n - 1)
        for par, h in ((PA, dA), (PB, dB), (PBp, dBp)):
            w = par[4] + par[5] * h
            add(cs.vertcat(w - eps - m, par[6] - eps - m - w), "clearance epsilon")
        wAp = PAp[4] + PAp[5] * dAp
        add(cs.vertcat(wAp - eps - m, PAp[6] - eps - m - wAp), "clearance epsilon")
        x_AB = (PB[0] + PB[1] * dB) - (PA[0] + PA[1] * dA)
        x_ApBp = (PBp[0] + PBp[1] * dBp) - (PAp[0] + PAp[1] * dAp)
        # form closure at theta_d: the signed minors keep the sign sigma of the branch and
        # the balancing forces stay at least `closure_floor` of their sum
        cth, sth = math.cos(td), math.sin(td)
        com = (cth * p.com[0] - sth * p.com[1], sth * p.com[0] + cth * p.com[1])
        cols = []
        for par, h in ((PA, dA), (PAp, dAp), (PB, dB), (PBp, dBp)):
            px, nx, nz = par[0] + par[1] * h, par[7], par[8]
            cols.append(cs.vertcat(nx, nz, ((px - com[0]) * nz - (h - com[1]) * nx)
                                   / p.char_length))
        W = cs.horzcat(*cols)
        lam = [(-1) ** k * _det3(*[W[:, j] for j in range(4) if j != k]) for k in range(4)]
        tot = lam[0] + lam[1] + lam[2] + lam[3]
        add(cs.vertcat(*[sigma * (lk - self.closure_floor * tot) for lk in lam]), "form closure")
        # closing rates at theta_d (the paper's derivative test at the final angle)
        add(-m - (PA[2] + PA[3] * dA) + (PB[2] + PB[3] * dB), "accessibility B (rate)")
        add(-m - (PBp[2] + PBp[3] * dBp) + (PAp[2] + PAp[3] * dAp), "accessibility B' (rate)")
        # --- gaps while turning: soft chord ends
        b = self.beta
        VF = rotated_vertices(p, self.th_F)
        XR, KR = _lines(VF, "right")
        XL, KL = _lines(VF, "left")
        nR = np.maximum((XR < _BIG / 2).sum(1), 1)
        nL = np.maximum((XL > -_BIG / 2).sum(1), 1)
        kn = VF[:, -1, 0] / VF[:, -1, 1]                  # e_n runs v_n -> P: x = kn h

        def real(X0, K):
            # absent edges add exp(-beta * 1e4) = 0 exactly: leave them out of the graph
            keep = np.abs(X0) < _BIG / 2
            return (X0[keep], K[keep]) if keep.any() else (X0[:1], K[:1])

        # a fixturing tip above the part cannot touch it (its gap is +inf), but the
        # supporting lines would extrapolate a finite one: where the branch point has the
        # tip above the part (selector 1), the row asks it to stay above instead
        topF = VF[:, :, 1].max(axis=1)
        self._topF = topF
        # the rows of one angle (its copies) as one vector each: fewer SX calls, the same
        # arithmetic per row; then reordered to the (copy, angle) order of _gap_rows
        where: dict[int, list[int]] = {}
        for k, (c, g) in enumerate(self._gap_rows):
            where.setdefault(g, []).append(k)

        def soft(X0, K, h, sg):
            # per row of h (n x 1): sg = -1 soft min over the lines X0_i + K_i h (<= the
            # min, error <= ln(m)/beta), +1 soft max (>= the max)
            X0, K = real(X0, K)
            V = sg * b * (cs.repmat(cs.DM(X0).T, h.numel(), 1) + cs.mtimes(h, cs.DM(K).T))
            return sg * _lse(V) / b

        parts_B, parts_Bp, order = [], [], []
        for g, ks in where.items():
            cv = cs.DM([self._gap_rows[k][0] for k in ks])
            hA_, hB_ = dA + cv * s, dB + cv * s
            hAp_, hBp_ = dAp + cv * s, dBp + cv * s
            # the certificate's slack is gap / remaining rotation (mm/deg): near theta_d
            # ask m per degree of the nominal rows, elsewhere m (plus the copies' soft-min
            # error)
            err = max(math.log(nR[g]), math.log(nL[g])) / b
            need = cs.DM([m * min(1.0, math.degrees(td - self.th_F[g]))
                          if self._gap_rows[k][0] == 0 else m + err for k in ks])
            gB = soft(XR[g], KR[g], hA_, -1.0) + x_AB - soft(XR[g], KR[g], hB_, -1.0)
            gBp = soft(XL[g], KL[g], hBp_, 1.0) - float(kn[g]) * hAp_ - x_ApBp
            sb, sbp = SB[ks], SBp[ks]
            parts_B.append((1 - sb) * (gB - need) + sb * (hB_ - float(topF[g]) - m))
            parts_Bp.append((1 - sbp) * (gBp - need) + sbp * (hBp_ - float(topF[g]) - m))
            order += ks
        back = np.argsort(order)
        labels = [f"{'accessibility' if c == 0 else 'no early contact'} {{}}, copy {c:+.2f}, "
                  f"theta {math.degrees(self.th_F[g]):.2f} deg" for c, g in self._gap_rows]
        for who, rws in (("B", parts_B), ("B'", parts_Bp)):
            cons.append(cs.vertcat(*rws)[back.tolist()])
            names.extend(lb.format(who) for lb in labels)
        # each shifted copy meets a fixturing tip at its contact angle th_c[k] (one-hot
        # selector SE, from the exact gaps at the branch point): there min(c_B, c_B') <= -m,
        # with upper bounds of both gaps
        Vc = rotated_vertices(p, self.th_c)
        XRc, KRc = _lines(Vc, "right")
        XLc, KLc = _lines(Vc, "left")
        knc = Vc[:, -1, 0] / Vc[:, -1, 1]
        errR = np.log(np.maximum((XRc < _BIG / 2).sum(1), 1)) / b
        self._top_c = Vc[:, :, 1].max(axis=1)
        # the copies' rows as one vector per angle, as for the gaps
        nz = [jc for jc, c in enumerate(COPIES) if c != 0]   # the nominal design meets both
        cv = cs.DM(COPIES[nz])                                 # tips at theta_d by construction
        hA_, hB_ = dA + cv * s, dB + cv * s
        hAp_, hBp_ = dAp + cv * s, dBp + cv * s
        nzp = [J + jc for jc in nz]
        row = 0
        for k in range(K):
            gB_hi = (soft(XRc[k], KRc[k], hA_, -1.0) + errR[k] + x_AB
                     - soft(XRc[k], KRc[k], hB_, -1.0))
            gBp_hi = soft(XLc[k], KLc[k], hBp_, 1.0) - knc[k] * hAp_ - x_ApBp
            # a tip above the part cannot be the one that stops it
            both = cs.horzcat(gB_hi + 1e3 * SF[nz, k], gBp_hi + 1e3 * SF[nzp, k])
            sel = SE[[jc * K + k for jc in nz]]
            row = row + sel * (-m + _lse(-b * both) / b - math.log(2) / b)
        cons.append(row)
        names.extend(f"fixturing contact within the tolerance, copy {COPIES[jc]:+.2f}"
                     for jc in nz)
        # B' gap bound at theta_top per raised copy
        gBp_top = {jc: gBp_hi[i] for i, jc in enumerate(nz) if COPIES[jc] > 0}
        # raised copies: where A leaves as B touches, only B' can catch the part, and the
        # certificate counts it caught only if B' meets it (P on the table) by theta_top
        # (formulations/offset_response.md, 5d); asked of every raised copy, because which
        # tip leaves is decided by path forces that the NLP does not model
        for jc, gBp_hi in gBp_top.items():
            c = COPIES[jc]
            above = SF[J + jc, K - 1]
            row = (1 - above) * (-m - gBp_hi) + above * (self._top_c[K - 1] - dBp - c * s - m)
            add(catch * row + (1 - catch), f"B' catches the part by theta_d + tol, copy {c:+.2f}")
        self.row_names = tuple(names)
        # the model's rows (without the trust region), >= 0 where the design is feasible
        self._rows = cs.Function("rows", sx, [cs.vertcat(*cons)])
        opti = cs.Opti()
        d, s = opti.variable(4), opti.variable()
        args = [d, s] + [opti.parameter(*sh) for sh in shapes[2:]]
        x0, s0 = args[8], args[9]
        opti.subject_to(self._rows(*args) >= 0)
        # --- trust region around the branch point
        opti.subject_to(cs.vertcat(self.trust - d[0:2] + x0[0:2], self.trust + d[0:2] - x0[0:2],
                                   s0 + self.trust - s) >= 0)
        opti.minimize(-s)
        opts = {"expand": True, "print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
                # heights to 1e-6 mm are far below what certify resolves; a looser
                # tolerance cut the iterations 10-35 % on fig11 and random parts
                "ipopt.max_iter": 100, "ipopt.tol": 1e-6, "ipopt.acceptable_tol": 1e-4,
                "ipopt.acceptable_iter": 5,
                # MUMPS's automatic ordering (7) made each solve of this small, dense
                # KKT system about 1.6x slower than AMD (0) on fig11, same iterates
                "ipopt.mumps_pivot_order": 0}
        opts.update(self.ipopt_options)
        opti.solver("ipopt", opts)
        self._opti = opti
        self._fun_args, self._fun, self._fun_lb = (args, [d, s]), None, None
        self._opts = opts
        self._maps: dict[int, Any] = {}

    def compile(self) -> None:
        """Turn the Opti into one solver Function, expanded to SX once (C++ with the GIL
        released: 0.3 s on fig11); the solves only call it."""
        if self._fun is None:
            self._fun = self._opti.to_function("robust_heights", *self._fun_args)

    # ----------------------------------------------------------------- branch data
    def _topple_rows(self, h: np.ndarray, hp_lo: float, hp_hi: float,
                     hp: np.ndarray, late: np.ndarray) -> np.ndarray:
        """Rows (TA, TB, TC) for each copy and angle from the component holding ``h``.

        ``h``, ``hp`` (J,) heights of A and A' of the copies at the branch point; the A'
        height may move within [hp_lo, hp_hi] (the trust region), so only lines on the
        envelope there are kept.  The rows of all angles of one copy are pruned to those
        that can bind for d_A' in the trust region.  Copy j gets the angles up to its contact
        angle ``th_c[late[j]]`` only (``late`` holds contact-angle indices).  Returns
        (3, J, R) and the rows needed.
        """
        m = self.margin
        J, G, R = COPIES.size, self.th_T.size, self.rows
        out = np.zeros((3, J, R))
        out[2] = 1.0                                            # padding: 1 >= 0
        key = (tuple(np.round(h, 9)), round(hp_lo, 9), round(hp_hi, 9), tuple(np.round(hp, 9)),
               R, tuple(int(v) for v in late))
        hit = self._memo.get(key)
        if hit is not None:
            return hit
        blocks: list[list[Any]] = [[] for _ in range(J)]
        need = 0
        L = self._lines_in(hp_lo, hp_hi)
        g_last = self.g_c[np.asarray(late, dtype=int)]
        near = max(2 * m, 0.1)   # mm; crossing a vertex is no failure
        fail = np.array([[0.0, 0.0, -1.0]])                     # an infeasible row: 0 >= 1
        for g in range(G):
            act = np.flatnonzero(g <= g_last)
            if not act.size:
                continue
            vis, zl, zh, zh_v, v_top = self._chain(g)
            nv = vis.size
            lines = [L[g, e, False] for e in vis]
            # the lowest feasible h on each edge, for every copy's h' at once (nv, J)
            lo_v = np.empty((nv, J))
            for q, Lq in enumerate(lines):
                if Lq is None:
                    lo_v[q] = np.inf
                elif not Lq[0].size:
                    lo_v[q] = -np.inf
                else:
                    lo_v[q] = np.max(Lq[0][:, None] + Lq[1][:, None] * hp[None, :], axis=0)
            feas_all = lo_v < zh_v[:, None]
            k_all = np.searchsorted(zh_v, h)                    # which edge holds h
            # each edge's rows as blocks: on it, the whole edge feasible, below its bound
            on_e = [fail if Lq is None else _rows3(1.0, -Lq[1], -Lq[0] - m)
                    for Lq in lines]                            # h >= c0 + c1 h' + m
            whole = [fail if Lq is None else _rows3(0.0, -Lq[1], zl[q] - Lq[0] - m)
                     for q, Lq in enumerate(lines)]
            below = []
            for e in vis:
                Hq = L[g, e, True]
                below.append(None if Hq is None else _rows3(-1.0, Hq[1], Hq[0] - m))
            for j in act.tolist():
                lv = lo_v[:, j].tolist()
                k = min(max(int(k_all[j]), 0), nv - 1)
                # components: edge q is entered from below iff lo_q <= zlo_q
                if not feas_all[k, j]:
                    cand = np.flatnonzero(feas_all[:, j])
                    if cand.size:
                        k = int(cand[np.argmin(np.abs(cand - k))])
                b = k
                hj = float(h[j])
                # extend the branch across a vertex only where the iterate sits on it: an
                # extension adds rows on d_A' (the next edge must be feasible from its
                # bottom), which should not bind while h is free inside one edge
                while b > 0 and lv[b] <= zl[b] and lv[b - 1] < zh[b - 1] and hj <= zl[b] + near:
                    b -= 1
                t = k
                while t + 1 < nv and lv[t + 1] <= zl[t + 1] and hj >= zh[t] - near:
                    t += 1
                top = zh[t] if t < nv - 1 else min(zh[t], v_top)
                blk = blocks[j]
                blk.append(on_e[b])
                blk.append([[1.0, 0.0, -zl[b] - m]])            # on the part at the bottom
                blk.extend(whole[b + 1:t + 1])
                blk.append([[-1.0, 0.0, top - m]])              # (16) / top of the component
                blk.extend(x for x in below[b:t + 1] if x is not None)
        for j in range(J):
            rows = (np.concatenate([np.asarray(x, dtype=float).reshape(-1, 3)
                                    for x in blocks[j]]) if blocks[j] else np.zeros((0, 3)))
            rows = _prune(rows, hp_lo, hp_hi)
            need = max(need, len(rows))
            if len(rows) <= R:
                out[:, j, :len(rows)] = rows.T
        if len(self._memo) > 256:
            self._memo.clear()
        self._memo[key] = (out, need)
        return out, need

    def _lines_in(self, a: float, b: float) -> dict[tuple[int, int, bool], Any]:
        """Lines of the worst-case rolling bounds that can be extreme for d_A' in [a, b],
        per (angle, edge, upper): ``(c0, c1)`` arrays, or ``None`` where the lower bound is
        infinite (a pole of eq. 9 inside the friction box)."""
        from .toppling import rolling_bounds
        tab, G, E = self.table, self.th_T.size, self.problem.n
        out: dict[tuple[int, int, bool], Any] = {}
        for upper, rag in ((False, tab.lo), (True, tab.hi)):
            sg = -1.0 if upper else 1.0
            src, has = self._gather(upper)
            c0 = np.full(has.shape, -np.inf)
            c1 = np.zeros(has.shape)
            s = src[has]
            c0[has] = sg * (rag.c0[s] + rag.c1[s] * a)
            c1[has] = sg * rag.c1[s]
            sel = _binding(c0, c1, max(b - a, 1e-9))
            keep = sel & np.isfinite(c0)
            Q1 = sg * c1
            with np.errstate(invalid="ignore"):
                A0 = sg * c0 - Q1 * a
            bad = tab.bad[np.where(tab.direct, 0, tab.idx)]      # (G, E); direct rows unused
            for g in range(G):
                if tab.direct[g]:
                    continue
                for e in range(E):
                    if not upper and bad[g, e]:
                        out[g, e, upper] = None
                        continue
                    kk = keep[g, e]
                    out[g, e, upper] = (A0[g, e][kk], Q1[g, e][kk])
        for g in np.flatnonzero(tab.direct).tolist():
            for e in range(E):
                # the sign pattern changes with d_A': the chord of the convex max over
                # [a, b] bounds it from above there
                rb = rolling_bounds(self.problem, self.th_T[[g, g]], np.array([a, b]),
                                    self.fr, edge=np.array([e, e]))
                for upper, v in ((False, rb.lo[:, 0]), (True, rb.hi[:, 0])):
                    if not np.all(np.isfinite(v)):
                        out[g, e, upper] = (np.zeros(0), np.zeros(0)) if upper else None
                        continue
                    sl_ = (v[1] - v[0]) / (b - a) if b > a else 0.0
                    out[g, e, upper] = (np.array([v[0] - sl_ * a]), np.array([sl_]))
        return out

    def _chain(self, g: int) -> tuple[np.ndarray, list, list, np.ndarray, float]:
        """The right chain at grid angle ``g``, bottom up: its edges, their lower and upper
        heights (lists and the upper ones as an array, mm) and the part's top (mm)."""
        ch = self._chains.get(g)
        if ch is None:
            V = self.VT[g]
            zlo, zhi = V[:, 1], np.roll(V[:, 1], -1)
            vis = np.flatnonzero(zhi - zlo > 1e-12)
            vis = vis[np.argsort(zlo[vis])]
            ch = self._chains[g] = (vis, zlo[vis].tolist(), zhi[vis].tolist(), zhi[vis],
                                    float(V[:, 1].max()))
        return ch

    def _gather(self, upper: bool) -> tuple[np.ndarray, np.ndarray]:
        """Where the table's lines of each (angle, edge) sit in its flat store: indices
        (G, E, K) and the mask of the real ones (none on directly evaluated angles)."""
        cache = self._gathers
        if upper not in cache:
            tab, E = self.table, self.problem.n
            rag = tab.hi if upper else tab.lo
            K = max(1, int(rag.count.max()))
            r = np.where(tab.direct, 0, tab.idx)[:, None] * rag.E + np.arange(E)[None, :]
            n = np.where(tab.direct[:, None], 0, rag.count[r])
            has = np.arange(K)[None, None, :] < n[..., None]
            cache[upper] = (np.where(has, rag.start[r][..., None] + np.arange(K), 0), has)
        return cache[upper]

    def _lbfgs(self):
        """The same solver with a limited-memory Hessian, built on first use."""
        if self._fun_lb is None:
            opts = dict(self._opts, **{"ipopt.hessian_approximation": "limited-memory",
                                       "ipopt.max_iter": 300})
            self._opti.solver("ipopt", opts)
            self._fun_lb = self._opti.to_function("robust_heights_lbfgs", *self._fun_args)
            self._opti.solver("ipopt", self._opts)
        return self._fun_lb

    def _selectors(self, X: np.ndarray, s: float) -> tuple[np.ndarray, ...]:
        """Branch selectors for the columns of X (4, N): which fixturing tips are above the
        part (per gap row, and per copy at each contact angle), and at which contact angle
        each copy first meets a fixturing tip (exact chord ends; the last angle if none).

        Returns SB, SBp (nG, N), SF (2J, K) for the first column, SE (J K, N) one-hot and
        the contact-angle index per copy (J, N).
        """
        from .accessibility import clearance_B, clearance_B_prime
        from .design import _jaw_offsets
        p = self.problem
        c = np.array([cg[0] for cg in self._gap_rows])[:, None]
        top = self._topF[[cg[1] for cg in self._gap_rows]][:, None]
        SB = (X[2][None, :] + c * s > top).astype(float)
        SBp = (X[3][None, :] + c * s > top).astype(float)
        cf = COPIES[:, None]
        J, K, N = COPIES.size, self.th_c.size, X.shape[1]
        x0 = X[:, 0]
        SF = np.vstack([x0[2] + cf * s > self._top_c[None, :],
                        x0[3] + cf * s > self._top_c[None, :]]).astype(float)
        # gaps of every copy at every contact angle
        xAB, xApBp = _jaw_offsets(p, X.T)[0].T
        H = X[:, None, :] + cf[None, :, :] * s                          # (4, J, N)
        shp = (K, J, N)
        hh = [np.broadcast_to(v[None], shp).reshape(-1) for v in H]
        thb = np.broadcast_to(self.th_c[:, None, None], shp).reshape(-1)
        gB = clearance_B(p, thb, hh[0], hh[2], np.broadcast_to(xAB, shp).reshape(-1))
        gBp = clearance_B_prime(p, thb, hh[1], hh[3], np.broadcast_to(xApBp, shp).reshape(-1))
        met = (np.minimum(gB, gBp) <= -1e-9).reshape(shp)
        kk = np.where(met.any(axis=0), np.argmax(met, axis=0), K - 1)    # (J, N)
        kk[COPIES == 0] = self.k_d
        SE = np.zeros((J, K, N))
        np.put_along_axis(SE, kk[:, None, :], 1.0, axis=1)
        return SB, SBp, SF, SE.reshape(J * K, N), kk

    def _rows_at(self, x: np.ndarray, s: float, late: np.ndarray | None = None
                 ) -> tuple[np.ndarray, int]:
        """Toppling rows at the branch point (x, s); grows the NLP when more are needed."""
        span = self.trust + s + self.trust
        if late is None:
            late = self._selectors(x[:, None], s)[4][:, 0]
        args = (x[0] + COPIES * s, x[1] - span, x[1] + span, x[1] + COPIES * s, late)
        rows, need = self._topple_rows(*args)
        if need > self.rows:
            self.rows = need + 2
            self._build()       # compiled again at the next solve
            rows, need = self._topple_rows(*args)
        return rows, need

    def _args(self, x: np.ndarray, s: float, branch: Branch, rows: np.ndarray,
              sel: tuple[np.ndarray, ...]) -> tuple:
        """Inputs of the solver and row Functions: the iterate (or columns of iterates), the
        branch rows, the edge data at theta_d, the trust centre, the selectors, the sign."""
        p = self.problem
        pars = [_edge_params(p, p.theta_d, e) for e in (branch.e_A, branch.e_B, branch.e_B_prime)]
        return (x, s, rows[0].ravel(), rows[1].ravel(), rows[2].ravel(), *pars, x, s, *sel[:4],
                float(branch.sigma), float(branch.catch))

    def rows_hold(self, X: np.ndarray, s: float, branch: Branch, *, tol: float = 1e-7
                  ) -> np.ndarray:
        """Whether the model's rows hold for each column of ``X`` (4, N) at half-width ``s``.

        The toppling branch data are taken at the first column (the rows of A and A' do not
        depend on the fixturing heights).
        """
        return self.worst_row(X, s, branch) >= -tol

    def worst_row(self, X: np.ndarray, s: float, branch: Branch) -> np.ndarray:
        """The smallest row value (mm-like; negative = violated) for each column of X."""
        X = np.asarray(X, dtype=float)
        sel = self._selectors(X, s)
        late = sel[4]
        rows, need = self._rows_at(X[:, 0], s, late[:, 0])
        # a column whose copies meet a tip later than the first column's lacks toppling
        # rows for the angles in between: refuse it
        unsure = np.any(late > late[:, :1], axis=0)
        N = X.shape[1]
        f = self._maps.get(N)
        if f is None:
            f = self._maps[N] = self._rows.map(N)
        # inputs of the unmapped size are broadcast over the N columns by casadi
        g = np.array(f(*self._args(X, s, branch, rows, sel)))
        return np.where((need <= self.rows) & ~unsure, g.min(axis=0), -np.inf)

    def binding(self, x: np.ndarray, s: float, branch: Branch, *, tol: float = 1e-5
                ) -> tuple[str, ...]:
        """Kinds of the model's rows that bind (or fail) at (x, s), most violated first:
        the conditions that limit the half-width there."""
        sel = self._selectors(x[:, None], s)
        rows, _ = self._rows_at(x, s, sel[4][:, 0])
        g = np.array(self._rows(*self._args(x, s, branch, rows, sel))).ravel()
        out: list[str] = []
        for i in np.argsort(g):
            if g[i] > tol:
                break
            kind = self.row_names[i].split(", copy")[0]
            if kind not in out and kind != "s >= 0":
                out.append(kind)
        return tuple(out)

    # ----------------------------------------------------------------- solve
    def solve(self, x_start: np.ndarray, branch: Branch, *, s_start: float = 0.0,
              max_outer: int = 8) -> NLPSolution:
        """Maximise the robust half-width from ``x_start`` = (d_A, d_A', d_B, d_B') (mm).

        The branch (contact edges at theta_d) stays fixed; the toppling branches and the
        trust region are updated until they no longer change.
        """
        import time
        t0 = time.perf_counter()
        x = np.asarray(x_start, dtype=float).copy()
        s = float(s_start)
        iters, status, ok = 0, "not started", False
        best: tuple[np.ndarray, float] | None = None
        outer = 0
        prev = None
        for outer in range(1, max_outer + 1):
            sel = self._selectors(x[:, None], s)
            rows, need = self._rows_at(x, s, sel[4][:, 0])
            # the branch data did not change and the last step stayed inside the trust
            # region: the last solution is the solution
            if (prev is not None and np.array_equal(rows, prev[0]) and prev[1]
                    and all(np.array_equal(a, b) for a, b in zip(sel, prev[2]))):
                break
            args = self._args(x, s, branch, rows, sel)
            self.compile()
            out = self._fun(*args)
            st = self._fun.stats()
            iters += int(st.get("iter_count", 0))
            status = str(st.get("return_status", "unknown"))
            if status == "Maximum_Iterations_Exceeded":
                # the sharp soft min can make the exact Hessian cycle; a quasi-Newton
                # Hessian (same problem, same rows) usually gets through
                out = self._lbfgs()(*args)
                st = self._lbfgs().stats()
                iters += int(st.get("iter_count", 0))
                status = str(st.get("return_status", "unknown"))
            if not st.get("success", False):
                break
            xn = np.array(out[0]).reshape(-1)
            sn = float(out[1])
            ok = True
            best = (xn, sn)
            inside = (np.max(np.abs(xn[:2] - x[:2])) < self.trust - 1e-6
                      and sn < s + self.trust - 1e-6)
            # no gain in s: the optimum is degenerate in d (s is all that is maximised),
            # and new rows at the moved heights would only move along it again.  A gain
            # under the certificate's lattice step counts as none: such branches crept
            # 0.002-0.004 mm per outer iteration to the limit of 8 (many_vertices,
            # near_theta_c), none of them near the best
            stalled = outer > 1 and sn < s + STALL_MM
            prev = (rows, inside, sel)
            x, s = xn, sn
            if stalled:
                break
        if best is None:
            return NLPSolution(False, status, np.asarray(x_start, float), 0.0, iters, outer,
                               time.perf_counter() - t0)
        return NLPSolution(ok, status, best[0], best[1], iters, outer, time.perf_counter() - t0)
