"""Wedged jams of the toppling phase: condition (15w) (formulations/toppling_conditions.md).

The rolling condition (15) checks one sliding mode.  It does not rule out a *sticking*
equilibrium: forces anywhere inside the friction cones at A, A' and P, A' pushing with the
jaw force ``F``, that balance the weight.  When such an equilibrium exists the jaws can
stall there (the simulation shows it, formulations/simulation.md, "Why they disagree" 2).

With the six cone-edge generators ``g_k`` (two per contact) as the columns of ``G``
(3 x 6: force x, force z, torque about P) and ``b`` the wrench that balances the weight,
the static equilibria are ``{lam >= 0 : G lam = b}``; the A' push is ``c . lam`` (the
horizontal components of the A' generators).  Over that polyhedron the push ranges over
an interval ``[F_lo, F_hi]`` (a linear image of a convex set):

* its ends are attained at basic solutions (Caratheodory: three columns, 20 choices),
  solved by Cramer's rule;
* ``F_hi = inf`` when the recession cone ``{lam >= 0 : G lam = 0}`` holds a ray with
  ``c . lam > 0`` -- a wedge that holds against any squeeze; its extreme rays are the
  circuits of ``G`` (four columns, 15 choices, null vector by signed minors).

A wedge at push ``F`` exists iff ``F_lo <= F <= F_hi``; the slack of (15w) is
``max(F_lo - F, F - F_hi)`` part weights.  Friction widens every cone, so the interval
only grows with ``mu_s`` and ``mu_t``: the worst case over a friction box is its upper
corner (``(mu_s_max, mu_t_max)``).  Everything is elementwise numpy, so a batch gives the
numbers that the pairs give one by one.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np

from .geometry import _right_chords, _theta, com_position
from .problem import Problem

__all__ = ["wedge_push_range", "wedge_slacks_grid", "wedge_jams_grid", "wedge_friction"]

_TRIPLES = tuple(combinations(range(6), 3))
_QUADS = tuple(combinations(range(6), 4))
_TIDX = {t: i for i, t in enumerate(_TRIPLES)}
_BLOCK = 200_000  # states per block: bounds the memory of the 20 + 15 determinants


def _det3(x, y, z) -> np.ndarray:
    return (x[0] * (y[1] * z[2] - z[1] * y[2]) - y[0] * (x[1] * z[2] - z[1] * x[2])
            + z[0] * (x[1] * y[2] - y[1] * x[2]))


def _minors(cols, b) -> tuple[list, dict]:
    """The 20 minors ``det[g_i, g_j, g_k]`` (in ``_TRIPLES`` order) and the 15
    ``det[b, g_m, g_n]`` of Cramer's rule, for the generators of :func:`_columns` (P's are
    ``(-+mu_s, 1, 0)``) and ``b = (0, 1, t)``.

    :func:`_det3` written out for those entries, the products by their 0 and 1 left out:
    with ``z = (z_x, 1, 0)``, ``det[x, y, z] = (y_x x_t - x_x y_t) + z_x (x_z y_t - y_z x_t)``,
    and with both P generators ``det[x, g_P+, g_P-] = -2 (mu_s x_t)``.  The other terms are
    evaluated in :func:`_det3`'s order, so on finite states the numbers are its numbers
    (up to the sign of a zero).
    """
    ms = cols[5][0]                                      # g_P- = (mu_s, 1, 0)
    pq = {}
    for i, j in combinations(range(4), 2):              # shared by det[g_i, g_j, g_P+-]
        x, y = cols[i], cols[j]
        pq[i, j] = (y[0] * x[2] - x[0] * y[2], x[1] * y[2] - y[1] * x[2])
    D = []
    for i, j, k in _TRIPLES:
        if k < 4:
            D.append(_det3(cols[i], cols[j], cols[k]))
        elif j < 4:
            q, m = pq[i, j]
            D.append(q + cols[k][0] * m)
        else:
            D.append(-2.0 * (ms * cols[i][2]))
    t = b[2]
    Eb = {}
    for m, n in combinations(range(6), 2):
        y, z = cols[m], cols[n]
        Eb[m, n] = z[0] * (y[2] - y[1] * t) - y[0] * (z[2] - z[1] * t)
    return D, Eb


def _columns(qA, nA, qAp, nAp, mu_s, mu_t, L):
    """The six generators (A +, A -, A' +, A' -, P +, P -) as (x, z, torque / L) triples."""
    cols = []
    for q, n in ((qA, nA), (qAp, nAp)):
        tx, tz = -n[1], n[0]
        for s in (1.0, -1.0):
            gx, gz = n[0] + s * mu_t * tx, n[1] + s * mu_t * tz
            cols.append((gx, gz, (q[0] * gz - q[1] * gx) / L))
    one = np.ones_like(np.asarray(mu_s, dtype=float))
    for s in (1.0, -1.0):
        cols.append((-s * mu_s * one, one, 0.0 * one))   # P at the origin: no torque
    return cols


def _range_from_columns(cols, b) -> tuple[np.ndarray, np.ndarray]:
    """(F_lo, F_hi) of the push ``cols[2].x lam_2 + cols[3].x lam_3`` over G lam = b.

    Only the A' generators (columns 2 and 3) push, so each basis' push and each circuit's
    push is written with those terms alone: the terms of the other columns are exact zeros
    on finite states, and the sums keep their order, so the numbers are those of the sum
    over all six columns.
    """
    c2, c3 = cols[2][0], cols[3][0]
    # Cramer's numerators: each is det(b, g_m, g_n) for a pair m < n, up to sign, so 15
    # determinants serve all 20 bases
    D, Eb = _minors(cols, b)
    aD = [np.abs(d) for d in D]
    shape = np.broadcast(*[np.asarray(v) for col in cols for v in col], *b).shape
    lo = np.full(shape, np.inf)
    hi = np.full(shape, -np.inf)
    norm = [np.sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]) for g in cols]
    with np.errstate(divide="ignore", invalid="ignore"):
        for (i, j, k), d, ad in zip(_TRIPLES, D, aD):
            # a basis is singular when its determinant vanishes against its columns' size
            ok = ad > 1e-12 * (norm[i] * norm[j] * norm[k])
            lam = (Eb[j, k] / d, -Eb[i, k] / d, Eb[i, j] / d)
            tol = -1e-10 * np.maximum(1.0, np.maximum(np.abs(lam[0]), np.maximum(
                np.abs(lam[1]), np.abs(lam[2]))))
            ok &= np.minimum(lam[0], np.minimum(lam[1], lam[2])) >= tol
            F = None
            for m, l_ in zip((i, j, k), lam):
                if m in (2, 3):
                    t = (c2 if m == 2 else c3) * l_
                    F = t if F is None else F + t
            F = 0.0 if F is None else F
            np.minimum(lo, F, out=lo, where=ok)
            np.maximum(hi, F, out=hi, where=ok)
        feasible = hi >= lo
        # rays of the recession cone: circuits of four columns, signed minors
        # mu_r = (-1)^r D[q without q_r] as weights; a circuit without a pushing column
        # has no push
        up = np.zeros(shape, dtype=bool)
        down = np.zeros(shape, dtype=bool)
        for q in _QUADS:
            if 2 not in q and 3 not in q:
                continue
            t_ = [_TIDX[tuple(m for m in q if m != q[r])] for r in range(4)]
            mu = [-D[t] if r % 2 else D[t] for r, t in enumerate(t_)]
            big = np.maximum(np.maximum(aD[t_[0]], aD[t_[1]]), np.maximum(aD[t_[2]], aD[t_[3]]))
            tol = 1e-10 * big
            some = big > 1e-12
            # a circuit's weights all >= -tol (pos) or all <= tol (neg): a ray, signed
            pos = some & (np.minimum(np.minimum(mu[0], mu[1]), np.minimum(mu[2], mu[3])) >= -tol)
            neg = some & (np.maximum(np.maximum(mu[0], mu[1]), np.maximum(mu[2], mu[3])) <= tol)
            S = None
            for r, m in enumerate(q):
                if m in (2, 3):
                    t = (c2 if m == 2 else c3) * mu[r]
                    S = t if S is None else S + t
            # the push along the ray, sgn * S / big with sgn = +1 (pos), -1 (neg), else 0
            push = S / np.where(big > 0, big, 1.0)
            # (pos and neg exclude each other: some |mu_r| = big > tol)
            up |= (pos & (push > 1e-10)) | (neg & (push < -1e-10))
            down |= (pos & (push < -1e-10)) | (neg & (push > 1e-10))
        hi = np.where(feasible & up, np.inf, hi)
        lo = np.where(feasible & down, -np.inf, lo)
    return lo, hi


def _jam_from_columns(cols, b, F: float) -> tuple[np.ndarray, np.ndarray]:
    """Whether a sticking equilibrium at push ``F`` exists, by Fourier-Motzkin (the sign
    of the (15w) slack without its value; formulations/toppling_conditions.md).

    P's two generators are eliminated by the force rows (``mu_s > 0``), A' moves on the
    segment of its cone that pushes ``F`` (both A' generators push right), and one A
    generator by the torque row: two variables, six inequalities, eliminated in turn.
    Returns ``(jam, decided)``; where ``decided`` is False (``mu_s = 0``, an A' generator
    that does not push right, A's generators both through P) the caller asks
    :func:`_range_from_columns`.
    """
    (a0x, a0z, a0t), (a1x, a1z, a1t), (p2x, p2z, p2t), (p3x, p3z, p3t), _, (mu, _, _) = cols
    shape = np.broadcast(a0x, a1x, p2x, p3x, mu, b[2]).shape
    swap = np.abs(a1t) >= np.abs(a0t)       # eliminate the A generator with more torque
    ex, ez, et = (np.where(swap, u, v) for u, v in ((a1x, a0x), (a1z, a0z), (a1t, a0t)))
    kx, kz, kt = (np.where(swap, v, u) for u, v in ((a1x, a0x), (a1z, a0z), (a1t, a0t)))
    decided = (mu > 0) & (p2x > 0) & (p3x > 0) & (et != 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        # A' on its push-F segment: lam_2 = F s / p2x, lam_3 = F (1 - s) / p3x, s in [0, 1]
        z0, z1 = F * p3z / p3x, F * (p2z / p2x - p3z / p3x)
        T0, T1 = F * p3t / p3x, F * (p2t / p2x - p3t / p3x)
        sg, ae = np.sign(et), np.abs(et)
        # ae * lam_e = E (the torque row solved for the eliminated generator), E >= 0
        Ea, Eb, Ec = -sg * kt, -sg * T1, sg * (b[2] - T0)
        Qa, Qb, Qc = (mu * (-ae * kz - ez * Ea), mu * (-ae * z1 - ez * Eb),
                      mu * (ae * (1.0 - z0) - ez * Ec))          # ae * mu_s * P normal
        Xa, Xb, Xc = ae * kx + ex * Ea, ex * Eb, ae * F + ex * Ec  # ae * P tangential
        # rows alpha k + beta s + gamma >= 0 with k the kept A generator: (1, 0, 0), E,
        # Q + X, Q - X.  The combination of E with Q - X alone rules out nearly every state
        # without a jam (> 99.9 % on the embedded parts): the full elimination runs only
        # where it does not, which gives the same verdicts (more rows only tighten [lo, hi])
        rows = [(Ea, Eb, Ec), (Qa - Xa, Qb - Xb, Qc - Xc)]
        cand = _fm_bounds(rows, [(0, 1)], rows_alone=False)
        idx = np.flatnonzero(cand)
        jam = np.zeros(shape, dtype=bool)
        if idx.size:
            def at(v):
                return np.broadcast_to(v, shape).reshape(-1)[idx]
            Q = (at(Qa), at(Qb), at(Qc))
            X = (at(Xa), at(Xb), at(Xc))
            rows = [(np.ones(idx.size), np.zeros(idx.size), np.zeros(idx.size)),
                    (at(Ea), at(Eb), at(Ec)), tuple(q + x for q, x in zip(Q, X)),
                    tuple(q - x for q, x in zip(Q, X))]
            jam.reshape(-1)[idx] = _fm_bounds(rows, list(combinations(range(4), 2)))
    return jam & decided, decided


def _fm_bounds(rows, pairs, *, rows_alone: bool = True) -> np.ndarray:
    """Fourier-Motzkin's last step on ``s in [0, 1]``: whether the rows
    ``alpha k + beta s + gamma >= 0`` leave some ``s``, with ``k`` eliminated by the row
    ``pairs`` (i, j) where their alphas have opposite signs and, if ``rows_alone``, by
    each row but the first (``k >= 0``) where its alpha is 0."""
    shape = np.broadcast(*rows[0]).shape
    lo = np.zeros(shape)
    hi = np.ones(shape)
    flat_ok = np.ones(shape, dtype=bool)

    def bound(b_, c_, on):
        """The row ``b_ s + c_ >= 0`` where ``on``.  Elsewhere the elimination leaves the
        trivial row (0, 1), which bounds nothing: it is not built (np.where on these
        irregular masks is what costs)."""
        nonlocal lo, hi, flat_ok
        r = -c_ / b_
        up, dn, keep = (b_ > 0) & on, (b_ < 0) & on, (b_ != 0) | (c_ >= 0) | ~on
        lo = np.where(up, np.maximum(lo, r), lo)
        hi = np.where(dn, np.minimum(hi, r), hi)
        flat_ok &= keep

    if rows_alone:
        for a_, b_, c_ in rows[1:]:
            bound(b_, c_, a_ == 0)
    for i, j in pairs:
        (ai, bi, ci), (aj, bj, cj) = rows[i], rows[j]
        wi, wj = np.abs(aj), np.abs(ai)
        bound(wi * bi + wj * bj, wi * ci + wj * cj, ai * aj < 0)
    return flat_ok & (lo <= hi)


def wedge_friction(problem: Problem, friction: np.ndarray | None = None) -> np.ndarray:
    """The friction values that decide (15w) for a set of values: its maximal rows.

    A wedge at ``(mu_s, mu_t)`` is a wedge at every larger pair (the cones only widen),
    so only the Pareto-maximal values need checking; for the problem's box that is the
    corner ``(mu_s_max, mu_t_max)``.  Shape (m, 2).
    """
    if friction is None:
        f = problem.friction
        return np.array([[f.mu_s_max, f.mu_t_max]])
    fr = np.atleast_2d(np.asarray(friction, dtype=float))
    key = (fr.shape, fr.tobytes())
    rows = _MAXIMAL.get(key)   # asked once per batch of pairs: worth keeping
    if rows is None:
        # threads may compute it twice (the same rows); a local reference, as another
        # thread may clear the dict meanwhile
        if len(_MAXIMAL) > 64:
            _MAXIMAL.clear()
        u = np.unique(fr, axis=0)
        keep = [r for r in range(u.shape[0])
                if not np.any(np.all(u >= u[r], axis=1) & np.any(u > u[r], axis=1))]
        rows = _MAXIMAL[key] = u[keep]
    return rows.copy()


_MAXIMAL: dict = {}


def _geometry(problem: Problem, theta: np.ndarray, d_A: np.ndarray, d_A_prime: np.ndarray,
              chords: tuple[np.ndarray, np.ndarray] | None = None):
    """Contacts on the grid for N pairs: A's edge (N, T), points and normals, COM x (T,).
    ``chords``: A's ``(edge, x)`` when the caller has them
    (:func:`~gripalign_opt.geometry._right_chords`)."""
    e, xA = _right_chords(problem, theta, d_A) if chords is None else chords
    # the inward normal of A's edge (ccw polygon) at theta + psi_e: its sine and cosine
    # per (edge, angle), gathered (the same numbers as on the (N, T) angles, n T of them)
    xi = theta[None, :] + problem.psi[:, None]
    at = np.maximum(e, 0) * theta.size + np.arange(theta.size)[None, :]
    nA = (-np.sin(xi).reshape(-1)[at], np.cos(xi).reshape(-1)[at])
    qA = (xA, np.broadcast_to(d_A[:, None], e.shape))
    phi = problem.omega + theta[None, :]             # direction of P -> v_n
    hp = d_A_prime[:, None]
    qAp = (hp * np.cos(phi) / np.sin(phi), np.broadcast_to(hp, (d_A_prime.size, theta.size)))
    nAp = (np.sin(phi), -np.cos(phi))                # inward normal of e_n (v_n -> P)
    t = com_position(problem, theta)[:, 0]
    return e, qA, nA, qAp, nAp, t


def _grid_columns(problem: Problem, theta: np.ndarray, d_A: np.ndarray, d_A_prime: np.ndarray,
                  mu_s: float, mu_t: float, chords=None):
    """A's edge (N, T), the six generators and the wrench ``b`` that balances the weight
    (1) at the COM, for N pairs on the grid (``chords`` as in :func:`_geometry`)."""
    e, qA, nA, qAp, nAp, t = _geometry(problem, theta, d_A, d_A_prime, chords)
    cols = _columns(qA, nA, qAp, nAp, float(mu_s), float(mu_t), problem.char_length)
    return e, cols, (0.0, 1.0, t[None, :] / problem.char_length)


def wedge_push_range(problem: Problem, theta: float | np.ndarray, d_A: np.ndarray | float,
                     d_A_prime: np.ndarray | float, mu_s: float, mu_t: float
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Range ``[F_lo, F_hi]`` of A' pushes (part weights) a sticking A, A', P can balance.

    Parameters
    ----------
    problem : Problem
    theta : float or array (T,)
        Rotation about P (rad).
    d_A, d_A_prime : float or array (N,)
        Heights of the toppling tip A and the pushing tip A' on e_n (mm).
    mu_s, mu_t : float
        Friction coefficients at P and at the tips.

    Returns
    -------
    (F_lo, F_hi) : arrays (N, T)
        ``F_lo > F_hi`` (``inf``, ``-inf``) when no static equilibrium exists or A misses
        the part; ``F_hi = inf`` when a wedge holds against any squeeze.
    """
    dA = np.atleast_1d(np.asarray(d_A, dtype=float)).reshape(-1)
    dAp = np.broadcast_to(np.atleast_1d(np.asarray(d_A_prime, dtype=float)).reshape(-1),
                          dA.shape)
    return _push_range(problem, _theta(theta), dA, dAp, mu_s, mu_t)


def _push_range(problem: Problem, th: np.ndarray, dA: np.ndarray, dAp: np.ndarray,
                mu_s: float, mu_t: float, chords=None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`wedge_push_range` on (N,) heights; ``chords``: A's (edge, x) (N, T) when the
    caller has them."""
    e, cols, b = _grid_columns(problem, th, dA, dAp, mu_s, mu_t, chords)
    lo, hi = _range_from_columns(cols, b)
    miss = e < 0
    return np.where(miss, np.inf, lo), np.where(miss, -np.inf, hi)


def wedge_slacks_grid(problem: Problem, theta: np.ndarray, d_A: np.ndarray,
                      d_A_prime: np.ndarray, friction: np.ndarray | None = None, *,
                      push_weights: float | None = None) -> np.ndarray:
    """Slack of condition (15w), no wedged jam, for N pairs on a grid: shape (N, T).

    ``max(F_lo - F, F - F_hi)`` in part weights (positive: no sticking equilibrium of A,
    A', P at the jaw force ``F``), the worst case over the maximal friction values of
    ``friction`` (default the problem's box: its upper corner, :func:`wedge_friction`).
    ``F`` is ``push_weights``, default ``problem.jaw_force_weights``.  ``+inf`` where A
    misses the part (conditions (15)-(16) judge that).  Evaluated in blocks of bounded
    memory; each entry depends on its own pair and angle only.
    """
    return _slacks(problem, _theta(theta), d_A, d_A_prime, friction, push_weights)


def _slacks(problem: Problem, th: np.ndarray, d_A, d_A_prime, friction, push_weights,
            chords: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """:func:`wedge_slacks_grid`; ``chords``: A's (edge, x) (N, T) when the caller has them."""
    F = problem.jaw_force_weights if push_weights is None else float(push_weights)
    dA = np.asarray(d_A, dtype=float).reshape(-1)
    dAp = np.asarray(d_A_prime, dtype=float).reshape(-1)
    N, T = dA.size, th.size
    out = np.full((N, T), np.inf)
    step = max(1, _BLOCK // max(T, 1))
    for ms, mt in wedge_friction(problem, friction):
        for a in range(0, N, step):
            b = min(N, a + step)
            ch = None if chords is None else (chords[0][a:b], chords[1][a:b])
            lo, hi = _push_range(problem, th, dA[a:b], dAp[a:b], ms, mt, ch)
            with np.errstate(invalid="ignore"):
                s = np.maximum(lo - F, F - hi)
            out[a:b] = np.minimum(out[a:b], s)
    return out


def wedge_jams_grid(problem: Problem, theta: np.ndarray, d_A: np.ndarray,
                    d_A_prime: np.ndarray, friction: np.ndarray | None = None, *,
                    push_weights: float | None = None) -> np.ndarray:
    """Where condition (15w) fails, for N pairs on a grid: bool (N, T).

    True where a sticking equilibrium of A, A', P holds the push ``F``: exactly where
    :func:`wedge_slacks_grid` is ``<= 0``, without the slack's value (the offset
    response needs only the first such angle).  Fourier-Motzkin on two variables instead
    of the 20 bases and 15 circuits (formulations/toppling_conditions.md).  Same
    arguments as :func:`wedge_slacks_grid`.
    """
    return _jams(problem, _theta(theta), d_A, d_A_prime, friction, push_weights)


def _jams(problem: Problem, th: np.ndarray, d_A, d_A_prime, friction, push_weights,
          chords: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """:func:`wedge_jams_grid`; ``chords``: A's (edge, x) (N, T) when the caller has them."""
    F = problem.jaw_force_weights if push_weights is None else float(push_weights)
    dA = np.asarray(d_A, dtype=float).reshape(-1)
    dAp = np.asarray(d_A_prime, dtype=float).reshape(-1)
    N, T = dA.size, th.size
    out = np.zeros((N, T), dtype=bool)
    step = max(1, _BLOCK // max(T, 1))
    for ms, mt in wedge_friction(problem, friction):
        for a in range(0, N, step):
            b = min(N, a + step)
            ch = None if chords is None else (chords[0][a:b], chords[1][a:b])
            e, cols, rhs = _grid_columns(problem, th, dA[a:b], dAp[a:b], ms, mt, ch)
            jam, decided = _jam_from_columns(cols, rhs, F)
            if not decided.all():  # the few states Fourier-Motzkin leaves: the closed form
                m = ~decided
                sub = [tuple(np.broadcast_to(v, m.shape)[m] for v in col) for col in cols]
                lo, hi = _range_from_columns(sub, tuple(np.broadcast_to(v, m.shape)[m]
                                                        for v in rhs))
                with np.errstate(invalid="ignore"):
                    jam[m] = np.maximum(lo - F, F - hi) <= 0
            out[a:b] |= jam & (e >= 0)
    return out
