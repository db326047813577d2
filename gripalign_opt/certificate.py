"""The one judge: ``certify(problem, design)``, the offset response and its window.

Every condition is evaluated with the unsmoothed functions, for every friction value of
the problem's friction grid (corners included), over theta in [0, theta_d] at
``resolution_deg``.  See formulations/certificate.md and offset_response.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from .accessibility import gap_grid
from .closure import signed_minors
from .design import ROLES, Design
from .errors import GripAlignError
from .geometry import chord, rotated_vertices, theta_T, vertex_functions
from .offset import (DEFAULT_RESOLUTION_DEG, OffsetOutcome, offset_response, offset_window,
                     theta_grid, window_batch)
from .problem import Problem
from .toppling import pushing_slack, theta_E, toppling_slacks_grid

__all__ = ["Condition", "OffsetOutcome", "Certificate", "certify", "certify_many", "offset_response",
           "offset_window", "DEFAULT_RESOLUTION_DEG"]


@dataclass(frozen=True)
class Condition:
    """One certified condition: verdict, smallest slack, where it is smallest."""

    name: str
    ok: bool
    slack: float
    unit: str
    theta_deg: float | None = None
    detail: str = ""

    def __post_init__(self) -> None:
        # numpy scalars would leak into JSON
        object.__setattr__(self, "ok", bool(self.ok))
        object.__setattr__(self, "slack", float(self.slack))
        if self.theta_deg is not None:
            object.__setattr__(self, "theta_deg", float(self.theta_deg))

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "ok": self.ok, "slack": _num(self.slack), "unit": self.unit,
                "theta_deg": _num(self.theta_deg), "detail": self.detail}


@dataclass(frozen=True)
class Certificate:
    """The verdict on a design (DESIGN.md, "How we know a result is right")."""

    valid: bool
    conditions: tuple[Condition, ...]
    margin_mm: float
    closure_margin: float
    offset_window_mm: tuple[float, float] | None
    critical_angles_deg: dict[str, float]
    resolution_deg: float
    paper_accessibility_test: dict[str, bool] = field(default_factory=dict)

    @property
    def failed(self) -> tuple[Condition, ...]:
        return tuple(c for c in self.conditions if not c.ok)

    @property
    def tightest(self) -> Condition:
        """The mm-height condition with the smallest slack (or the first failure)."""
        if self.failed:
            return self.failed[0]
        mm = [c for c in self.conditions if c.unit == "mm"]
        return min(mm, key=lambda c: c.slack)

    @property
    def half_width_mm(self) -> float:
        """``min(-lo, hi)`` of the offset window: THE robustness figure (mm)."""
        if self.offset_window_mm is None:
            return float("nan")
        lo, hi = self.offset_window_mm
        return max(0.0, min(-lo, hi))

    def to_dict(self) -> dict[str, Any]:
        t = self.tightest
        return {
            "valid": self.valid,
            "failed": [c.name for c in self.failed],
            "tightest": t.name,
            "margin_mm": _num(self.margin_mm),
            "closure_margin": _num(self.closure_margin),
            "offset_window_mm": None if self.offset_window_mm is None
            else [_num(v) for v in self.offset_window_mm],
            "half_width_mm": _num(self.half_width_mm),
            "critical_angles_deg": {k: _num(v) for k, v in self.critical_angles_deg.items()},
            "resolution_deg": self.resolution_deg,
            "paper_accessibility_test": dict(self.paper_accessibility_test),
            "conditions": [c.to_dict() for c in self.conditions],
        }


def _num(v: float | None) -> float | None | str:
    if v is None:
        return None
    v = float(v)
    if math.isnan(v):
        return None
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return round(v, 6)


# ---------------------------------------------------------------- batch conditions
_PAIR_CONDITIONS = ("pushing phase", "theta_d < theta_T", "theta_d < theta_E", "toppling (15)",
                    "toppling (16)", "A' on e_n")


def _pair_conditions(problem: Problem, dA: np.ndarray, dAp: np.ndarray, theta: np.ndarray,
                     friction: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray | None]]:
    """Conditions of the toppling pair (A, A') for N pairs: name -> (slack, theta_deg).

    Slacks in the units of the certificate (mm, or deg for the critical angles).
    """
    N = dA.size
    td = problem.theta_d
    out: dict[str, tuple[np.ndarray, np.ndarray | None]] = {}
    out["pushing phase"] = (np.asarray(pushing_slack(problem, dAp, friction)), np.zeros(N))
    uniq, inv = np.unique(dAp, return_inverse=True)
    tT = np.array([theta_T(problem, float(u)) for u in uniq])[inv]
    tE = np.array([theta_E(problem, float(u), friction) for u in uniq])[inv]
    out["theta_d < theta_T"] = (np.degrees(tT - td), None)
    out["theta_d < theta_E"] = (np.degrees(tE - td), None)
    T = theta.size
    chunk = max(1, int(400_000 // T))
    acc = {k: (np.empty(N), np.empty(N)) for k in ("s15", "s16", "sAp")}
    Vn = vertex_functions(problem, theta)[:, -1]
    for a in range(0, N, chunk):
        b = min(N, a + chunk)
        tr = toppling_slacks_grid(problem, theta, dA[a:b], dAp[a:b], friction)
        tr["sAp"] = Vn[None, :] - dAp[a:b, None]
        for key in acc:
            v = tr[key]
            j = np.argmin(v, axis=1)
            acc[key][0][a:b] = v[np.arange(b - a), j]
            acc[key][1][a:b] = np.degrees(theta[j])
    out["toppling (15)"] = acc["s15"]
    out["toppling (16)"] = acc["s16"]
    out["A' on e_n"] = acc["sAp"]
    out["_theta_T"] = (tT, None)
    out["_theta_E"] = (tE, None)
    return out


def _access_conditions(problem: Problem, d_drive: np.ndarray, d_fix: np.ndarray,
                       offset: np.ndarray, side: str, theta: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact accessibility of N fixturing tips: (slack mm/deg, theta_deg, paper test ok).

    ``side`` "right" for B (driven by A), "left" for B' (driven by A').  The slack is the
    smallest gap / remaining rotation before theta_d, and the closing rate at theta_d.
    """
    N = d_drive.size
    td = problem.theta_d
    gap, rate = gap_grid(problem, theta, d_drive, d_fix, offset, side, rates=True)
    with np.errstate(invalid="ignore"):
        allv = np.concatenate([gap[:, :-1] / (td - theta[:-1]), -rate[:, -1:]], axis=1)
    allv = np.where(np.isnan(allv), -np.inf, allv)
    j = np.argmin(allv, axis=1)
    slack = math.radians(1.0) * allv[np.arange(N), j]
    return slack, np.degrees(theta[j]), np.all(rate < 0, axis=1)


def _closure_arrays(problem: Problem, P: np.ndarray, E: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Form closure of N contact sets at theta_d by the signed minors.

    ``P`` (N, 4, 2) contact points, ``E`` (N, 4) 0-based edges, roles in ``ROLES`` order.
    Returns (ok, margin) with margin = min(lam) / sum(lam), the Trinkle LP's value when
    rank W = 3 (tests/test_closure.py), 0 where there is no form closure.
    """
    V = rotated_vertices(problem, problem.theta_d)[0]
    ev = np.roll(V, -1, axis=0) - V
    nrm = np.stack([-ev[:, 1], ev[:, 0]], axis=1) / problem.lengths[:, None]  # inward normals
    n = nrm[E]                                                                 # (N, 4, 2)
    c, s_ = math.cos(problem.theta_d), math.sin(problem.theta_d)
    com = np.array([c * problem.com[0] - s_ * problem.com[1], s_ * problem.com[0] + c * problem.com[1]])
    r = P - com
    tau = (r[..., 0] * n[..., 1] - r[..., 1] * n[..., 0]) / problem.char_length
    W = np.stack([n[..., 0], n[..., 1], tau], axis=-2)                         # (N, 3, 4)
    lam = signed_minors(W)
    norms = np.linalg.norm(W, axis=-1)
    scale = np.prod(norms, axis=-1)
    tot = lam.sum(axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = lam / tot[:, None]
        ok = (np.max(np.abs(lam), axis=-1) > 1e-9 * scale) & (tot != 0) & np.all(rel > 1e-9, axis=-1)
    return ok, np.where(ok, rel.min(axis=-1), 0.0)


def certify(problem: Problem, design: Design, *, resolution_deg: float = DEFAULT_RESOLUTION_DEG,
            window: bool = True, friction: np.ndarray | None = None) -> Certificate:
    """Judge a design exactly (DESIGN.md): every condition, every friction value.

    Parameters
    ----------
    problem : Problem
    design : Design
    resolution_deg : float
        Theta step (deg) of the check.
    window : bool
        Also compute the offset window (the slow part).
    friction : array (M, 2), optional
        ``(mu_s, mu_t)`` values to check; default the problem's friction grid.

    Returns
    -------
    Certificate

    Examples
    --------
    >>> from gripalign_opt import load_problem, example_design
    >>> p = load_problem("fig11")
    >>> cert = certify(p, example_design("fig12"), window=False)
    >>> cert.valid, cert.tightest.name
    (True, 'toppling (16)')
    """
    return certify_many(problem, [design], resolution_deg=resolution_deg, window=window,
                        friction=friction)[0]


def _unique_rows(*cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique rows of the stacked columns and the inverse index."""
    M = np.column_stack(cols)
    u, inv = np.unique(M, axis=0, return_inverse=True)
    return u, inv.reshape(-1)


def certify_many(problem: Problem, designs: Sequence[Design], *,
                 resolution_deg: float = DEFAULT_RESOLUTION_DEG, window: bool = True,
                 friction: np.ndarray | None = None) -> list[Certificate]:
    """:func:`certify` for many designs of one problem, sharing the work between them.

    Designs that share a toppling pair (d_A, d_A') or a fixturing tip share its
    evaluation; the offset windows of the valid designs are found in one batch.
    """
    if not resolution_deg > 0:
        raise GripAlignError(f"resolution_deg: must be > 0, got {resolution_deg}")
    for d in designs:
        if d.problem is not problem and d.problem.to_dict() != problem.to_dict():
            raise GripAlignError("design: its problem differs from the one given")
    N = len(designs)
    if N == 0:
        return []
    fr = problem.friction.grid() if friction is None else np.atleast_2d(friction)
    arr = [d.arrays() for d in designs]
    H = np.array([a[0] for a in arr])
    O = np.array([a[1] for a in arr])
    td = problem.theta_d
    theta = theta_grid(td, resolution_deg)

    up, inv_p = _unique_rows(H[:, 0], H[:, 1])
    pc = _pair_conditions(problem, up[:, 0], up[:, 1], theta, fr)
    ub, inv_b = _unique_rows(H[:, 0], H[:, 2], O[:, 0])
    accB = _access_conditions(problem, ub[:, 0], ub[:, 1], ub[:, 2], "right", theta)
    ubp, inv_bp = _unique_rows(H[:, 1], H[:, 3], O[:, 1])
    accBp = _access_conditions(problem, ubp[:, 0], ubp[:, 1], ubp[:, 2], "left", theta)
    ch = chord(problem, np.full(4 * N, td), H.reshape(-1))
    e_right, e_left = ch.edge_right.reshape(N, 4), ch.edge_left.reshape(N, 4)

    details = {"pushing phase": "A' slides the part without tipping it over v2",
               "toppling (15)": "A above the rolling function",
               "toppling (16)": "A below the top of the part", "A' on e_n": "A' below v_n"}
    P = np.array([[[d.tips[r].x, d.tips[r].z] for r in ROLES] for d in designs])
    E = np.array([[d.tips[r].edge - 1 for r in ROLES] for d in designs])
    fc_ok, fc_margin = _closure_arrays(problem, P, E)
    eps = problem.clearance
    certs: list[Certificate] = []
    partial = []
    for i, d in enumerate(designs):
        h = H[i]
        conds: list[Condition] = []
        vis_ok = {"A": int(e_right[i, 0]) + 1 == d.tips["A"].edge,
                  "B": int(e_right[i, 2]) + 1 == d.tips["B"].edge,
                  "A_prime": d.tips["A_prime"].edge == problem.n,
                  "B_prime": int(e_left[i, 3]) + 1 == d.tips["B_prime"].edge}
        wrong = [r for r, ok in vis_ok.items() if not ok]
        conds.append(Condition("contact edges", not wrong, 0.0 if not wrong else -1.0, "-", None,
                               "A, B on visible edges; A' on e_n; B' on an invisible edge"
                               + (f"; wrong: {', '.join(wrong)}" if wrong else "")))
        sl = {r: min(c.w - eps, problem.lengths[c.edge - 1] - eps - c.w) for r, c in d.tips.items()}
        r_min = min(sl, key=sl.get)
        conds.append(Condition("clearance epsilon", sl[r_min] >= -1e-9, sl[r_min], "mm",
                               math.degrees(td), f"tightest: {r_min}"))
        conds.append(Condition("tips above table", h.min() > 0, h.min(), "mm", None))
        j = inv_p[i]
        for name in _PAIR_CONDITIONS:
            v, at = pc[name]
            unit = "deg" if name.startswith("theta") else "mm"
            conds.append(Condition(name, v[j] > 0, v[j], unit, None if at is None else at[j],
                                   details.get(name, "")))
        paper_access = {}
        for name, role, (v, at, paper), jj in (("accessibility B", "B", accB, inv_b[i]),
                                               ("accessibility B'", "B_prime", accBp, inv_bp[i])):
            conds.append(Condition(name, v[jj] > 0, v[jj], "mm/deg", at[jj],
                                   "gap / remaining rotation stays positive until theta_d"))
            paper_access[role] = bool(paper[jj])
        ok_fc, cm = bool(fc_ok[i]), float(fc_margin[i])
        conds.append(Condition("form closure", ok_fc, cm, "-", math.degrees(td),
                               "signed minors of the wrench matrix share one sign"))
        valid = all(c.ok for c in conds)
        margin = min(c.slack for c in conds if c.unit == "mm")
        crit = {"theta_C": math.degrees(problem.theta_C), "theta_l": math.degrees(problem.theta_l),
                "theta_T": math.degrees(pc["_theta_T"][0][j]),
                "theta_E": math.degrees(pc["_theta_E"][0][j])}
        partial.append((valid, tuple(conds), float(margin), float(cm), crit, paper_access, ok_fc))

    wins: list[tuple[float, float] | None] = [None] * N
    if window:
        ok = np.array([p[0] for p in partial])
        idx = np.flatnonzero(ok)
        for i in np.flatnonzero(~ok):
            wins[i] = (0.0, 0.0)
        if idx.size:
            lo, hi = window_batch(problem, [designs[i] for i in idx],
                                  resolution_deg=resolution_deg, friction=fr,
                                  closure_ok=np.ones(idx.size, dtype=bool))
            for k, i in enumerate(idx):
                wins[i] = (float(lo[k]), float(hi[k]))
    for i, (valid, conds, margin, cm, crit, paper_access, _) in enumerate(partial):
        certs.append(Certificate(valid, conds, margin, cm, wins[i], crit, resolution_deg,
                                 paper_access))
    return certs
