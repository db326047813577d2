"""The one judge: ``certify(problem, design)``, the offset response and its window.

Every condition is evaluated with the unsmoothed functions, for every friction value of
the problem's friction grid (corners included), over theta in [0, theta_d] at
``resolution_deg``.  See formulations/certificate.md and offset_response.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from ._distinct import distinct_rows, sorted_unique
from ._threads import thread_map
from .accessibility import _rate, gap
from .closure import LIFT_TOL, _lift_solve
from .design import ROLES, Design
from .errors import GripAlignError
from .geometry import (_chord_end, _right_chords, chord, rotated_vertices, theta_T_many,
                       vertex_functions)
from .offset import (DEFAULT_RESOLUTION_DEG, OffsetOutcome, offset_response, offset_window,
                     theta_grid, window_batch)  # noqa: F401  (window_batch: kept importable here)
from .problem import Problem
from .toppling import _toppling_slacks_on, pushing_slack, theta_E_many
from .wedge import _slacks as _wedge_slacks

#: Name of the condition that the four tips hold the lifted part at the jaw force
#: (formulations/form_closure.md, "Held when lifted"); its slack is in part weights.
LIFT = "held when lifted"
#: Name of condition (15w): no sticking equilibrium of A, A', P (formulations/toppling_conditions.md)
WEDGE = "wedged jam (15w)"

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
                    "toppling (16)", "A' on e_n", WEDGE)


def _pair_conditions(problem: Problem, dA: np.ndarray, dAp: np.ndarray, theta: np.ndarray,
                     friction: np.ndarray, *, screen: bool = False, workers: int = 1
                     ) -> dict[str, tuple[np.ndarray, np.ndarray | None]]:
    """Conditions of the toppling pair (A, A') for N pairs: name -> (slack, theta_deg).

    Slacks in the units of the certificate (mm, deg for the critical angles, part weights
    for the wedge (15w)).  With ``screen`` (the sampler's search) the wedge, the costliest,
    is evaluated only for pairs that pass every other condition; the rest get NaN there
    (they fail anyway).  ``workers``: threads for the blocks of pairs.
    """
    N = dA.size
    td = problem.theta_d
    out: dict[str, tuple[np.ndarray, np.ndarray | None]] = {}
    out["pushing phase"] = (np.asarray(pushing_slack(problem, dAp, friction)), np.zeros(N))
    uniq, inv = np.unique(dAp, return_inverse=True)
    inv = inv.reshape(-1)
    tT = theta_T_many(problem, uniq)[inv]
    tE = theta_E_many(problem, uniq, friction)[inv]
    out["theta_d < theta_T"] = (np.degrees(tT - td), None)
    out["theta_d < theta_E"] = (np.degrees(tE - td), None)
    T = theta.size
    chunk = max(1, int(400_000 // T))
    acc = {k: (np.empty(N), np.empty(N)) for k in ("s15", "s16", "sAp")}
    # the chord under A depends on its height alone: once per distinct height
    u_A, at_u = np.unique(dA, return_inverse=True)
    e_u, x_u = _right_chords(problem, theta, u_A)
    at_u = at_u.reshape(-1)
    Vn = vertex_functions(problem, theta)[:, -1]

    def worst(key: str, v: np.ndarray, rows: np.ndarray) -> None:
        j = np.argmin(v, axis=1)
        acc[key][0][rows] = v[np.arange(rows.size), j]
        acc[key][1][rows] = np.degrees(theta[j])

    def topple(a: int) -> None:   # blocks of pairs write their own rows
        rows = np.arange(a, min(N, a + chunk))
        tr = _toppling_slacks_on(problem, theta, dA[rows], dAp[rows], friction,
                                 e_u[at_u[rows]])
        tr["sAp"] = Vn[None, :] - dAp[rows, None]
        for key in ("s15", "s16", "sAp"):
            worst(key, tr[key], rows)
    thread_map(topple, range(0, N, chunk), workers)
    out["toppling (15)"] = acc["s15"]
    out["toppling (16)"] = acc["s16"]
    out["A' on e_n"] = acc["sAp"]
    todo = np.arange(N)
    acc["s15w"] = (np.full(N, np.nan), np.full(N, np.nan))
    if screen:
        ok = np.ones(N, dtype=bool)
        for name in (n for n in _PAIR_CONDITIONS if n != WEDGE):
            ok &= out[name][0] > 0
        todo = np.flatnonzero(ok)
    def wedge(a: int) -> None:
        rows = todo[a:a + chunk]
        ch = (e_u[at_u[rows]], x_u[at_u[rows]])
        worst("s15w", _wedge_slacks(problem, theta, dA[rows], dAp[rows], friction, None, ch),
              rows)
    thread_map(wedge, range(0, todo.size, chunk), workers)
    out[WEDGE] = acc["s15w"]
    out["_theta_T"] = (tT, None)
    out["_theta_E"] = (tE, None)
    return out


def _chord_ends(problem: Problem, theta: np.ndarray, h: np.ndarray, side: str
                ) -> tuple[np.ndarray, np.ndarray]:
    """Chord end x (mm) and its theta-rate (mm/rad) at heights ``h`` (U,) on the grid: (U, T)."""
    V = rotated_vertices(problem, theta)[None]
    hh = np.broadcast_to(h[:, None], (h.size, theta.size))
    x, e = _chord_end(V, hh, side)
    return x, _rate(problem, V[0], theta, hh, e)


_ACCESS_CHUNK = 2_000_000  # elements (rows x angles) per block of the accessibility checks


def _access_conditions(problem: Problem, d_drive: np.ndarray, d_fix: np.ndarray,
                       offset: np.ndarray, side: str, theta: np.ndarray, *, workers: int = 1
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact accessibility of N fixturing tips: (slack mm/deg, theta_deg, paper test ok).

    ``side`` "right" for B (driven by A), "left" for B' (driven by A').  The slack is the
    smallest gap / remaining rotation before theta_d, and the closing rate at theta_d.
    The chord ends are evaluated once per distinct height and gathered, in blocks of
    bounded size (on ``workers`` threads); the numbers are those of
    :func:`~gripalign_opt.accessibility.gap_grid`.
    """
    N, T = d_drive.size, theta.size
    td = problem.theta_d
    hs, inv = np.unique(np.concatenate([d_drive, d_fix]), return_inverse=True)
    inv = inv.reshape(-1)
    idd, idf = inv[:N], inv[N:]
    x, r = _chord_ends(problem, theta, hs, side)
    slack = np.empty(N)
    at = np.empty(N)
    paper = np.empty(N, dtype=bool)
    with np.errstate(invalid="ignore"):
        remaining = td - theta[:-1]
    step = max(1, _ACCESS_CHUNK // T)

    def block(a: int) -> None:   # each block writes its own rows
        b = min(N, a + step)
        g = gap(x[idd[a:b]], x[idf[a:b]], offset[a:b, None], side)
        rate = r[idd[a:b]] - r[idf[a:b]] if side == "right" else r[idf[a:b]] - r[idd[a:b]]
        with np.errstate(invalid="ignore"):
            allv = np.concatenate([g[:, :-1] / remaining, -rate[:, -1:]], axis=1)
        allv = np.where(np.isnan(allv), -np.inf, allv)
        j = np.argmin(allv, axis=1)
        slack[a:b] = math.radians(1.0) * allv[np.arange(b - a), j]
        at[a:b] = np.degrees(theta[j])
        paper[a:b] = np.all(rate < 0, axis=1)
    thread_map(block, range(0, N, step), workers)
    return slack, at, paper


def _wrench_columns(problem: Problem, P: np.ndarray, E: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Wrench columns ``(n_x, n_z, tau)`` of contacts at theta_d: points ``P`` (..., 2),
    0-based edges ``E`` (...).  Torques divided by the characteristic length."""
    V = rotated_vertices(problem, problem.theta_d)[0]
    ev = np.roll(V, -1, axis=0) - V
    nrm = np.stack([-ev[:, 1], ev[:, 0]], axis=1) / problem.lengths[:, None]  # inward normals
    n = nrm[E]
    c, s_ = math.cos(problem.theta_d), math.sin(problem.theta_d)
    com = np.array([c * problem.com[0] - s_ * problem.com[1], s_ * problem.com[0] + c * problem.com[1]])
    r = P - com
    tau = (r[..., 0] * n[..., 1] - r[..., 1] * n[..., 0]) / problem.char_length
    return n[..., 0], n[..., 1], tau


def _det3(x, y, z) -> np.ndarray:
    """det of the 3 x 3 matrix with columns x, y, z (each a triple of arrays)."""
    return (x[0] * (y[1] * z[2] - z[1] * y[2]) - y[0] * (x[1] * z[2] - z[1] * x[2])
            + z[0] * (x[1] * y[2] - y[1] * x[2]))


def _closure_columns(cA, cAp, cB, cBp) -> tuple[np.ndarray, np.ndarray]:
    """Form closure from the four wrench columns (triples of broadcastable arrays).

    The signed minors ``lam_k = (-1)^k det(W without column k)`` written out, so that the
    judge and the sampler's vectorised search do the same arithmetic element by element
    whatever the batch shape.  Returns (ok, margin) as :func:`_closure_arrays`.
    """
    lam = (_det3(cAp, cB, cBp), -_det3(cA, cB, cBp), _det3(cA, cAp, cBp), -_det3(cA, cAp, cB))
    scale = 1.0
    for i in range(3):
        scale = scale * np.sqrt(cA[i] * cA[i] + cAp[i] * cAp[i] + cB[i] * cB[i] + cBp[i] * cBp[i])
    tot = lam[0] + lam[1] + lam[2] + lam[3]
    big = np.maximum(np.maximum(np.abs(lam[0]), np.abs(lam[1])),
                     np.maximum(np.abs(lam[2]), np.abs(lam[3])))
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = [l_ / tot for l_ in lam]
        ok = (big > 1e-9 * scale) & (tot != 0)
        for q in rel:
            ok = ok & (q > 1e-9)
        mn = np.minimum(np.minimum(rel[0], rel[1]), np.minimum(rel[2], rel[3]))
    return ok, np.where(ok, mn, 0.0)


def _lift_columns(cA, cAp, cB, cBp, force_weights: float, ok: np.ndarray) -> np.ndarray:
    """The smallest normal force (part weights) with which the four frictionless tips hold
    the lifted part (:func:`~gripalign_opt.closure.lift_forces`), from the four wrench
    columns (triples of broadcastable arrays), where ``ok`` (form closure); NaN elsewhere."""
    ok = np.asarray(ok, dtype=bool)
    out = np.full(ok.shape, np.nan)
    if not ok.any():
        return out
    cols = [tuple(np.broadcast_to(v, ok.shape)[ok] for v in c) for c in (cA, cAp, cB, cBp)]
    W = np.stack([np.stack(c, axis=-1) for c in cols], axis=-1)     # (M, 3, 4)
    out[ok] = _lift_solve(W, force_weights).min(axis=-1)
    return out


def _grasp_arrays(problem: Problem, P: np.ndarray, E: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Form closure and the lift forces of N contact sets, from one evaluation of their
    wrench columns: ``(ok, margin)`` as :func:`_closure_arrays`, then the smallest lift
    force (:func:`_lift_columns`; NaN without form closure)."""
    nx, nz, tau = _wrench_columns(problem, P, E)
    cols = [(nx[:, k], nz[:, k], tau[:, k]) for k in range(4)]
    ok, margin = _closure_columns(*cols)
    return ok, margin, _lift_columns(*cols, problem.jaw_force_weights, ok)


def _closure_arrays(problem: Problem, P: np.ndarray, E: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Form closure of N contact sets at theta_d by the signed minors.

    ``P`` (N, 4, 2) contact points, ``E`` (N, 4) 0-based edges, roles in ``ROLES`` order.
    Returns (ok, margin) with margin = min(lam) / sum(lam), the Trinkle LP's value when
    rank W = 3 (tests/test_closure.py), 0 where there is no form closure.
    """
    nx, nz, tau = _wrench_columns(problem, P, E)
    cols = [(nx[:, k], nz[:, k], tau[:, k]) for k in range(4)]
    return _closure_columns(*cols)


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


_DETAILS = {"pushing phase": "A' slides the part without tipping it over v2",
            "toppling (15)": "A above the rolling function",
            "toppling (16)": "A below the top of the part", "A' on e_n": "A' below v_n",
            WEDGE: "no sticking equilibrium of A, A', P at the jaw force (slack in part weights)"}
_MM_CONDITIONS = ("clearance epsilon", "tips above table", "pushing phase", "toppling (15)",
                  "toppling (16)", "A' on e_n")


class _Verdicts:
    """The judge's findings on N designs of one problem, as arrays.

    Condition values that depend on a toppling pair or a fixturing tip only are stored
    once per distinct pair / tip (``inv_*`` maps a design to them); a :class:`Certificate`
    is built only when asked for (:meth:`certificate`), so judging a million designs needs
    a few arrays, not a million objects.  ``valid``, ``margin_mm``, ``closure_margin``
    (N,) are the certificate fields; ``window`` (lo, hi) is set by :meth:`add_windows`;
    :meth:`add_half_widths` sets only the half-widths (what ranking needs), and then a
    certificate's window is found when the certificate is built (:meth:`fill_windows`).
    """

    def __init__(self, problem: Problem, resolution_deg: float, **arrays: Any):
        self.problem, self.resolution_deg = problem, resolution_deg
        self.__dict__.update(arrays)
        self.window: tuple[np.ndarray, np.ndarray] | None = None
        self.half: np.ndarray | None = None
        self._friction: np.ndarray | None = None
        self._windows: dict[int, tuple[float, float]] = {}

    def __len__(self) -> int:
        return self.valid.size

    def half_width(self) -> np.ndarray:
        """``max(0, min(-lo, hi))`` per design (mm); NaN without windows or half-widths."""
        if self.window is None:
            return np.full(len(self), np.nan) if self.half is None else self.half
        lo, hi = self.window
        return np.maximum(0.0, np.minimum(-lo, hi))

    @staticmethod
    def add_half_widths(verdicts: Sequence[_Verdicts], friction: np.ndarray, *,
                        progress: Callable[[float], object] | None = None, workers: int = 1
                        ) -> None:
        """Window half-widths of the valid designs of ``verdicts`` (blocks of one problem)
        in one batch, so that the blocks share the window engine's work (0 for the
        invalid ones).  ``progress(units)``: called as the ranking advances, 2 units per
        valid design in all; ``workers``: threads (``offset._half_width_arrays``)."""
        from .offset import _half_width_arrays

        if not verdicts:
            return
        v0 = verdicts[0]
        idx = [np.flatnonzero(v.valid) for v in verdicts]
        H = np.concatenate([v.H[i] for v, i in zip(verdicts, idx)])
        O = np.concatenate([v.O[i] for v, i in zip(verdicts, idx)])
        hw_all = _half_width_arrays(v0.problem, H, O, np.ones(H.shape[0], dtype=bool),
                                    resolution_deg=v0.resolution_deg, friction=friction,
                                    progress=progress, workers=workers)
        a = 0
        for v, i in zip(verdicts, idx):
            hw = np.zeros(len(v))
            hw[i] = hw_all[a:a + i.size]
            a += i.size
            v.half, v._friction = hw, friction

    def fill_windows(self, idx: Sequence[int]) -> None:
        """After :meth:`add_half_widths`: the full windows of designs ``idx``, one batch."""
        from .offset import _window_arrays

        todo = np.array([i for i in dict.fromkeys(int(i) for i in idx)
                         if i not in self._windows and self.valid[i]], dtype=int)
        if self.half is None or not todo.size:
            return
        lo, hi = _window_arrays(self.problem, self.H[todo], self.O[todo],
                                np.ones(todo.size, dtype=bool),
                                resolution_deg=self.resolution_deg, friction=self._friction)
        self._windows.update({int(i): (float(a), float(b)) for i, a, b in zip(todo, lo, hi)})

    def conditions(self, i: int) -> tuple[Condition, ...]:
        td = self.problem.theta_d
        wrong = [r for r, ok in zip(ROLES, self.edges_ok[i]) if not ok]
        conds = [Condition("contact edges", not wrong, 0.0 if not wrong else -1.0, "-", None,
                           "A, B on visible edges; A' on e_n; B' on an invisible edge"
                           + (f"; wrong: {', '.join(wrong)}" if wrong else "")),
                 Condition("clearance epsilon", self.clear[i] >= -1e-9, self.clear[i], "mm",
                           math.degrees(td), f"tightest: {ROLES[int(self.clear_role[i])]}"),
                 Condition("tips above table", self.hmin[i] > 0, self.hmin[i], "mm", None)]
        j = self.inv_p[i]
        for name in _PAIR_CONDITIONS:
            v, at = self.pc[name]
            unit = "deg" if name.startswith("theta") else "weights" if name == WEDGE else "mm"
            conds.append(Condition(name, v[j] > 0, v[j], unit, None if at is None else at[j],
                                   _DETAILS.get(name, "")))
        for name, (v, at, _), jj in (("accessibility B", self.accB, self.inv_b[i]),
                                     ("accessibility B'", self.accBp, self.inv_bp[i])):
            conds.append(Condition(name, v[jj] > 0, v[jj], "mm/deg", at[jj],
                                   "gap / remaining rotation stays positive until theta_d"))
        conds.append(Condition("form closure", self.fc_ok[i], self.closure_margin[i], "-",
                               math.degrees(td), "signed minors of the wrench matrix share one sign"))
        lift = self.lift[i]
        conds.append(Condition(LIFT, bool(lift > LIFT_TOL), -math.inf if np.isnan(lift) else lift,
                               "weights", math.degrees(td),
                               "smallest tip force holding the lifted part, frictionless tips, "
                               f"each jaw pushing {self.problem.jaw_force_weights:g} part weights"))
        return tuple(conds)

    def certificate(self, i: int) -> Certificate:
        p = self.problem
        j = self.inv_p[i]
        crit = {"theta_C": math.degrees(p.theta_C), "theta_l": math.degrees(p.theta_l),
                "theta_T": math.degrees(self.pc["_theta_T"][0][j]),
                "theta_E": math.degrees(self.pc["_theta_E"][0][j])}
        paper = {"B": bool(self.accB[2][self.inv_b[i]]),
                 "B_prime": bool(self.accBp[2][self.inv_bp[i]])}
        win = None
        if self.window is not None:
            win = (float(self.window[0][i]), float(self.window[1][i]))
        elif self.half is not None:
            self.fill_windows([i])
            win = self._windows.get(int(i), (0.0, 0.0))
        return Certificate(bool(self.valid[i]), self.conditions(i), float(self.margin_mm[i]),
                           float(self.closure_margin[i]), win, crit, self.resolution_deg, paper)

    def add_windows(self, friction: np.ndarray) -> None:
        """Offset windows of the valid designs in one batch; ``(0, 0)`` for the others."""
        from .offset import _window_arrays

        N = len(self)
        lo, hi = np.zeros(N), np.zeros(N)
        idx = np.flatnonzero(self.valid)
        if idx.size:
            lo[idx], hi[idx] = _window_arrays(self.problem, self.H[idx], self.O[idx],
                                              np.ones(idx.size, dtype=bool),
                                              resolution_deg=self.resolution_deg,
                                              friction=friction)
        self.window = (lo, hi)


def _heights_offsets(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Heights (S, 4) and jaw offsets ``(x_AB, x_A'B')`` (S, 2) (mm) of contact points
    ``P`` (S, 4, 2) in the roles (A, A', B, B')."""
    return P[..., 1], np.column_stack([P[:, 2, 0] - P[:, 0, 0], P[:, 3, 0] - P[:, 1, 0]])


def _judge(problem: Problem, P: np.ndarray, E: np.ndarray, W: np.ndarray, *,
           resolution_deg: float, friction: np.ndarray,
           known: dict[str, tuple[np.ndarray, Any]] | None = None) -> _Verdicts:
    """Every condition of the certificate for N designs given as arrays.

    ``P`` (N, 4, 2) contact points at theta_d (mm), ``E`` (N, 4) their 0-based edges,
    ``W`` (N, 4) their distances along the edges (mm), roles in ``ROLES`` order.
    ``known`` optionally holds, under ``"pair"``, ``"B"`` and ``"B_prime"``, an
    ``(inv, values)`` tuple: the output of :func:`_pair_conditions` (or
    :func:`_access_conditions`) on this resolution's grid and these friction values for
    some list of toppling pairs (fixturing tips), and each design's index into it; under
    ``"closure"``, the ``(ok, margin)`` of :func:`_closure_columns` for these designs, and
    under ``"lift"`` their :func:`_lift_columns`.
    Those functions give a pair's (tip's, design's) values independently of the batch it
    is evaluated in, so a caller that has evaluated them already (the sampler's search)
    passes them here instead of having them evaluated twice.
    """
    N = P.shape[0]
    td = problem.theta_d
    theta = theta_grid(td, resolution_deg)
    fr = friction
    known = known or {}
    H, O = _heights_offsets(P)
    if "pair" in known:
        inv_p, pc = known["pair"]
    else:
        first, inv_p = distinct_rows(H[:, 0], H[:, 1])
        pc = _pair_conditions(problem, H[first, 0], H[first, 1], theta, fr)
    if "B" in known:
        inv_b, accB = known["B"]
    else:
        first_b, inv_b = distinct_rows(H[:, 0], H[:, 2], O[:, 0])
        accB = _access_conditions(problem, H[first_b, 0], H[first_b, 2], O[first_b, 0], "right",
                                  theta)
    if "B_prime" in known:
        inv_bp, accBp = known["B_prime"]
    else:
        first_bp, inv_bp = distinct_rows(H[:, 1], H[:, 3], O[:, 1])
        accBp = _access_conditions(problem, H[first_bp, 1], H[first_bp, 3], O[first_bp, 1],
                                   "left", theta)
    hs, hinv = sorted_unique(H)
    hinv = hinv.reshape(N, 4)
    ch = chord(problem, np.full(hs.size, td), hs)
    e_right, e_left = ch.edge_right[hinv], ch.edge_left[hinv]
    edges_ok = np.column_stack([e_right[:, 0] == E[:, 0], E[:, 1] == problem.n - 1,
                                e_right[:, 2] == E[:, 2], e_left[:, 3] == E[:, 3]])
    eps = problem.clearance
    L = problem.lengths[E]
    sl = np.minimum(W - eps, L - eps - W)                                   # (N, 4)
    clear_role = np.argmin(sl, axis=1)
    clear = sl[np.arange(N), clear_role]
    hmin = H.min(axis=1)
    if "closure" in known and "lift" in known:
        (fc_ok, fc_margin), lift = known["closure"], known["lift"]
    else:
        fc_ok, fc_margin, lift = _grasp_arrays(problem, P, E)
    ok = edges_ok.all(axis=1) & (clear >= -1e-9) & (hmin > 0) & fc_ok & (lift > LIFT_TOL)
    for name in _PAIR_CONDITIONS:
        ok &= pc[name][0][inv_p] > 0
    ok &= (accB[0][inv_b] > 0) & (accBp[0][inv_bp] > 0)
    # the smallest mm slack, in the certificate's order (NaN kept as Python's min keeps it)
    margin = clear.copy()
    for v in (hmin, pc["pushing phase"][0][inv_p], pc["toppling (15)"][0][inv_p],
              pc["toppling (16)"][0][inv_p], pc["A' on e_n"][0][inv_p]):
        margin = np.where(v < margin, v, margin)
    return _Verdicts(problem, resolution_deg, valid=ok, margin_mm=margin,
                     closure_margin=fc_margin, fc_ok=fc_ok, lift=lift, edges_ok=edges_ok,
                     clear=clear,
                     clear_role=clear_role, hmin=hmin, inv_p=inv_p, inv_b=inv_b, inv_bp=inv_bp,
                     pc=pc, accB=accB, accBp=accBp, H=H, O=O)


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
    P = np.array([[[d.tips[r].x, d.tips[r].z] for r in ROLES] for d in designs], dtype=float)
    E = np.array([[d.tips[r].edge - 1 for r in ROLES] for d in designs], dtype=int)
    W = np.array([[d.tips[r].w for r in ROLES] for d in designs], dtype=float)
    v = _judge(problem, P, E, W, resolution_deg=resolution_deg, friction=fr)
    if window:
        v.add_windows(fr)
    return [v.certificate(i) for i in range(N)]
