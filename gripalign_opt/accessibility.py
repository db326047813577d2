"""Accessibility of the fixturing tips B and B' (formulations/accessibility.md).

Each jaw is rigid: B rides on the right jaw at ``x_AB`` from A, B' on the left jaw at
``x_A'B'`` from A'.  While A and A' drive the part, the horizontal gaps

    c_B(theta)  = r(d_A, theta) + x_AB - r(d_B, theta)
    c_B'(theta) = l(d_B', theta) - l(d_A', theta) - x_A'B'

(``r``/``l`` the right/left chord ends at a height) must stay positive until theta_d,
where both close.  That is the exact test.  The paper's test (Sec. V) asks instead that
the point at the fixturing height always moves toward its tip, ``dc/dtheta < 0``: a
sufficient condition, reported alongside.
"""

from __future__ import annotations

import numpy as np

from .geometry import _chord_end, _theta, chord, rotated_vertices
from .problem import Problem

__all__ = ["clearance_B", "clearance_B_prime", "chord_end_rate", "clearance_rates", "h_theta",
           "gap_grid"]


def gap(x_drive: np.ndarray, x_fix: np.ndarray, offset, side: str) -> np.ndarray:
    """Gap (mm) between a fixturing tip and the part from the chord ends at the driving
    and fixturing heights; ``+inf`` where the fixturing tip is above the part."""
    with np.errstate(invalid="ignore"):
        g = x_drive + offset - x_fix if side == "right" else x_fix - x_drive - offset
    return np.where(np.isnan(x_fix), np.inf, g)


def _rate_on_edge(X, Z, xi, h):
    """``dx/dtheta`` of the point at height h on the edge through (X, Z) at angle xi."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return -Z - X * np.cos(xi) / np.sin(xi) - (h - Z) / np.sin(xi) ** 2


def clearance_B(problem: Problem, theta: float | np.ndarray, d_A: float | np.ndarray,
                d_B: float | np.ndarray, x_AB: float) -> np.ndarray:
    """Horizontal gap (mm) between tip B and the part; ``+inf`` where B is above it.

    Examples
    --------
    >>> from gripalign_opt import load_problem
    >>> p = load_problem("fig11")
    >>> round(float(clearance_B(p, 0.0, 50.0, 10.0, 0.0)[0]), 4)  # both on e2: 40 * 12.9/57.2
    9.021
    """
    th = _theta(theta)
    return gap(chord(problem, th, d_A).x_right, chord(problem, th, d_B).x_right, x_AB, "right")


def clearance_B_prime(problem: Problem, theta: float | np.ndarray, d_A_prime: float | np.ndarray,
                      d_B_prime: float | np.ndarray, x_A_prime_B_prime: float) -> np.ndarray:
    """Horizontal gap (mm) between tip B' and the part; ``+inf`` where B' is above it."""
    th = _theta(theta)
    return gap(chord(problem, th, d_A_prime).x_left, chord(problem, th, d_B_prime).x_left,
               x_A_prime_B_prime, "left")


def chord_end_rate(problem: Problem, theta: float | np.ndarray, h: float | np.ndarray,
                   side: str) -> np.ndarray:
    """``d x / d theta`` (mm/rad) of the chord end at fixed height ``h``.

    On edge e_j: ``x = X_j + (h - Z_j) cot(xi_j)``, so
    ``dx/dtheta = -Z_j - X_j cot(xi_j) - (h - Z_j) / sin^2(xi_j)``
    (using ``dX_j/dtheta = -Z_j``, ``dZ_j/dtheta = X_j``) -- the corrected eq. (18).
    """
    th = _theta(theta)
    ch = chord(problem, th, h)
    e = ch.edge_right if side == "right" else ch.edge_left
    V = rotated_vertices(problem, th)
    rows = np.arange(th.size)
    ee = np.maximum(e, 0)
    X, Z = V[rows, ee, 0], V[rows, ee, 1]
    xi = th + problem.psi[ee]
    hh = np.broadcast_to(np.asarray(h, dtype=float), th.shape)
    return np.where(e >= 0, _rate_on_edge(X, Z, xi, hh), np.nan)


def clearance_rates(problem: Problem, theta: float | np.ndarray, d_A, d_A_prime, d_B, d_B_prime
                    ) -> tuple[np.ndarray, np.ndarray]:
    """``(dc_B/dtheta, dc_B'/dtheta)`` in mm/rad; negative means the tip is approached."""
    rB = chord_end_rate(problem, theta, d_A, "right") - chord_end_rate(problem, theta, d_B, "right")
    rBp = (chord_end_rate(problem, theta, d_B_prime, "left")
           - chord_end_rate(problem, theta, d_A_prime, "left"))
    return rB, rBp


def h_theta(problem: Problem, theta: float | np.ndarray, d_drive: float, edge: int,
            side: str) -> np.ndarray:
    """The paper's ``h_theta`` (eq. 19, corrected): height on edge ``edge`` (0-based)
    whose point has zero horizontal velocity relative to the driving tip.

    Right side: B needs ``d_B < h_theta``; left side: B' needs ``d_B' > h_theta``.
    """
    th = _theta(theta)
    R = chord_end_rate(problem, th, d_drive, side)
    V = rotated_vertices(problem, th)
    X, Z = V[:, edge, 0], V[:, edge, 1]
    xi = th + problem.psi[edge]
    # the rate is affine in h with slope -1/sin^2(xi): solve rate(h) = R
    return Z + np.sin(xi) ** 2 * (_rate_on_edge(X, Z, xi, Z) - R)


def gap_grid(problem: Problem, theta: np.ndarray, d_drive: np.ndarray, d_fix: np.ndarray,
             offset: np.ndarray, side: str, *, rates: bool = False):
    """Gaps (and optionally their theta-rates) of N fixturing tips on one theta grid.

    ``side="right"``: B driven by A (``d_drive = d_A``, ``offset = x_AB``), the values of
    :func:`clearance_B` / :func:`clearance_rates`; ``"left"``: B' driven by A'.  Shapes
    (N, T).
    """
    V = rotated_vertices(problem, theta)[None]
    N, T = d_drive.size, theta.size
    hd = np.broadcast_to(d_drive[:, None], (N, T))
    hf = np.broadcast_to(d_fix[:, None], (N, T))
    (xd, ed), (xf, ef) = _chord_end(V, hd, side), _chord_end(V, hf, side)
    g = gap(xd, xf, offset[:, None], side)
    if not rates:
        return g
    rd, rf = _rate(problem, V[0], theta, hd, ed), _rate(problem, V[0], theta, hf, ef)
    return g, (rd - rf) if side == "right" else (rf - rd)


def _rate(problem: Problem, V: np.ndarray, theta: np.ndarray, h: np.ndarray, e: np.ndarray
          ) -> np.ndarray:
    ee = np.maximum(e, 0)
    X = np.take_along_axis(np.broadcast_to(V[..., 0], (h.shape[0],) + V.shape[:2]), ee[..., None], -1)[..., 0]
    Z = np.take_along_axis(np.broadcast_to(V[..., 1], (h.shape[0],) + V.shape[:2]), ee[..., None], -1)[..., 0]
    xi = theta[None, :] + problem.psi[ee]
    return np.where(e >= 0, _rate_on_edge(X, Z, xi, h), np.nan)
