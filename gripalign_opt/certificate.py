"""The one judge: ``certify(problem, design)``, the offset response and its window.

Every condition is evaluated with the unsmoothed functions, for every friction value of
the problem's friction grid (corners included), over theta in [0, theta_d] at
``resolution_deg``.  See formulations/certificate.md and offset_response.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .accessibility import chord_end_rate, clearance_B, clearance_B_prime
from .closure import closure_margin, form_closure_minors, signed_minors, wrench_matrix
from .design import ROLES, Design
from .errors import GripAlignError
from .geometry import chord, com_position, rotated_vertices, theta_T, vertex_functions
from .problem import Problem
from .toppling import pushing_slack, theta_E, toppling_slacks

__all__ = ["Condition", "OffsetOutcome", "Certificate", "certify", "offset_response",
           "offset_window", "DEFAULT_RESOLUTION_DEG"]

#: Default theta step of the certificate (deg); tests show refining it changes no verdict.
DEFAULT_RESOLUTION_DEG = 0.05

# Outcomes of the offset response, in the order they are tested.
ALIGNED = "aligned"
OUTCOMES = (ALIGNED, "tip below table", "tips over while pushing", "jammed early",
            "over-rotated", "stalls: rolling condition (15) fails",
            "ejected: A passes over the part (16)", "A' leaves e_n",
            "falls away from A (theta_T/theta_E)", "no form closure")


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
class OffsetOutcome:
    """What the model predicts when the whole gripper is shifted by ``delta`` mm."""

    delta: float
    outcome: str
    final_theta_deg: float | None
    first_contact: str | None = None

    @property
    def aligned(self) -> bool:
        return self.outcome == ALIGNED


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


def _theta_grid(theta_max: float, resolution_deg: float) -> np.ndarray:
    n = max(int(math.ceil(math.degrees(theta_max) / resolution_deg)), 8) + 1
    return np.linspace(0.0, theta_max, n)


def _argmin(values: np.ndarray, theta: np.ndarray) -> tuple[float, float]:
    if values.size == 0:
        return math.inf, None
    k = int(np.argmin(values))
    return float(values[k]), math.degrees(float(theta[k]))


# --------------------------------------------------------------------- batch evaluation
def _trajectories(problem: Problem, H: np.ndarray, O: np.ndarray, theta: np.ndarray,
                  friction: np.ndarray) -> dict[str, np.ndarray]:
    """Condition values along theta for K designs.

    ``H`` (K, 4) heights ``(d_A, d_A', d_B, d_B')``, ``O`` (K, 2) offsets
    ``(x_AB, x_A'B')``.  Returns arrays of shape (K, T).
    """
    K, T = H.shape[0], theta.size
    th = np.tile(theta, K)
    dA, dAp, dB, dBp = (np.repeat(H[:, j], T) for j in range(4))
    xAB, xApBp = np.repeat(O[:, 0], T), np.repeat(O[:, 1], T)
    out = toppling_slacks(problem, th, dA, dAp, friction)
    out["sAp"] = vertex_functions(problem, th)[:, -1] - dAp   # A' stays on e_n: below v_n
    # theta_T (COM above A') and the worst-case theta_E = theta_C (COM above P; mu_s = 0 is
    # in every friction box): past either the part falls away from A
    t = com_position(problem, th)[:, 0]
    out["sF"] = t - np.maximum(0.0, dAp / np.tan(problem.omega + th))
    out["cB"] = clearance_B(problem, th, dA, dB, xAB)
    out["cBp"] = clearance_B_prime(problem, th, dAp, dBp, xApBp)
    return {k: v.reshape(K, T) for k, v in out.items()}


def _first(mask: np.ndarray) -> np.ndarray:
    """Index of the first True along the last axis, or the length when none."""
    any_ = mask.any(axis=-1)
    return np.where(any_, np.argmax(mask, axis=-1), mask.shape[-1])


_CODE = {name: i for i, name in enumerate(OUTCOMES)}


def _response_batch(problem: Problem, H: np.ndarray, O: np.ndarray, closure_ok: np.ndarray,
                    resolution_deg: float, friction: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Offset responses of K shifted designs (rule: formulations/offset_response.md).

    ``H`` (K, 4) the shifted heights, ``O`` (K, 2) the offsets, ``closure_ok`` (K,).
    Returns ``(code, theta_final, who)``: outcome index into ``OUTCOMES``, final angle
    (rad) and the first fixturing contact (0 = B, 1 = B', -1 = none).
    """
    K = H.shape[0]
    tol = problem.orientation_tolerance
    th_max = min(problem.theta_d + tol + math.radians(0.5), problem.theta_l * (1 - 1e-6))
    theta = _theta_grid(th_max, resolution_deg)
    code = np.full(K, -1)
    thf = np.zeros(K)
    who = np.full(K, -1)
    below = np.any(H <= 0, axis=1)
    code[below] = _CODE["tip below table"]
    rest = np.flatnonzero(~below)
    if rest.size:
        push_bad = pushing_slack(problem, H[rest, 1], friction) <= 0
        code[rest[push_bad]] = _CODE["tips over while pushing"]
        rest = rest[~push_bad]
    chunk = max(1, int(1_500_000 // (theta.size * friction.shape[0])))
    for start in range(0, rest.size, chunk):
        r = rest[start:start + chunk]
        tr = _trajectories(problem, H[r], O[r], theta, friction)
        gap = np.minimum(tr["cB"], tr["cBp"])
        n1 = _first(gap <= 0)
        rows = np.arange(r.size)
        k1 = np.minimum(n1, theta.size - 1)
        who_r = np.where(tr["cB"][rows, k1] <= tr["cBp"][rows, k1], 0, 1)
        # linear interpolation of the gap that closes first
        km = np.maximum(k1 - 1, 0)
        g0, g1 = gap[rows, km], gap[rows, k1]
        with np.errstate(invalid="ignore", divide="ignore"):
            frac = np.where(np.isfinite(g0) & (g0 != g1), g0 / (g0 - g1), 1.0)
        th1 = np.where(n1 == 0, 0.0, theta[km] + np.clip(frac, 0, 1) * (theta[k1] - theta[km]))
        # (16) first: a tip above the part fails (15) too, for want of a contact edge
        fails = np.stack([_first(tr["s16"] <= 0), _first(tr["s15"] <= 0),
                          _first(tr["sAp"] <= 0), _first(tr["sF"] <= 0)])
        kf = fails.min(axis=0)
        why = np.array([_CODE["ejected: A passes over the part (16)"],
                        _CODE["stalls: rolling condition (15) fails"], _CODE["A' leaves e_n"],
                        _CODE["falls away from A (theta_T/theta_E)"]])[fails.argmin(axis=0)]
        c = np.full(r.size, _CODE[ALIGNED])
        t_out = th1.copy()
        c = np.where(~closure_ok[r], _CODE["no form closure"], c)
        c = np.where(th1 > problem.theta_d + tol, _CODE["over-rotated"], c)
        c = np.where(th1 < problem.theta_d - tol, _CODE["jammed early"], c)
        none = n1 >= theta.size
        c = np.where(none, _CODE["over-rotated"], c)
        t_out = np.where(none, th_max, t_out)
        topple = (kf < n1) & (n1 > 0)
        c = np.where(topple, why, c)
        t_out = np.where(topple, theta[np.minimum(kf, theta.size - 1)], t_out)
        c = np.where(n1 == 0, _CODE["jammed early"], c)
        code[r], thf[r] = c, t_out
        who[r] = np.where(none | topple, -1, who_r)
    return code, thf, who


def _window_batch(problem: Problem, H0: np.ndarray, O: np.ndarray, closure_ok: np.ndarray, *,
                  step_mm: float = 0.05, max_mm: float | None = None, tol_mm: float = 0.002,
                  resolution_deg: float = DEFAULT_RESOLUTION_DEG,
                  friction: np.ndarray | None = None, per_batch: int = 8
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Offset windows ``(lo, hi)`` (mm) of N designs, in lockstep (see offset_window)."""
    fr = problem.friction.grid() if friction is None else friction
    N = H0.shape[0]
    if max_mm is None:
        max_mm = float(np.ptp(problem.vertices[:, 1]) + np.ptp(problem.vertices[:, 0]))

    def aligned(rows: np.ndarray, deltas: np.ndarray) -> np.ndarray:
        """deltas (len(rows), m) -> aligned (len(rows), m)."""
        m = deltas.shape[1]
        rr = np.repeat(rows, m)
        Hs = H0[rr] + deltas.reshape(-1)[:, None]
        code, _, _ = _response_batch(problem, Hs, O[rr], closure_ok[rr], resolution_deg, fr)
        return (code == _CODE[ALIGNED]).reshape(len(rows), m)

    lo, hi = np.zeros(N), np.zeros(N)
    ok0 = aligned(np.arange(N), np.zeros((N, 1)))[:, 0]
    for sign, out in ((-1.0, lo), (1.0, hi)):
        last = np.zeros(N)
        bad = np.full(N, np.nan)
        alive = np.flatnonzero(ok0)
        k = 1
        while alive.size and k * step_mm <= max_mm + 1e-12:
            ks = np.arange(k, k + per_batch)
            ks = ks[ks * step_mm <= max_mm + 1e-12]
            ds = sign * step_mm * np.broadcast_to(ks, (alive.size, ks.size))
            al = aligned(alive, ds)
            failed = ~al.all(axis=1)
            j = np.argmin(al, axis=1)  # first non-aligned in the block
            fa = alive[failed]
            bad[fa] = ds[failed, j[failed]]
            last[fa] = np.where(j[failed] > 0, ds[failed, np.maximum(j[failed] - 1, 0)], last[fa])
            last[alive[~failed]] = ds[~failed, -1]
            alive = alive[~failed]
            k += ks.size
        a, b = last.copy(), bad.copy()
        todo = np.flatnonzero(np.isfinite(b))
        while todo.size and np.max(np.abs(b[todo] - a[todo])) > tol_mm:
            m = 0.5 * (a[todo] + b[todo])
            al = aligned(todo, m[:, None])[:, 0]
            a[todo] = np.where(al, m, a[todo])
            b[todo] = np.where(al, b[todo], m)
        out[:] = np.where(ok0, a, 0.0)
    return lo, hi


def _design_arrays(design: Design) -> tuple[np.ndarray, tuple[float, float]]:
    h = design.heights
    o = design.offsets
    return (np.array([h["d_A"], h["d_A_prime"], h["d_B"], h["d_B_prime"]]),
            (o["x_AB"], o["x_A_prime_B_prime"]))


def _closure(problem: Problem, design: Design) -> tuple[bool, float]:
    V = rotated_vertices(problem, problem.theta_d)[0]
    ev = np.roll(V, -1, axis=0) - V
    pts, nrm = [], []
    for r in ROLES:
        c = design.tips[r]
        e = ev[c.edge - 1]
        nrm.append(np.array([-e[1], e[0]]) / np.hypot(*e))  # inward: edge turned +90 deg
        pts.append([c.x, c.z])
    c_, s_ = math.cos(problem.theta_d), math.sin(problem.theta_d)
    com = np.array([c_ * problem.com[0] - s_ * problem.com[1],
                    s_ * problem.com[0] + c_ * problem.com[1]])
    W = wrench_matrix(np.array(pts), np.array(nrm), com, problem.char_length)
    ok = bool(form_closure_minors(W))
    return ok, float(closure_margin(W)) if ok else 0.0


def offset_response(problem: Problem, design: Design, delta: float, *,
                    resolution_deg: float = DEFAULT_RESOLUTION_DEG) -> OffsetOutcome:
    """Predict the outcome when the whole gripper is shifted by ``delta`` mm in height.

    Rule (formulations/offset_response.md): A and A' topple the part with heights
    ``d + delta``; the jaws stall at the first fixturing contact ``theta_1``; the result
    is aligned iff toppling holds up to ``theta_1``, ``|theta_1 - theta_d|`` is within the
    orientation tolerance and the four tips give form closure (a rigid shift of the
    gripper leaves the four-tip grasp unchanged).

    Examples
    --------
    >>> from gripalign_opt import load_problem, example_design
    >>> p = load_problem("fig11")
    >>> offset_response(p, example_design("fig12"), 0.0).outcome
    'aligned'
    """
    h, off = _design_arrays(design)
    ok, _ = _closure(problem, design)
    code, th, who = _response_batch(problem, h[None, :] + float(delta), np.array([off]),
                                    np.array([ok]), resolution_deg, problem.friction.grid())
    w = {0: "B", 1: "B_prime"}.get(int(who[0]))
    return OffsetOutcome(float(delta), OUTCOMES[int(code[0])], math.degrees(float(th[0])), w)


def offset_window(problem: Problem, design: Design, *, step_mm: float = 0.05,
                  max_mm: float | None = None, tol_mm: float = 0.002,
                  resolution_deg: float = DEFAULT_RESOLUTION_DEG) -> tuple[float, float]:
    """The largest interval ``[lo, hi]`` (mm) of aligned offsets around 0.

    Scans outward from 0 in ``step_mm`` steps, then bisects each boundary to ``tol_mm``
    (so the window is good to 0.01 mm).  ``(0, 0)`` when delta = 0 is not aligned.
    ``max_mm`` caps the scan (default: the part's width plus height).

    Examples
    --------
    >>> from gripalign_opt import load_problem, example_design
    >>> lo, hi = offset_window(load_problem("fig11"), example_design("fig12"))
    >>> round(lo, 2), round(hi, 2)
    (-0.81, 0.63)
    """
    h, off = _design_arrays(design)
    ok, _ = _closure(problem, design)
    lo, hi = _window_batch(problem, h[None, :], np.array([off]), np.array([ok]),
                           step_mm=step_mm, max_mm=max_mm, tol_mm=tol_mm,
                           resolution_deg=resolution_deg)
    return float(lo[0]), float(hi[0])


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
    chunk = max(1, int(1_500_000 // (T * friction.shape[0])))
    acc = {k: (np.empty(N), np.empty(N)) for k in ("s15", "s16", "sAp")}
    for a in range(0, N, chunk):
        b = min(N, a + chunk)
        th = np.tile(theta, b - a)
        hA, hAp = np.repeat(dA[a:b], T), np.repeat(dAp[a:b], T)
        tr = toppling_slacks(problem, th, hA, hAp, friction)
        tr["sAp"] = vertex_functions(problem, th)[:, -1] - hAp
        for key in acc:
            v = tr[key].reshape(b - a, T)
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
    N, T = d_drive.size, theta.size
    td = problem.theta_d
    th = np.tile(theta, N)
    hd, hf, off = np.repeat(d_drive, T), np.repeat(d_fix, T), np.repeat(offset, T)
    if side == "right":
        gap = clearance_B(problem, th, hd, hf, off)
        rate = chord_end_rate(problem, th, hd, "right") - chord_end_rate(problem, th, hf, "right")
    else:
        gap = clearance_B_prime(problem, th, hd, hf, off)
        rate = chord_end_rate(problem, th, hf, "left") - chord_end_rate(problem, th, hd, "left")
    gap, rate = gap.reshape(N, T), rate.reshape(N, T)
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
    if design.problem is not problem and design.problem.to_dict() != problem.to_dict():
        raise GripAlignError("design: its problem differs from the one given")
    if not resolution_deg > 0:
        raise GripAlignError(f"resolution_deg: must be > 0, got {resolution_deg}")
    fr = problem.friction.grid() if friction is None else np.atleast_2d(friction)
    h, off = _design_arrays(design)
    dA, dAp, dB, dBp = h
    td = problem.theta_d
    theta = _theta_grid(td, resolution_deg)
    conds: list[Condition] = []

    # roles of the contacts at theta_d
    ch = chord(problem, td, h)
    vis_ok = {
        "A": int(ch.edge_right[0]) + 1 == design.tips["A"].edge,
        "B": int(ch.edge_right[2]) + 1 == design.tips["B"].edge,
        "A_prime": design.tips["A_prime"].edge == problem.n,
        "B_prime": int(ch.edge_left[3]) + 1 == design.tips["B_prime"].edge,
    }
    wrong = [r for r, ok in vis_ok.items() if not ok]
    conds.append(Condition("contact edges", not wrong, 0.0 if not wrong else -1.0, "-", None,
                           "A, B on visible edges; A' on e_n; B' on an invisible edge"
                           + (f"; wrong: {', '.join(wrong)}" if wrong else "")))
    eps = problem.clearance
    sl = {r: min(c.w - eps, problem.lengths[c.edge - 1] - eps - c.w) for r, c in design.tips.items()}
    r_min = min(sl, key=sl.get)
    conds.append(Condition("clearance epsilon", sl[r_min] >= -1e-9, sl[r_min], "mm",
                           math.degrees(td), f"tightest: {r_min}"))
    conds.append(Condition("tips above table", h.min() > 0, h.min(), "mm", None))
    pc = _pair_conditions(problem, np.array([dA]), np.array([dAp]), theta, fr)
    details = {"pushing phase": "A' slides the part without tipping it over v2",
               "toppling (15)": "A above the rolling function",
               "toppling (16)": "A below the top of the part", "A' on e_n": "A' below v_n"}
    for name in _PAIR_CONDITIONS:
        v, at = pc[name]
        unit = "deg" if name.startswith("theta") else "mm"
        conds.append(Condition(name, v[0] > 0, v[0], unit, None if at is None else at[0],
                               details.get(name, "")))
    paper_access = {}
    for name, role, args in (("accessibility B", "B", (dA, dB, off[0], "right")),
                             ("accessibility B'", "B_prime", (dAp, dBp, off[1], "left"))):
        v, at, paper = _access_conditions(problem, np.array([args[0]]), np.array([args[1]]),
                                          np.array([args[2]]), args[3], theta)
        conds.append(Condition(name, v[0] > 0, v[0], "mm/deg", at[0],
                               "gap / remaining rotation stays positive until theta_d"))
        paper_access[role] = bool(paper[0])
    ok_fc, cm = _closure(problem, design)
    conds.append(Condition("form closure", ok_fc, cm, "-", math.degrees(td),
                           "signed minors of the wrench matrix share one sign"))

    valid = all(c.ok for c in conds)
    margin = min(c.slack for c in conds if c.unit == "mm")
    crit = {"theta_C": math.degrees(problem.theta_C), "theta_l": math.degrees(problem.theta_l),
            "theta_T": math.degrees(pc["_theta_T"][0][0]),
            "theta_E": math.degrees(pc["_theta_E"][0][0])}
    win = None
    if window:
        win = offset_window(problem, design, resolution_deg=resolution_deg) if valid else (0.0, 0.0)
    return Certificate(valid, tuple(conds), float(margin), float(cm), win, crit, resolution_deg,
                       paper_access)
