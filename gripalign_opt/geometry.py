"""Geometric functions of the part as it turns about P (formulations/geometry.md).

All functions are vectorised over ``theta`` (rad, any shape broadcast to 1-D) and work in
the canonical frame (mm).  Names follow the paper: ``X_i, Z_i`` rotated vertices,
``V_i(theta)`` vertex functions, ``R(theta)`` radius function, ``xi_i = theta + psi_i``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .problem import Problem

__all__ = [
    "rotated_vertices",
    "vertex_functions",
    "radius_function",
    "com_position",
    "edge_angles",
    "visible_edges",
    "Chord",
    "chord",
    "chord_grid",
    "theta_T",
    "theta_T_many",
]


def _theta(theta: float | np.ndarray) -> np.ndarray:
    return np.atleast_1d(np.asarray(theta, dtype=float))


def rotated_vertices(problem: Problem, theta: float | np.ndarray) -> np.ndarray:
    """Vertices after a pure rotation by ``theta`` about P: ``(X_i, Z_i)``.

    ``X_i = x_i cos(theta) - z_i sin(theta)``, ``Z_i = x_i sin(theta) + z_i cos(theta)``.

    Returns
    -------
    ndarray, shape (n_theta, n, 2), mm

    Examples
    --------
    >>> from gripalign_opt import load_problem
    >>> p = load_problem("fig11")
    >>> rotated_vertices(p, np.pi / 2)[0, 1].round(6)  # v2 = (51.2, 0) turned a quarter
    array([ 0. , 51.2])
    """
    th = _theta(theta)
    c, s = np.cos(th)[:, None], np.sin(th)[:, None]
    x, z = problem.vertices[:, 0][None, :], problem.vertices[:, 1][None, :]
    return np.stack([x * c - z * s, x * s + z * c], axis=-1)


def vertex_functions(problem: Problem, theta: float | np.ndarray) -> np.ndarray:
    """``V_i(theta)``: height of each vertex (mm), shape (n_theta, n)."""
    return rotated_vertices(problem, theta)[..., 1]


def com_position(problem: Problem, theta: float | np.ndarray) -> np.ndarray:
    """COM after rotation, shape (n_theta, 2) (mm); ``x = t = rho cos(eta + theta)``."""
    th = _theta(theta)
    return np.stack([problem.rho * np.cos(problem.eta + th),
                     problem.rho * np.sin(problem.eta + th)], axis=-1)


def radius_function(problem: Problem, theta: float | np.ndarray) -> np.ndarray:
    """``R(theta)``: height of the COM (mm), shape (n_theta,).

    Examples
    --------
    >>> from gripalign_opt import load_problem
    >>> p = load_problem("fig11")
    >>> abs(float(radius_function(p, p.theta_C)[0]) - p.rho) < 1e-9  # COM above P
    True
    """
    return com_position(problem, theta)[:, 1]


def edge_angles(problem: Problem, theta: float | np.ndarray) -> np.ndarray:
    """``xi_i = theta + psi_i`` (rad), shape (n_theta, n)."""
    return _theta(theta)[:, None] + problem.psi[None, :]


def visible_edges(problem: Problem, theta: float | np.ndarray) -> np.ndarray:
    """Edges seen from +X: ``0 < xi_i mod 2pi < pi``; bool, shape (n_theta, n)."""
    return np.sin(edge_angles(problem, theta)) > 1e-12


class Chord(NamedTuple):
    """Where a horizontal line at height ``h`` meets the part (canonical, mm).

    ``x_right``/``x_left`` are NaN where the line misses the part; ``edge_*`` are 0-based
    edge indices (-1 where missed); ``w_*`` the distance along the edge from its start.
    """

    x_right: np.ndarray
    edge_right: np.ndarray
    w_right: np.ndarray
    x_left: np.ndarray
    edge_left: np.ndarray
    w_left: np.ndarray


def chord_grid(problem: Problem, theta: np.ndarray, h: np.ndarray) -> Chord:
    """:func:`chord` for heights ``h`` of shape (N, T) on one theta grid (T,).

    The same numbers as ``chord(problem, np.tile(theta, N), h.ravel())`` (reshaped to
    (N, T)), with the vertices rotated once per angle.
    """
    P = rotated_vertices(problem, theta)[None]          # (1, T, n, 2)
    return _chord_from(problem, P, np.asarray(h, dtype=float))


def _right_chords(problem: Problem, theta: np.ndarray, h: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Right chord end at N heights ``h`` on a theta grid: ``(edge_right, x_right)``, each
    (N, T); one chord per distinct height (tips at one height share it)."""
    uh, inv = np.unique(h, return_inverse=True)
    x, e = _chord_end(rotated_vertices(problem, theta)[None],
                      np.broadcast_to(uh[:, None], (uh.size, theta.size)), "right")
    inv = inv.reshape(-1)
    return e[inv], x[inv]


def _chord_from(problem: Problem, P: np.ndarray, h: np.ndarray) -> Chord:
    out = []
    for side in ("right", "left"):
        out += _chord_end(P, h, side, lengths=problem.lengths)
    return Chord(*out)


def _chord_end(P: np.ndarray, h: np.ndarray, side: str, *, lengths: np.ndarray | None = None
               ) -> tuple[np.ndarray, ...]:
    """One end of the chord at heights ``h`` on rotated vertices ``P`` (..., n, 2), the
    leading shape of ``P`` broadcasting to that of ``h``: ``(x, edge)``, the right end on
    a visible edge (its lower vertex excluded) or the left one on an invisible edge; NaN
    and -1 where the height misses the part.  With the edge ``lengths`` (n,) also ``w``,
    the distance along the edge (NaN on a miss)."""
    h = np.asarray(h, dtype=float)
    lead = P.shape[:-2]
    n = P.shape[-2]
    Pn = np.concatenate([P[..., 1:, :], P[..., :1, :]], axis=-2)   # np.roll, less overhead
    za, zb = P[..., 1], Pn[..., 1]
    ax, bx = P[..., 0], Pn[..., 0]
    dz = zb - za
    # the edge condition as two bounds per edge: an edge of the other kind gets bounds no
    # height passes (NaN heights pass none)
    if side == "right":
        lo = np.where(dz > 0, za, np.inf)
        hi = np.where(dz > 0, zb, -np.inf)
        mask = (lo < h[..., None]) & (h[..., None] <= hi)
    else:
        lo = np.where(dz < 0, zb, np.inf)
        hi = np.where(dz < 0, za, -np.inf)
        mask = (lo <= h[..., None]) & (h[..., None] < hi)
    # the first edge that holds the height, and whether there is one: the mask at that
    # edge (a gather; ``any`` along the short edge axis costs several times more)
    first = np.argmax(mask, axis=-1)
    any_ = mask.reshape(-1)[np.arange(first.size) * n + first.reshape(-1)].reshape(first.shape)
    e = np.where(any_, first, -1)
    # gather the chosen edge's numbers by flat index (rows of P broadcast to h's shape)
    rows = np.broadcast_to(np.arange(int(np.prod(lead))).reshape(lead), h.shape)
    flat = rows * n + first
    zae, dze, axe, bxe = (v.reshape(-1)[flat] for v in (za, dz, ax, bx))
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (h - zae) / dze
    x = np.where(any_, axe + s * (bxe - axe), np.nan)
    if lengths is None:
        return x, e
    return x, e, np.where(any_, s * lengths[np.maximum(e, 0)], np.nan)


def chord(problem: Problem, theta: float | np.ndarray, h: float | np.ndarray) -> Chord:
    """Ends of the chord of the rotated part at height ``h``.

    The right end lies on a visible edge (where the right jaw's tips touch), the left end
    on an invisible one.  ``theta`` and ``h`` broadcast to shape (n_theta,).

    Examples
    --------
    >>> from gripalign_opt import load_problem
    >>> p = load_problem("fig11")
    >>> c = chord(p, 0.0, 10.0)
    >>> round(float(c.x_right[0]), 4), int(c.edge_right[0])  # on e2 = v2 -> v3
    (53.4552, 1)
    """
    th = _theta(theta)
    h = np.broadcast_to(np.asarray(h, dtype=float), np.broadcast_shapes(th.shape, np.shape(h)))
    th = np.broadcast_to(th, h.shape)
    return _chord_from(problem, rotated_vertices(problem, th), h)


def theta_T(problem: Problem, d_A_prime: float) -> float:
    """Critical angle where the COM is directly above A' (eq. 1), rad.

    Solves ``rho cos(eta + theta) = d_A' / tan(omega + theta)`` for the first root in
    ``(0, theta_l)``; returns ``theta_l`` when the COM never passes A'.
    """
    return float(theta_T_many(problem, np.array([float(d_A_prime)]))[0])


def theta_T_many(problem: Problem, d_A_prime: np.ndarray) -> np.ndarray:
    """:func:`theta_T` for many A' heights (rad): the sign scan on a 721-angle grid, then
    bisection in the first bracketing interval, both vectorised over the heights, to
    1e-13 rad.

    Bisection rather than scipy's ``brentq``: one numpy loop for all heights instead of a
    Python call per height, and ``import scipy.optimize`` (0.2 s) stays out of the
    package's import, which every process pays (the optimiser's helper at its boot).

    Examples
    --------
    >>> from gripalign_opt import load_problem
    >>> p = load_problem("fig11")
    >>> t = theta_T_many(p, np.array([4.0, 20.0]))
    >>> bool(np.all((t > 0) & (t <= p.theta_l)))
    True
    """
    rho, eta, om = problem.rho, problem.eta, problem.omega

    def f(t: np.ndarray, d: np.ndarray) -> np.ndarray:
        return rho * np.cos(eta + t) - d / np.tan(om + t)     # eq. (1), > 0 before theta_T

    d = np.atleast_1d(np.asarray(d_A_prime, dtype=float)).reshape(-1)
    hi = problem.theta_l * (1 - 1e-9)
    grid = np.linspace(0.0, hi, 721)
    vals = f(grid[None, :], d[:, None])
    out = np.full(d.size, problem.theta_l)
    neg = vals <= 0
    out[neg[:, 0]] = 0.0
    rows = np.flatnonzero(~neg[:, 0] & neg.any(axis=1))
    if rows.size:
        k = np.argmax(neg[rows], axis=1)
        a, b, dr = grid[k - 1], grid[k], d[rows]
        # f(a) > 0 >= f(b): halve until the bracket is below 1e-13 rad (at most ~34 steps)
        for _ in range(60):
            if np.max(b - a) <= 1e-13:
                break
            m = 0.5 * (a + b)
            pos = f(m, dr) > 0
            a, b = np.where(pos, m, a), np.where(pos, b, m)
        out[rows] = 0.5 * (a + b)
    return out
