"""Toppling mechanics: the rolling function H_i, conditions (15)-(16), theta_E, pushing.

See ``formulations/rolling_function.md``, ``toppling_conditions.md`` and
``pushing_phase.md`` for the derivations.  In short: during toppling the part turns
counter-clockwise about P while P slides right, so the table force at P lies on the left
edge of its cone and the A' force on the cone edge set by the slip direction at A'.  With
gravity (weight 1) these fix three wrenches; a toppling force ``c f`` at A balances them
with magnitudes ``(c, a, p)``.  The rolling mode is consistent iff all three are
positive.  By Cramer's rule each magnitude changes sign exactly when the line of ``f``
passes through one vertex of the paper's triangle ``P0 P1 P2``, which gives the rolling
function as an exact bound on the tip height.  Shapes: theta ``(T,)``, friction values
``(M, 2)`` as ``(mu_s, mu_t)``, edges ``(n,)``.
"""

from __future__ import annotations

import math
import threading
from typing import NamedTuple

import numpy as np

from .geometry import (_right_chords, _theta, chord, com_position, edge_angles,
                       rotated_vertices, vertex_functions)
from .problem import Problem

__all__ = [
    "RollingBounds",
    "rolling_bounds",
    "rolling_function",
    "rolling_multipliers",
    "theta_E",
    "theta_E_many",
    "toppling_slacks",
    "pushing_slack",
]

_INF = np.inf


def _mode_wrenches(problem: Problem, theta: np.ndarray, d_A_prime: np.ndarray | float,
                   mu_s: np.ndarray, mu_t: np.ndarray):
    """Unit wrenches of the A' and P forces and the right-hand side b = -W_gravity.

    Returns arrays with shape (T, M, 3).  Wrench of force F at point p:
    ``(F_x, F_z, p_x F_z - p_z F_x)`` (torque about P, counter-clockwise positive).
    """
    th = theta[:, None]
    phi = problem.omega + th                      # direction of P -> v_n
    dAp = np.broadcast_to(np.asarray(d_A_prime, dtype=float), theta.shape)[:, None]
    q = np.stack(np.broadcast_arrays(dAp / np.tan(phi), dAp), axis=-1)  # A' contact
    alpha_t = np.arctan(mu_t)[None, :]
    alpha_s = np.arctan(mu_s)[None, :]
    # Slip at A': the contact moves away from P when cos(phi) < 0, so friction on the
    # part points along P -> v_n (normal rotated toward phi); otherwise the other way.
    sigma = np.where(np.cos(phi) < 0, 1.0, -1.0)
    beta = phi - np.pi / 2 + sigma * alpha_t
    ua = np.stack([np.cos(beta), np.sin(beta)], axis=-1)
    qa = np.broadcast_to(q, ua.shape)
    Wa = np.concatenate([ua, (qa[..., 0] * ua[..., 1] - qa[..., 1] * ua[..., 0])[..., None]], -1)
    up = np.stack(np.broadcast_arrays(-np.sin(alpha_s), np.cos(alpha_s), 0.0 * alpha_s), -1)
    Wp = np.broadcast_to(up, Wa.shape)
    t = com_position(problem, theta)[:, 0][:, None]
    b = np.stack(np.broadcast_arrays(0.0 * t, 1.0 + 0.0 * t, t + 0.0 * alpha_t), axis=-1)
    b = np.broadcast_to(b, Wa.shape)
    return Wa, Wp, b


def _det_cols(c1: np.ndarray, c2: np.ndarray, c3: np.ndarray) -> np.ndarray:
    return (c1[..., 0] * (c2[..., 1] * c3[..., 2] - c3[..., 1] * c2[..., 2])
            - c2[..., 0] * (c1[..., 1] * c3[..., 2] - c3[..., 1] * c1[..., 2])
            + c3[..., 0] * (c1[..., 1] * c2[..., 2] - c2[..., 1] * c1[..., 2]))


def _affine_in_tau(fx, fz, c2, c3):
    """det[(fx, fz, tau), c2, c3] = alpha + beta * tau; returns (alpha, beta)."""
    alpha = fx * (c2[..., 1] * c3[..., 2] - c3[..., 1] * c2[..., 2]) \
        - fz * (c2[..., 0] * c3[..., 2] - c3[..., 0] * c2[..., 2])
    beta = c2[..., 0] * c3[..., 1] - c3[..., 0] * c2[..., 1]
    return alpha, beta


class RollingBounds(NamedTuple):
    """Heights of the toppling tip A (mm) between which the rolling mode is consistent.

    ``lo`` is the paper's ``H_i^*``; ``hi`` an upper bound (``inf`` in the ordinary
    configuration).  Shape (T, n) for the worst case, or (T, M, n) per friction value.
    Invisible edges get ``lo = inf``.
    """

    lo: np.ndarray
    hi: np.ndarray


def rolling_bounds(problem: Problem, theta: float | np.ndarray, d_A_prime: float | np.ndarray,
                   friction: np.ndarray | None = None, *, cone: str = "both",
                   worst: bool = True, edge: np.ndarray | None = None) -> RollingBounds:
    """Exact height bounds on A for the rolling mode, per edge.

    Parameters
    ----------
    problem : Problem
    theta : float or array (rad)
    d_A_prime : float or array like theta
        Height of the pushing tip A' (mm).
    friction : array (M, 2), optional
        ``(mu_s, mu_t)`` values; default the problem's friction grid (corners included).
    cone : {"both", "left"}
        Test every force in the toppling cone ("both" cone edges, exact) or only the
        paper's left edge ``f_l``.
    worst : bool
        Reduce over friction values and cone edges (max of ``lo``, min of ``hi``).
    edge : int array like theta, optional
        Evaluate only this edge (0-based) at each angle; the result then has one column.

    Returns
    -------
    RollingBounds
    """
    th = _theta(theta)
    fr = problem.friction.grid() if friction is None else np.atleast_2d(friction)
    root, kind = _rolling_pieces(problem, th, d_A_prime, fr, cone=cone, edge=edge)
    lo = np.where(kind == _LOWER, root, -_INF)
    hi = np.where(kind == _UPPER, root, _INF)
    bad = np.any(kind == _BAD, axis=-1)
    lo = np.where(bad, _INF, lo.max(axis=-1))
    hi = hi.min(axis=-1)
    if worst:
        lo = lo.max(axis=1)
        lo[_poles_in_box(problem, th, fr[:, 0], fr[:, 1])] = _INF
        return RollingBounds(lo, hi.min(axis=1))
    return RollingBounds(lo, hi)


_LOWER, _UPPER, _OK, _BAD = 1, -1, 0, 2


def _rolling_pieces(problem: Problem, th: np.ndarray, d_A_prime, fr: np.ndarray, *,
                    cone: str = "both", edge: np.ndarray | None = None,
                    edges: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The bounds one by one: (root, kind), shape (T, M, E, P), P = cone edges x 3.

    ``kind`` is _LOWER (h > root), _UPPER (h < root), _OK (always true) or _BAD (never).
    For fixed theta, friction and edge each root is affine in d_A' (only the A' torque
    depends on it), which :class:`RollingTable` exploits.
    """
    mu_s, mu_t = fr[:, 0], fr[:, 1]
    Wa, Wp, b = _mode_wrenches(problem, th, d_A_prime, mu_s, mu_t)   # (T, M, 3)
    Dc = _det_cols(b, Wa, Wp)                                         # (T, M)
    s = np.sign(Dc)[..., None]                                        # (T, M, 1)
    V = rotated_vertices(problem, th)                                 # (T, n, 2)
    psi = problem.psi[None, :]
    if edge is not None:
        sel = np.broadcast_to(np.asarray(edge), th.shape)[:, None]
        V = np.take_along_axis(V, sel[..., None], axis=1)
        psi = problem.psi[sel]
    elif edges is not None:  # a subset of the edges, the same at every angle
        V = V[:, edges]
        psi = problem.psi[None, edges]
    X, Z = V[..., 0][:, None, :], V[..., 1][:, None, :]               # (T, 1, E)
    xi = (th[:, None] + psi)[:, None, :]
    vis = np.sin(xi) > 1e-12
    alpha_t = np.arctan(mu_t)[None, :, None]
    sides = (1.0, -1.0) if cone == "both" else (1.0,)
    roots, kinds = [], []
    with np.errstate(divide="ignore", invalid="ignore"):
        cot = np.cos(xi) / np.sin(xi)
        for sg in sides:
            g = xi + np.pi / 2 + sg * alpha_t           # toppling force direction
            fx, fz = np.cos(g), np.sin(g)
            tau0 = (X - Z * cot) * fz                    # torque at height 0 on the edge line
            k = fz * cot - fx                            # d tau / d h = cos(alpha)/sin(xi)
            for c2, c3 in ((Wa, Wp), (b, Wp), (Wa, b)):  # D, D_a, D_p
                al, be = _affine_in_tau(fx, fz, c2[:, :, None, :], c3[:, :, None, :])
                # condition: s * (al + be * (tau0 + k h)) > 0
                const = s * (al + be * tau0)
                slope = s * be * k
                root = -const / slope
                kind = np.where(slope > 0, _LOWER, np.where(slope < 0, _UPPER,
                                np.where(const > 0, _OK, _BAD)))
                kind = np.where((s != 0) & vis & ~np.isnan(root) | (kind == _OK), kind, _BAD)
                roots.append(np.broadcast_to(root, kind.shape))
                kinds.append(kind)
    return np.stack(roots, axis=-1), np.stack(kinds, axis=-1)


def _cos_sin_per_mu(base: np.ndarray, coef, mu_t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """cos and sin of ``base + coef * arctan(mu_t)``, mu_t (M,) on the last axis, each
    evaluated once per distinct value of mu_t (a friction grid repeats each mu_t for every
    mu_s) and spread over the axis: the same numbers."""
    u, of = np.unique(mu_t, return_inverse=True)
    a = base + coef * np.arctan(u)
    of = of.reshape(-1)
    return np.take(np.cos(a), of, -1), np.take(np.sin(a), of, -1)


def _rolling_lines(problem: Problem, th: np.ndarray, fr: np.ndarray, edges: np.ndarray):
    """The rolling-bound lines of :class:`RollingTable` in one pass over the pieces.

    The numbers of ``_rolling_pieces`` at d_A' = 0 (``root0``, ``kind0``) and 1
    (``root1``, ``kind1``) arranged as the table stores them, shape (T, E, P*M) (piece
    outer, friction inner) with E = ``edges``: ``lo0 = root0`` and ``lo1 = root1 - root0``
    on _LOWER lines (``-inf`` and 0 elsewhere), ``hi0``, ``hi1`` likewise on _UPPER lines,
    ``bad`` (T, E) where some piece is _BAD at d_A' = 0, ``same`` (T,) where every kind is
    the same at both heights and ``upper``: whether there is any _UPPER line.  Bit for bit
    those of two ``_rolling_pieces`` calls (tests/test_judge.py), with the geometry shared
    between the two heights and the sign of ``det[b, W_A', W_P]`` divided out: with
    ``s = +-1``, ``-(s N) / ((s be) k) == N / -(be k)`` exactly in IEEE arithmetic, and the
    slope ``(s be) k`` is ``-(s * -(be k))`` exactly.
    """
    mu_s, mu_t = fr[:, 0], fr[:, 1]
    Wa0, Wp, b = _mode_wrenches(problem, th, 0.0, mu_s, mu_t)         # (T, M, 3)
    Wa1 = _mode_wrenches(problem, th, 1.0, mu_s, mu_t)[0]
    s0 = np.sign(_det_cols(b, Wa0, Wp))[:, None, :]                   # (T, 1, M)
    s1 = np.sign(_det_cols(b, Wa1, Wp))[:, None, :]
    s_same = bool(np.array_equal(s0, s1))
    V = rotated_vertices(problem, th)[:, edges]                       # (T, E, 2)
    X, Z = V[..., 0][..., None], V[..., 1][..., None]                  # (T, E, 1)
    xi = (th[:, None] + problem.psi[None, edges])[..., None]
    vis = np.sin(xi) > 1e-12
    T, E, M = th.size, edges.size, fr.shape[0]
    P = 6
    lo0 = np.empty((T, E, P, M))
    lo1 = np.empty((T, E, P, M))
    hi0 = np.empty((T, E, P, M))
    hi1 = np.empty((T, E, P, M))
    bad = np.zeros((T, E), dtype=bool)
    same = np.ones(T, dtype=bool)
    upper = False

    def col(c):  # (T, M, 3) -> (T, 1, M, 3)
        return c[:, None, :, :]

    def kinds(s, N, root, Qn):
        """(lower, upper, ok) masks of the kinds: _LOWER, _UPPER, _OK (else _BAD), and
        (slope < 0 or > 0, any root NaN, some slope 0 or NaN)."""
        SQ = s * Qn                       # = -slope, exactly
        neg, pos = SQ < 0, SQ > 0
        nan = np.isnan(root)
        has_nan = bool(nan.any())
        valid = vis & ~nan if has_nan else vis
        dec = neg | pos
        und = not dec.all()
        ok = ~dec & (s * N > 0) if und else None   # slope 0: the sign of const
        return neg & valid, pos & valid, ok, has_nan, und

    p = 0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        cot = np.cos(xi) / np.sin(xi)
        for sg in (1.0, -1.0):
            # the toppling force's direction (T, E, M)
            fx, fz = _cos_sin_per_mu(xi + np.pi / 2, sg, mu_t)
            tau0 = (X - Z * cot) * fz
            k = fz * cot - fx
            for (c2a, c3a), (c2b, c3b), dep in (((Wa0, Wp), (Wa1, Wp), True),
                                                ((b, Wp), (b, Wp), False),
                                                ((Wa0, b), (Wa1, b), True)):
                al0, be = _affine_in_tau(fx, fz, col(c2a), col(c3a))
                al1 = _affine_in_tau(fx, fz, col(c2b), col(c3b))[0] if dep else al0
                bt = be * tau0
                Qn = -(be * k)
                N0 = al0 + bt
                N1 = al1 + bt if dep else N0
                root0 = N0 / Qn
                root1 = N1 / Qn if dep else root0
                L0, U0, ok0, nan0, und0 = kinds(s0, N0, root0, Qn)
                # the kinds at d_A' = 1 differ from those at 0 only through the sign s,
                # a NaN root or (where the slope is 0) the sign of const
                if s_same and not (dep and (nan0 or und0 or np.isnan(root1).any())):
                    pass
                else:
                    L1, U1, ok1 = kinds(s1, N1, root1, Qn)[:3]
                    diff = (L0 != L1) | (U0 != U1)
                    if (ok0 is None) != (ok1 is None):
                        diff |= ok0 if ok1 is None else ok1
                    elif ok0 is not None:
                        diff |= ok0 != ok1
                    same &= ~diff.any(axis=(1, 2))
                isbad = ~(L0 | U0) if ok0 is None else ~(L0 | U0 | ok0)
                bad |= isbad.any(axis=-1)
                c1 = root1 - root0
                lo0[:, :, p] = np.where(L0, root0, -_INF)
                lo1[:, :, p] = np.where(L0, c1, 0.0)
                if U0.any():
                    upper = True
                    hi0[:, :, p] = np.where(U0, root0, _INF)
                    hi1[:, :, p] = np.where(U0, c1, 0.0)
                else:  # no upper bound (the ordinary configuration): np.where is slow
                    hi0[:, :, p] = _INF
                    hi1[:, :, p] = 0.0
                p += 1
    K = P * M
    return (lo0.reshape(T, E, K), lo1.reshape(T, E, K), hi0.reshape(T, E, K),
            hi1.reshape(T, E, K), bad, same, upper)


class RollingTable:
    """Worst-case rolling bounds on a fixed theta grid, as functions of d_A'.

    For each angle and edge, the bounds over the friction grid and the cone edges are
    affine in d_A' (see :func:`_rolling_pieces`), so the worst case is a max (min) of
    affine functions: evaluated for any d_A' at a fraction of the cost of
    :func:`rolling_bounds`, with the same values.  Angles at or past theta_C (where the
    sign of ``det[b, W_A', W_P]`` may depend on d_A') are evaluated directly.
    """

    def __init__(self, problem: Problem, theta: np.ndarray, friction: np.ndarray):
        self.problem, self.theta, self.fr = problem, theta, friction
        self._lock = threading.RLock()   # the lazy parts, for threads sharing the table
        self.direct = theta >= problem.theta_C
        tt = theta[~self.direct]
        # edges never visible on the grid have no toppling contact (every piece _BAD):
        # the pieces are evaluated on the others only
        sub = np.flatnonzero(np.any(np.sin(tt[:, None] + problem.psi[None, :]) > 1e-12, axis=0))
        lo0, lo1, hi0, hi1, bad, same, self._upper = _rolling_lines(problem, tt, friction, sub)
        # (T, Es, P*M): pieces and friction flattened, on the edges ``sub`` only; the
        # padded table on every edge (:attr:`full`) is built on first use
        self._sub, self._lines, self._full = sub, (lo0, lo1, hi0, hi1), None
        self.bad = np.ones((tt.size, problem.n), dtype=bool)
        self.bad[:, sub] = bad
        self.bad |= _poles_in_box(problem, tt, friction[:, 0], friction[:, 1])[:, None]
        # Keep only lines that can be on the envelope for d_A' in [0, h_max]; queries
        # outside that range use all lines.  The pruned envelopes pay off for queries at
        # many distinct d_A' (the window engine) and are built on first use.
        self.h_max = 2.0 * float(np.ptp(problem.vertices[:, 1])) + 10.0
        self._env: tuple[_Ragged, _Ragged] | None = None
        idx = np.full(theta.size, -1)
        idx[~self.direct] = np.arange(tt.size)
        self.direct[~self.direct] = ~same  # kinds that change with d_A': evaluate directly
        self.idx = idx

    @property
    def full(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(lo0, lo1, hi0, hi1), shape (T, n, K): the lines ``c0 + c1 d_A'`` on every edge,
        padded with ``-inf`` (``+inf``) lines of slope 0 on edges never visible on the grid."""
        with self._lock:
            return self._full_lines()

    def _full_lines(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:attr:`full`, built on first use (the caller holds the lock)."""
        if self._full is None:
            sub, lines = self._sub, self._lines
            T, _, K = lines[0].shape
            if sub.size == self.problem.n:
                self._full = lines
            else:
                full = []
                for c, pad in zip(lines, (-_INF, 0.0, _INF, 0.0)):
                    f = np.full((T, self.problem.n, K), pad)
                    f[:, sub] = c
                    full.append(f)
                self._full = tuple(full)
        return self._full

    lo0 = property(lambda self: self.full[0])
    lo1 = property(lambda self: self.full[1])
    hi0 = property(lambda self: self.full[2])
    hi1 = property(lambda self: self.full[3])

    @property
    def lo(self) -> "_Ragged":
        return self._envelopes()[0]

    @property
    def hi(self) -> "_Ragged":
        return self._envelopes()[1]

    def _envelopes(self) -> tuple["_Ragged", "_Ragged"]:
        # built once, whichever thread asks first (the others wait); the two sides on two
        # threads: about a second on a 12-vertex part
        with self._lock:
            if self._env is None:
                from ._threads import default_workers, thread_map

                sides = ((self.lo0, self.lo1, True), (self.hi0, self.hi1, False))
                self._env = tuple(thread_map(
                    lambda c: _Ragged(*_envelope(c[0], c[1], self.h_max, upper=c[2],
                                                 skip=self.bad)),
                    sides, min(2, default_workers())))
        return self._env

    def _compact(self):
        """The lines of :attr:`full` without the padding: lower-bound lines only for the
        (angle, edge) entries that are not ``bad`` (their bound is ``inf`` anyway), each
        side cut to its largest number of real lines when that drops at least half of the
        columns.  The max (min) of a set of lines is unchanged by dropping ``-inf``
        (``+inf``) padding, so the numbers are the same."""
        with self._lock:
            return self._compact_lines()

    def _compact_lines(self):
        """:meth:`_compact`, built on first use (the caller holds the lock)."""
        if getattr(self, "_cmp", None) is None:
            l0, l1, h0, h1 = self._lines          # on the edges ``sub``: the rest are bad
            sub = self._sub
            T, Es, K = l0.shape
            E = self.problem.n
            rows = np.flatnonzero(~self.bad.reshape(-1))
            at = np.full(E, -1)
            at[sub] = np.arange(sub.size)
            rows_sub = rows // E * Es + at[rows % E]

            def cut(c0, c1, sel, pad):
                c0, c1 = c0.reshape(T * Es, K)[sel], c1.reshape(T * Es, K)[sel]
                padded = c0 == pad
                n = max(1, K - int(padded.sum(-1).min())) if c0.size else 1
                if 2 * n > K:  # little padding: moving the lines would cost more than it saves
                    return c0, np.where(padded, 0.0, c1)
                if padded.all():  # no line at all (the upper bounds, usually)
                    return np.full((c0.shape[0], 1), pad), np.zeros((c0.shape[0], 1))
                # real lines first, in their order (a stable sort of a bool key is a
                # counting sort); the padding beyond them has c0 = pad, c1 = 0
                order = np.argsort(padded, axis=1, kind="stable")[:, :n]
                return np.take_along_axis(c0, order, 1), np.take_along_axis(c1, order, 1)

            L0, L1 = cut(l0, l1, rows_sub, -_INF)
            if self._upper:
                H0s, H1s = cut(h0, h1, np.arange(T * Es), _INF)
                n = H0s.shape[1]
                H0, H1 = np.full((T, E, n), _INF), np.zeros((T, E, n))
                H0[:, sub], H1[:, sub] = H0s.reshape(T, Es, n), H1s.reshape(T, Es, n)
                H0, H1 = H0.reshape(T * E, n), H1.reshape(T * E, n)
            else:  # no upper-bound line anywhere (the ordinary configuration)
                H0, H1 = np.full((T * E, 1), _INF), np.zeros((T * E, 1))
            self._cmp = (rows, L0, L1, H0, H1)
        return self._cmp

    def bounds_grouped(self, edge: np.ndarray, d_A_prime: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) of shape (N, T) for N pairs on the whole grid, grouped by d_A'.

        ``edge`` (N, T) 0-based edges under A, ``d_A_prime`` (N,).  Each distinct d_A'
        is evaluated once on every angle and edge (all lines, no pruning: the max of the
        same lines as :meth:`bounds`, so the same numbers), then gathered; cheaper than
        :meth:`bounds` when few distinct d_A' serve many pairs (the sampler).
        """
        N, T = edge.shape
        u, inv = np.unique(d_A_prime, return_inverse=True)
        U, E = u.size, self.problem.n
        ind = ~self.direct
        j = self.idx[ind]
        rows_lo, L0, L1, H0, H1 = self._compact()
        LO = np.full((U, T, E), np.nan)     # each distinct d_A' on every angle and edge
        HI = np.full((U, T, E), np.nan)
        if np.any(ind):
            shape = (U,) + self.bad.shape
            lo_all = np.full((U, self.bad.size), _INF)
            lo_all[:, rows_lo] = np.stack([(L0 + L1 * d).max(-1) for d in u])
            LO[:, ind] = lo_all.reshape(shape)[:, j]
            HI[:, ind] = np.stack([(H0 + H1 * d).min(-1) for d in u]).reshape(shape)[:, j]
        if np.any(self.direct):
            for g, d in enumerate(u):
                rb = rolling_bounds(self.problem, self.theta[self.direct], np.full(
                    int(self.direct.sum()), d), self.fr)
                LO[g, self.direct], HI[g, self.direct] = rb.lo, rb.hi
        flat = (inv.reshape(-1, 1) * T + np.arange(T)[None, :]) * E + edge
        return LO.reshape(-1)[flat], HI.reshape(-1)[flat]

    def bounds(self, it: np.ndarray, edge: np.ndarray, d_A_prime: np.ndarray, *,
               prune: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) for angles ``theta[it]``, edges and A' heights (arrays of one shape).

        ``prune=False`` evaluates all lines instead of the pruned envelopes (the same
        numbers; cheaper when the envelopes are not built yet and the queries are few).
        """
        lo = np.empty(it.shape)
        hi = np.empty(it.shape)
        d = self.direct[it]
        if np.any(d):
            rb = rolling_bounds(self.problem, self.theta[it[d]], d_A_prime[d], self.fr,
                                edge=edge[d])
            lo[d], hi[d] = rb.lo[:, 0], rb.hi[:, 0]
        inside = (d_A_prime >= 0) & (d_A_prime <= self.h_max)
        if not prune:
            inside = np.zeros(it.shape, dtype=bool)
        sel = np.flatnonzero(~d & inside)
        if sel.size:
            # flat (angle, edge) rows: 2-D fancy indexing costs several times more
            r = self.idx[it.reshape(-1)[sel]] * self.problem.n + edge.reshape(-1)[sel]
            h = d_A_prime.reshape(-1)[sel]
            lo.reshape(-1)[sel] = np.where(self.bad.reshape(-1)[r], _INF, self.lo.max(r, h))
            hi.reshape(-1)[sel] = -self.hi.max(r, h, negate=True)
        sel = np.flatnonzero(~d & ~inside)
        l0, l1, h0, h1 = self.full
        step = max(1, 4_000_000 // max(1, l0.shape[-1]))
        for a in range(0, sel.size, step):  # blocks: (queries, lines) arrays stay small
            q = sel[a:a + step]
            j, e, h = self.idx[it[q]], edge[q], d_A_prime[q][:, None]
            lo[q] = np.where(self.bad[j, e], _INF, (l0[j, e] + l1[j, e] * h).max(-1))
            hi[q] = (h0[j, e] + h1[j, e] * h).min(-1)
        return lo, hi


class _Ragged:
    """Lines ``c0 + c1 h`` per (angle, edge), stored flat; evaluates their max per query."""

    def __init__(self, c0: np.ndarray, c1: np.ndarray):
        T, E, K = c0.shape
        fin = np.isfinite(c0).reshape(T * E, K)
        self.count = fin.sum(-1)
        self.start = np.concatenate([[0], np.cumsum(self.count)[:-1]])
        self.c0 = c0.reshape(T * E, K)[fin]
        self.c1 = c1.reshape(T * E, K)[fin]
        self.E = E

    def max(self, r: np.ndarray, h: np.ndarray, *, negate: bool = False) -> np.ndarray:
        """The max of the lines of flat rows ``r = j * E + e`` (angle row j, edge e) at
        ``h`` (-inf: no line); ``negate``: of the lines negated."""
        n = self.count[r]
        out = np.full(r.shape, -_INF)
        has = n > 0
        if not np.any(has):
            return out
        q = np.flatnonzero(has)
        sg = -1.0 if negate else 1.0
        # blocks of queries holding about 2M lines in all: bounded temporaries
        cum = np.cumsum(n[q])
        cuts = np.searchsorted(cum, np.arange(2_000_000, int(cum[-1]), 2_000_000))
        for blk in np.split(q, np.unique(cuts)):
            if not blk.size:
                continue
            rr, nn, hh = r[blk], n[blk], h[blk]
            seg = np.concatenate([[0], np.cumsum(nn)[:-1]])
            idx = np.repeat(self.start[rr] - seg, nn) + np.arange(nn.sum())
            v = sg * (self.c0[idx] + self.c1[idx] * np.repeat(hh, nn))
            out[blk] = np.maximum.reduceat(v, seg)
        return out


def _envelope(c0: np.ndarray, c1: np.ndarray, h_max: float, *, upper: bool,
              skip: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Drop lines ``c0 + c1 h`` (last axis) that are never the max (min) on [0, h_max].

    Identical lines are kept once.  Then, per row, a walk along the upper envelope: from
    the top line at h = 0 to the line that overtakes it first (the steepest on ties),
    until past ``h_max``; slopes rise strictly, so it ends.  The max minus one line is
    piecewise linear with kinks only at the walk's breakpoints, so a line that is the max
    somewhere is the max at a breakpoint or an end: every line within 1e-9 (relative) of
    the max there is kept, which makes the walk's own round-off harmless.  ``skip`` (T, E)
    marks entries whose lines are never used.  Returns the kept lines, padded to their
    largest count per row.

    Examples
    --------
    >>> c0, c1 = np.array([[0.0, 1.0, -5.0, -1.0]]), np.array([[1.0, 0.0, 2.0, 0.0]])
    >>> k0, k1 = _envelope(c0, c1, 10.0, upper=True)   # line 3 is never the max
    >>> sorted(zip(k0[0].tolist(), k1[0].tolist()))
    [(-5.0, 2.0), (0.0, 1.0), (1.0, 0.0)]
    """
    sgn = 1.0 if upper else -1.0
    shape = c0.shape
    K = shape[-1]
    ok = np.isfinite(c0)
    if skip is not None:
        ok &= ~skip[..., None]
    ok = ok.reshape(-1, K)
    A0 = np.where(ok, sgn * c0.reshape(-1, K), -np.inf)       # now always an upper envelope
    A1 = np.where(ok, sgn * c1.reshape(-1, K), 0.0)
    rows = np.flatnonzero(ok.any(axis=1))
    keep = np.zeros(ok.shape, dtype=bool)
    if rows.size:
        # identical lines (friction values that a bound does not depend on): keep one
        z = np.where(ok[rows], A0[rows] + 1j * A1[rows], np.inf)
        order = np.argsort(z, axis=-1)
        zs = np.take_along_axis(z, order, -1)
        dup = np.zeros(zs.shape, dtype=bool)
        dup[:, 1:] = (np.isclose(zs[:, 1:].real, zs[:, :-1].real, rtol=1e-12, atol=1e-12)
                      & np.isclose(zs[:, 1:].imag, zs[:, :-1].imag, rtol=1e-12, atol=1e-12))
        first = np.ones(zs.shape, dtype=bool)
        np.put_along_axis(first, order, ~dup, -1)
        ok[rows] &= first
        A0[rows] = np.where(ok[rows], A0[rows], -np.inf)

        def mark(r: np.ndarray, h: np.ndarray) -> np.ndarray:
            y = A0[r] + A1[r] * h[:, None]
            top = y.max(axis=1, keepdims=True)
            near = (y >= top - 1e-9 * (1.0 + np.abs(top))) & ok[r]
            keep[r] |= near
            return near

        mark(rows, np.full(rows.size, float(h_max)))
        h = np.zeros(rows.size)
        cur = np.argmax(np.where(mark(rows, h), A1[rows], -np.inf), axis=1)
        while rows.size:
            r0, r1 = A0[rows, cur][:, None], A1[rows, cur][:, None]
            B0, B1 = A0[rows], A1[rows]
            with np.errstate(divide="ignore", invalid="ignore"):
                hs = np.where((B1 > r1) & ok[rows], (r0 - B0) / (B1 - r1), np.inf)
            hs = np.maximum(hs, h[:, None])
            hn = hs.min(axis=1)
            go = hn <= h_max
            rows, h, hs, B1 = rows[go], hn[go], hs[go], B1[go]
            if rows.size:
                mark(rows, h)
                tie = hs <= h[:, None] + 1e-12 * (1.0 + np.abs(h[:, None]))
                cur = np.argmax(np.where(tie, B1, -np.inf), axis=1)
    keep = keep.reshape(shape)
    K = max(1, int(keep.sum(axis=-1).max()))
    order = np.argsort(~keep, axis=-1, kind="stable")[..., :K]
    k0 = np.take_along_axis(np.where(keep, c0, -sgn * np.inf), order, -1)
    k1 = np.take_along_axis(np.where(keep, c1, 0.0), order, -1)
    return k0, k1


_TABLES: dict = {}
_TABLES_LOCK = threading.Lock()


_TABLE_MIN_PAIRS = 8  # a table costs about as much as a few pairs evaluated directly


def _cached_table(problem: Problem, theta: np.ndarray, friction: np.ndarray, *,
                  build: bool) -> RollingTable | None:
    key = (id(problem), theta.size, float(theta[-1]), friction.tobytes())
    with _TABLES_LOCK:   # one table per key, also when threads ask at once
        tab = _TABLES.get(key)
        if tab is not None and tab.problem is problem:
            return tab
        if not build:
            return None
        if len(_TABLES) > 32:
            _TABLES.clear()
        tab = _TABLES[key] = RollingTable(problem, theta, friction)
        return tab


def rolling_table(problem: Problem, theta: np.ndarray, friction: np.ndarray) -> RollingTable:
    """A cached :class:`RollingTable` for this problem, grid and friction values."""
    return _cached_table(problem, theta, friction, build=True)


def _poles_in_box(problem: Problem, theta: np.ndarray, mu_s: np.ndarray, mu_t: np.ndarray
                  ) -> np.ndarray:
    """Angles at which some friction value in the box puts P0 or P2 at infinity.

    P0 runs off when the A' and P force lines are parallel
    (``phi + sigma alpha_t - alpha_s = 0 mod pi``, the zero of eq. 9's denominator), P2
    when the A' line is vertical (``phi + sigma alpha_t = 0 mod pi``).  Near such a
    friction value the rolling bound is unbounded, so a grid could step over it: the
    rolling mode cannot be guaranteed for the whole box at that angle.  (P1 runs off at
    ``mu_s = 0``, a corner the grid always holds.)
    """
    a_s = np.arctan(mu_s)
    a_t = np.arctan(mu_t)
    s_lo, s_hi = float(a_s.min()), float(a_s.max())
    t_lo, t_hi = float(a_t.min()), float(a_t.max())
    phi = problem.omega + theta
    sigma = np.where(np.cos(phi) < 0, 1.0, -1.0)
    # range of phi + sigma*alpha_t - alpha_s over the box, and of phi + sigma*alpha_t
    q_lo = phi + np.where(sigma > 0, t_lo, -t_hi)
    q_hi = phi + np.where(sigma > 0, t_hi, -t_lo)
    if s_lo == s_hi and t_lo == t_hi:
        return np.zeros(theta.shape, dtype=bool)  # exact friction: poles have measure zero

    def hits_multiple_of_pi(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        return np.floor(hi / np.pi) >= np.ceil(lo / np.pi)

    return hits_multiple_of_pi(q_lo - s_hi, q_hi - s_lo) | hits_multiple_of_pi(q_lo, q_hi)


def rolling_function(problem: Problem, theta: float | np.ndarray, d_A_prime: float, *,
                     mu_s: float | None = None, mu_t: float | None = None,
                     cone: str = "left", truncate: bool = False) -> np.ndarray:
    """The paper's rolling function ``H_i^*(theta)`` (or ``H_i`` with ``truncate``), mm.

    With ``mu_s``/``mu_t`` given, for that exact friction; otherwise the worst case over
    the problem's friction bounds.  ``truncate=True`` applies eq. (12): ``H_i = 0`` where
    ``V_i(theta) > H_i^*``.  Shape (T, n); NaN on invisible edges.

    Examples
    --------
    >>> from gripalign_opt import load_problem
    >>> p = load_problem("fig11")
    >>> H = rolling_function(p, np.radians(10.0), 5.0, mu_s=0.1763, mu_t=0.0875)
    >>> bool(np.isfinite(H[0, 1]) and H[0, 1] > 0)   # e2 needs a minimum height
    True
    """
    fr = None
    if mu_s is not None or mu_t is not None:
        ms = problem.friction.mu_s_max if mu_s is None else mu_s
        mt = problem.friction.mu_t_max if mu_t is None else mu_t
        fr = np.array([[ms, mt]])
    H = rolling_bounds(problem, theta, d_A_prime, fr, cone=cone).lo
    vis = np.sin(edge_angles(problem, theta)) > 1e-12
    H = np.where(vis, H, np.nan)
    if truncate:
        H = np.where(vertex_functions(problem, theta) > H, 0.0, H)
    return H


def rolling_multipliers(problem: Problem, theta: float, d_A_prime: float, d_A: float,
                        mu_s: float, mu_t: float, side: float = 1.0) -> np.ndarray | None:
    """Force magnitudes ``(c, a, p)`` at A, A', P for one configuration (weight = 1).

    A brute-force 3x3 solve used to check :func:`rolling_bounds`; ``None`` when the
    tip misses the part.  ``side`` picks the toppling cone edge (+1 = the paper's f_l).
    """
    th = np.array([theta])
    ch = chord(problem, th, d_A)
    e = int(ch.edge_right[0])
    if e < 0:
        return None
    Wa, Wp, b = _mode_wrenches(problem, th, d_A_prime, np.array([mu_s]), np.array([mu_t]))
    xi = theta + problem.psi[e]
    g = xi + np.pi / 2 + side * math.atan(mu_t)
    f = np.array([math.cos(g), math.sin(g)])
    pA = np.array([ch.x_right[0], d_A])
    WA = np.array([f[0], f[1], pA[0] * f[1] - pA[1] * f[0]])
    M = np.column_stack([WA, Wa[0, 0], Wp[0, 0]])
    return np.linalg.solve(M, b[0, 0])


def theta_E(problem: Problem, d_A_prime: float, friction: np.ndarray | None = None) -> float:
    """Critical angle beyond which the part falls away from A (eq. 14, corrected), rad.

    The first angle at which the gravity line passes through P0, the meeting point of
    the A' and P force lines (``det[b, W_A', W_P] = 0``): there A' and P alone hold the
    part.  Worst (smallest) case over the friction values; ``theta_l`` if none.
    With ``mu_s = 0`` in the bounds this is ``theta_C``.
    """
    return float(theta_E_many(problem, np.array([float(d_A_prime)]), friction)[0])


_E_GRID = 1441


def _theta_E_coefficients(problem: Problem, theta: np.ndarray, fr: np.ndarray
                          ) -> tuple[np.ndarray, np.ndarray]:
    """``det[b, W_A', W_P] = c0 + d_A' c1`` at angles ``theta`` (...,) and friction values
    (M, 2): returns (c0, c1) of shape (..., M).

    With ``b = (0, 1, t)``, ``W_P = (-sin a_s, cos a_s, 0)`` and
    ``W_A' = (cos beta, sin beta, d_A' (cot(phi) sin beta - cos beta))`` (the A' contact
    at ``(d_A' cot(phi), d_A')``, see :func:`_mode_wrenches`), the determinant is
    ``t (cos beta cos a_s + sin beta sin a_s) - d_A' sin a_s (cot(phi) sin beta - cos beta)``.
    """
    return _det_coefficients(problem, np.asarray(theta, dtype=float)[..., None], fr[:, 0],
                             fr[:, 1])


def _det_coefficients(problem: Problem, th: np.ndarray, mu_s: np.ndarray, mu_t: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray]:
    """(c0, c1) of :func:`_theta_E_coefficients` for broadcasting angles and friction."""
    phi = problem.omega + th
    alpha_s = np.arctan(mu_s)
    sigma = np.where(np.cos(phi) < 0, 1.0, -1.0)
    if np.ndim(mu_t) == 1 and np.shape(th)[-1:] == (1,):   # a grid of angles x values
        cb, sb = _cos_sin_per_mu(phi - np.pi / 2, sigma, mu_t)
    else:
        beta = phi - np.pi / 2 + sigma * np.arctan(mu_t)
        cb, sb = np.cos(beta), np.sin(beta)
    t = problem.rho * np.cos(problem.eta + th)
    c0 = t * (cb * np.cos(alpha_s) + sb * np.sin(alpha_s))
    c1 = -np.sin(alpha_s) * (np.cos(phi) / np.sin(phi) * sb - cb)
    return c0, c1


_E_GRIDS: dict = {}


def _theta_E_grid(problem: Problem, fr: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The scan grid of :func:`theta_E_many` and the coefficients on it, kept per problem
    object and friction values (they depend on nothing else): (G,), (M, G), (M, G), the
    angles last so that the scan runs along contiguous memory."""
    key = (id(problem), fr.shape, fr.tobytes())
    hit = _E_GRIDS.get(key)
    if hit is not None and hit[0] is problem:
        return hit[1]
    grid = np.linspace(0.0, problem.theta_l * (1 - 1e-9), _E_GRID)
    val = (grid, *(np.ascontiguousarray(c.T) for c in _theta_E_coefficients(problem, grid, fr)))
    if len(_E_GRIDS) > 32:
        _E_GRIDS.clear()
    _E_GRIDS[key] = (problem, val)
    return val


def theta_E_many(problem: Problem, d_A_prime: np.ndarray, friction: np.ndarray | None = None
                 ) -> np.ndarray:
    """:func:`theta_E` for many A' heights at once (rad), shape like ``d_A_prime``.

    The sign of ``det[b, W_A', W_P]`` (affine in d_A', :func:`_theta_E_coefficients`) is
    scanned on a grid of 1441 angles in ``[0, theta_l)``; the earliest sign change over
    the friction values is then refined to a bracket of 1e-13 rad (vectorised Illinois
    iteration).  Each height's value depends on that height alone, not on the batch.
    """
    fr = problem.friction.grid() if friction is None else np.atleast_2d(friction)
    d = np.atleast_1d(np.asarray(d_A_prime, dtype=float)).reshape(-1)
    U, M = d.size, fr.shape[0]
    out = np.full(U, problem.theta_l, dtype=float)
    if U == 0:
        return out
    grid, g0, g1 = _theta_E_grid(problem, fr)                        # (G,), (M, G)
    G = grid.size
    first = np.empty((U, M), dtype=np.int64)
    zero0 = np.empty(U, dtype=bool)
    step = max(1, 2_000_000 // (G * M))
    for a in range(0, U, step):
        b = min(U, a + step)
        sg = np.sign(g0[None] + d[a:b, None, None] * g1[None])    # (u, M, G)
        zero0[a:b] = np.any(sg[:, :, 0] == 0, axis=1)
        flips = sg != sg[:, :, :1]
        first[a:b] = np.where(flips.any(axis=2), np.argmax(flips, axis=2), G)
    k = first.min(axis=1)                                        # (U,)
    cand_u, cand_m = np.nonzero((first == k[:, None]) & (k[:, None] < G))
    if cand_u.size:
        kk = k[cand_u]
        dd = d[cand_u]
        frc = fr[cand_m]

        def f_sub(t: np.ndarray, rows: np.ndarray) -> np.ndarray:
            return _det_rows(problem, t, dd[rows], frc[rows])

        a_t, b_t = grid[kk - 1].copy(), grid[kk].copy()
        rows_all = np.arange(a_t.size)
        fa, fb = f_sub(a_t, rows_all), f_sub(b_t, rows_all)
        root = 0.5 * (a_t + b_t)
        live = np.ones(a_t.size, dtype=bool)
        # Illinois (modified regula falsi): bracketing like bisection, superlinear like
        # the secant; stops at a bracket of 1e-13 rad or an exact zero
        for _ in range(100):
            live &= np.abs(b_t - a_t) > 1e-13
            if not live.any():
                break
            li = np.flatnonzero(live)
            with np.errstate(invalid="ignore", divide="ignore"):
                c = (a_t[li] * fb[li] - b_t[li] * fa[li]) / (fb[li] - fa[li])
            lo_c = np.minimum(a_t[li], b_t[li])
            hi_c = np.maximum(a_t[li], b_t[li])
            c = np.where(np.isfinite(c) & (c > lo_c) & (c < hi_c), c, 0.5 * (lo_c + hi_c))
            fc = f_sub(c, li)
            hit = fc == 0
            flip = np.sign(fc) != np.sign(fb[li])
            # the bracket is [b, c] after a sign change, else [a, c] with f(a) halved
            na = np.where(flip, b_t[li], a_t[li])
            nfa = np.where(flip, fb[li], 0.5 * fa[li])
            a_t[li], fa[li], b_t[li], fb[li] = na, nfa, c, fc
            root[li] = np.where(hit, c, 0.5 * (na + c))
            live[li[hit]] = False
        np.minimum.at(out, cand_u, root)
    out[zero0] = 0.0
    return out.reshape(np.shape(d_A_prime)) if np.ndim(d_A_prime) else out


def _det_rows(problem: Problem, t: np.ndarray, d: np.ndarray, fr: np.ndarray) -> np.ndarray:
    """``det[b, W_A', W_P]`` row by row: angle ``t[i]``, height ``d[i]``, friction ``fr[i]``."""
    c0, c1 = _det_coefficients(problem, t, fr[:, 0], fr[:, 1])
    return c0 + d * c1


def toppling_slacks(problem: Problem, theta: np.ndarray, d_A: np.ndarray | float,
                    d_A_prime: np.ndarray | float, friction: np.ndarray | None = None
                    ) -> dict[str, np.ndarray]:
    """Slacks (mm) of conditions (15) and (16) along ``theta`` for tips at d_A, d_A'.

    Returns a dict of arrays of shape (T,): ``edge`` (0-based edge of A, -1 if missed),
    ``s15`` = min(h - H_lo, H_hi - h) on that edge, ``s16`` = max_i V_i - h.
    """
    th = _theta(theta)
    h = np.broadcast_to(np.asarray(d_A, dtype=float), th.shape)
    e = chord(problem, th, h).edge_right
    rb = rolling_bounds(problem, th, d_A_prime, friction, edge=np.maximum(e, 0))
    s15 = np.where(e >= 0, np.minimum(h - rb.lo[:, 0], rb.hi[:, 0] - h), -_INF)
    s16 = vertex_functions(problem, th).max(axis=1) - h
    return {"edge": e, "s15": s15, "s16": s16}


def toppling_slacks_grid(problem: Problem, theta: np.ndarray, d_A: np.ndarray,
                         d_A_prime: np.ndarray, friction: np.ndarray | None = None, *,
                         table: bool | None = None, prune: bool | None = None
                         ) -> dict[str, np.ndarray]:
    """:func:`toppling_slacks` for N tip pairs on one theta grid; arrays of shape (N, T).

    With ``table`` (default: when N is large) a cached :class:`RollingTable` is built or
    reused, so many pairs on one grid cost little; the numbers are the same.  With
    ``table=True`` the table's pruned envelopes are built and used unless ``prune=False``
    (then each query evaluates all lines, or each distinct d_A' is evaluated once when few
    serve many pairs).
    """
    # the edge under A depends on its height only
    e = _right_chords(problem, theta, d_A)[0]
    return _toppling_slacks_on(problem, theta, d_A, d_A_prime, friction, e, table=table,
                               prune=prune)


def _toppling_slacks_on(problem: Problem, theta: np.ndarray, d_A: np.ndarray,
                        d_A_prime: np.ndarray, friction: np.ndarray | None, edge: np.ndarray,
                        *, table: bool | None = None, prune: bool | None = None
                        ) -> dict[str, np.ndarray]:
    """:func:`toppling_slacks_grid` given the edge under A, ``edge`` (N, T) (a caller that
    has the chords already need not compute them twice)."""
    fr = problem.friction.grid() if friction is None else np.atleast_2d(friction)
    N, T = d_A.size, theta.size
    e = np.asarray(edge).reshape(N, T)
    tab = _cached_table(problem, theta, fr,
                        build=N >= _TABLE_MIN_PAIRS if table is None else table)
    # the window engine on many pairs: per query, on the pruned envelopes (a few lines
    # each; building them costs about a second) once asked for or built
    pruned = tab is not None and ((table is True and prune is not False) or tab._env is not None)
    if tab is not None and not pruned and np.unique(d_A_prime).size * problem.n <= N:
        # few distinct d_A' serve many pairs (the sampler, the judge): evaluate each once
        # on every angle and edge, without building the envelopes
        lo, hi = tab.bounds_grouped(np.maximum(e, 0), d_A_prime)
    else:
        it = np.tile(np.arange(T), N)
        hp = np.repeat(d_A_prime, T)
        ee = np.maximum(e, 0).reshape(-1)
        if tab is None:  # a few pairs: building the table would cost more than it saves
            rb = rolling_bounds(problem, np.tile(theta, N), hp, fr, edge=ee)
            lo, hi = rb.lo[:, 0], rb.hi[:, 0]
        else:
            lo, hi = tab.bounds(it, ee, hp, prune=pruned)
        lo, hi = lo.reshape(N, T), hi.reshape(N, T)
    h = d_A[:, None]
    s15 = np.where(e >= 0, np.minimum(h - lo, hi - h), -_INF)
    s16 = vertex_functions(problem, theta).max(axis=1)[None, :] - h
    return {"edge": e, "s15": s15, "s16": s16}


def pushing_slack(problem: Problem, d_A_prime: float | np.ndarray,
                  friction: np.ndarray | None = None) -> np.ndarray:
    """Slack (mm) of the pushing phase: A' alone slides the part without tipping it.

    Before A touches, A' pushes the resting part to the right at height ``d_A'`` on e_n.
    The part slides (table force on its cone edge, N >= 0) and must not tip over v2:
    ``f * tau_v2(d) + tau_gravity >= 0`` with the A' force ``f d`` on the cone edge that
    opposes the slip of a tipping motion (formulations/pushing_phase.md).  The slack is
    ``h* - d_A'`` where ``h*`` is the tipping height; ``-inf`` if the push wedges the
    part into the table.  Worst case over the friction values.  Shape like ``d_A_prime``.

    Examples
    --------
    A 20 mm wide block pushed on its vertical side: ``h* = w mu_t + (w/2)(1 - mu_s mu_t)/mu_s``.

    >>> from gripalign_opt.problem import Problem, Friction
    >>> blk = Problem("block", [[0, 0], [20, 0], [20, 50], [0, 50]], [10, 25], 0.3,
    ...               Friction(0.5, 0.2, 0.2))
    >>> float(pushing_slack(blk, 0.0, np.array([[0.5, 0.2]]))[()])  # h* = 4 + 18
    22.0
    """
    fr = problem.friction.grid() if friction is None else np.atleast_2d(friction)
    h = np.asarray(d_A_prime, dtype=float)
    hh = h[..., None]
    mu_s, mu_t = fr[:, 0], fr[:, 1]
    om = problem.omega
    x2 = problem.vertices[1, 0]
    t0 = problem.com[0]
    n = np.array([math.sin(om), -math.cos(om)])      # inward normal of e_n
    tg = np.array([-math.cos(om), -math.sin(om)])    # v_n -> P
    qx, qz = hh * math.cos(om) / math.sin(om), hh
    vx, vz = qz, x2 - qx                              # clockwise rotation about v2
    slip = (vx * tg[0] + vz * tg[1]) - (vx * n[0] + vz * n[1]) * tg[0] / n[0]
    sgn = np.sign(slip)
    dx = n[0] - sgn * mu_t * tg[0]
    dz = n[1] - sgn * mu_t * tg[1]
    nrm = np.hypot(dx, dz)
    dx, dz = dx / nrm, dz / nrm
    den = dx + mu_s * dz
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.where(den > 0, mu_s / den, np.inf)
        N = 1.0 - f * dz
        tau = f * ((qx - x2) * dz - qz * dx) + (x2 - t0)          # about v2
        slope = f * (math.cos(om) / math.sin(om) * dz - dx)        # d tau / d h
        slack = np.where(slope < 0, tau / -slope, np.where(tau >= 0, _INF, -_INF))
        slack = np.where(f == 0, _INF, slack)
    slack = np.where((den > 0) & (N >= 0), slack, -_INF)
    return slack.min(axis=-1)
