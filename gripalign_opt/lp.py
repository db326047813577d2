"""The form-closure margin maximised over the fixturing tips' positions (cvxpy, Clarabel).

Trinkle's LP (closure.py) with the contact points of B and B' free on their edges: with the
contact edges fixed the normals are fixed, and the torque of contact i is affine in its
distance ``w_i`` along the edge, ``tau_i = tau0_i + tau1_i w_i``.  Substituting
``mu_i = lam_i w_i`` makes the bilinear torque row linear, and ``w_lo lam_i <= mu_i <=
w_hi lam_i`` is exactly ``w_i`` in ``[w_lo, w_hi]`` (``lam_i > 0`` at any positive margin), so
the LP is exact over the positions (formulations/robust_design.md).  Built once with
parameters (DPP) and re-solved.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from .design import ROLES
from .geometry import rotated_vertices
from .problem import Problem

__all__ = ["PositionClosureLP", "PositionClosureResult", "closure_data"]


@dataclass(frozen=True)
class PositionClosureResult:
    """Best form-closure margin over the B and B' positions.

    ``w`` holds the optimal distances (mm) of B and B' along their edges; ``margin`` is the
    LP value (0.25 at most); ``success`` is True when Clarabel reports optimal.
    """

    status: str
    success: bool
    margin: float
    w_B: float
    w_B_prime: float
    lam: tuple[float, float, float, float]
    solve_time: float


def closure_data(problem: Problem, edges: dict[str, int], points: dict[str, np.ndarray]
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Normals, torques of A and A', and (tau0, tau1) of B and B' at theta_d.

    ``edges`` 0-based per role; ``points`` the A and A' contact points (theta_d frame, mm).
    Torques are divided by the characteristic length, as in :func:`closure.wrench_matrix`.
    """
    td = problem.theta_d
    V = rotated_vertices(problem, td)[0]
    ev = np.roll(V, -1, axis=0) - V
    L = problem.lengths
    c, s = math.cos(td), math.sin(td)
    com = np.array([c * problem.com[0] - s * problem.com[1], s * problem.com[0] + c * problem.com[1]])
    lc = problem.char_length
    N = np.zeros((2, 4))
    tau = np.zeros(2)
    tb = np.zeros((2, 2))
    for k, r in enumerate(ROLES):
        e = edges[r]
        n = np.array([-ev[e, 1], ev[e, 0]]) / L[e]          # inward normal
        N[:, k] = n
        if r in ("A", "A_prime"):
            q = points[r] - com
            tau[0 if r == "A" else 1] = (q[0] * n[1] - q[1] * n[0]) / lc
        else:
            u = ev[e] / L[e]
            q0 = V[e] - com
            j = 0 if r == "B" else 1
            tb[j] = [(q0[0] * n[1] - q0[1] * n[0]) / lc, (u[0] * n[1] - u[1] * n[0]) / lc]
    return N, tau, tb


class PositionClosureLP:
    """``maximize t`` over ``lam`` and the B, B' positions, subject to form closure.

    Variables ``lam`` (A, A', B, B'), ``mu = (lam_B w_B, lam_B' w_B')`` and ``t``::

        sum_i lam_i n_i = 0
        lam_A tau_A + lam_A' tau_A' + sum_{B, B'} (tau0_i lam_i + tau1_i mu_i) = 0
        lam_i >= t,  sum lam = 1,  w_lo_i lam_i <= mu_i <= w_hi_i lam_i
    """

    def __init__(self) -> None:
        import cvxpy as cp

        self._cp = cp
        self.N = cp.Parameter((2, 4), name="normals")
        self.tau = cp.Parameter(2, name="tau_A")
        self.tau0 = cp.Parameter(2, name="tau0_B")
        self.tau1 = cp.Parameter(2, name="tau1_B")
        self.wlo = cp.Parameter(2, name="w_lo")
        self.whi = cp.Parameter(2, name="w_hi")
        self.lam = cp.Variable(4, name="lam")
        self.mu = cp.Variable(2, name="mu")
        self.t = cp.Variable(name="t")
        lamB = self.lam[2:]
        torque = (self.tau @ self.lam[:2] + self.tau0 @ lamB
                  + cp.sum(cp.multiply(self.tau1, self.mu)))
        cons = [self.N @ self.lam == 0, torque == 0, self.lam >= self.t, cp.sum(self.lam) == 1,
                self.mu >= cp.multiply(self.wlo, lamB), self.mu <= cp.multiply(self.whi, lamB)]
        self.problem = cp.Problem(cp.Maximize(self.t), cons)
        if not self.problem.is_dpp():  # pragma: no cover - guards a future edit
            raise RuntimeError("PositionClosureLP: not DPP; it would recompile per solve")

    def solve(self, N: np.ndarray, tau: np.ndarray, tb: np.ndarray,
              w_range: np.ndarray) -> PositionClosureResult:
        """Solve for normals ``N`` (2, 4), torques ``tau`` (2,), ``tb`` (2, 2) rows
        (tau0, tau1) of B and B', and ``w_range`` (2, 2) rows (w_lo, w_hi) in mm."""
        cp = self._cp
        self.N.value, self.tau.value = N, tau
        self.tau0.value, self.tau1.value = tb[:, 0], tb[:, 1]
        self.wlo.value, self.whi.value = w_range[:, 0], w_range[:, 1]
        t0 = time.perf_counter()
        try:
            self.problem.solve(solver=cp.CLARABEL, tol_gap_abs=1e-10, tol_gap_rel=1e-10,
                               tol_feas=1e-10)
            status = str(self.problem.status)
        except cp.error.SolverError:
            status = "solver_error"
        dt = time.perf_counter() - t0
        if status != cp.OPTIMAL or self.t.value is None:
            return PositionClosureResult(status, False, math.nan, math.nan, math.nan,
                                         (math.nan,) * 4, dt)
        lam = np.asarray(self.lam.value, dtype=float)
        mu = np.asarray(self.mu.value, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            w = np.where(lam[2:] > 1e-12, mu / lam[2:], w_range.mean(axis=1))
        w = np.clip(w, w_range[:, 0], w_range[:, 1])
        return PositionClosureResult(status, True, float(self.t.value), float(w[0]), float(w[1]),
                                     tuple(float(v) for v in lam), dt)
