"""Trade-offs of a task: window against closure margin, and the alignability map over theta_d.

Both are built from :func:`optimize_design` and every point is a certified design; see
formulations/robust_design.md ("Trade-offs").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from .certificate import certify_many
from .design import Design
from .errors import GripAlignError
from .optimize import OptimizeResult, _lp_design_at, _nlp_for, optimize_design
from .problem import Problem
from ._progress import progress_bar

__all__ = ["ParetoFront", "pareto_front", "AlignabilityMap", "alignability_map"]


@dataclass(frozen=True, eq=False)
class ParetoFront:
    """Certified designs that trade offset-window half-width against closure margin.

    ``half_width_mm`` and ``closure_margin`` are the certificate's figures of ``designs``
    (non-dominated points only, sorted by half-width).  ``s_levels_mm`` are the half-widths
    at which the closure LP was solved.
    """

    half_width_mm: np.ndarray
    closure_margin: np.ndarray
    designs: tuple[Design, ...] = field(repr=False)
    s_levels_mm: np.ndarray = field(repr=False)

    def to_dict(self) -> dict[str, Any]:
        return {"half_width_mm": self.half_width_mm.tolist(),
                "closure_margin": self.closure_margin.tolist(),
                "designs": [d.to_dict() for d in self.designs]}


def pareto_front(problem: Problem, result: OptimizeResult | None = None, *,
                 n: int = 8) -> ParetoFront:
    """The front of offset window against closure margin around the optimum.

    Keeping the optimum's toppling tips (d_A, d_A'), the closure LP is solved at ``n``
    half-widths ``s`` from 0 to the NLP's optimum: a smaller window leaves B and B' wider
    ranges, so the closure margin can grow.  Each design is certified; the non-dominated
    ones (by certified half-width and closure margin) form the front.

    Parameters
    ----------
    problem : Problem
    result : OptimizeResult, optional
        A successful :func:`optimize_design` result for ``problem`` (computed if omitted).
    n : int
        Number of half-width levels (>= 2).

    Returns
    -------
    ParetoFront
    """
    if not (isinstance(n, int) and n >= 2):
        raise GripAlignError(f"n: must be an integer >= 2, got {n!r}")
    res = optimize_design(problem) if result is None else result
    if not res.success or res.branch is None or res.nlp_solution is None:
        raise GripAlignError(f"pareto: no design to start from ({res.message or res.status})")
    nlp, _ = _nlp_for(problem, res.stats.theta_grid, res.stats.margin_mm)
    sol = res.nlp_solution
    levels = np.linspace(0.0, sol.s, n)
    designs: list[Design] = []
    for s in levels:
        d = _lp_design_at(problem, nlp, sol.heights, float(s), res.branch)
        if d is not None:
            designs.append(d)
    designs.append(res.design)
    certs = certify_many(problem, designs)
    pts = [(c.half_width_mm, c.closure_margin, d.with_certificate(c))
           for d, c in zip(designs, certs) if c.valid]
    front = [p for p in pts
             if not any((q[0] >= p[0] and q[1] >= p[1]) and (q[0] > p[0] or q[1] > p[1])
                        for q in pts)]
    uniq: dict[tuple[float, float], tuple[float, float, Design]] = {}
    for w, cm, d in sorted(front, key=lambda t: (t[0], -t[1])):
        uniq.setdefault((round(w, 6), round(cm, 6)), (w, cm, d))
    pts_ = list(uniq.values())
    return ParetoFront(np.array([q[0] for q in pts_]), np.array([q[1] for q in pts_]),
                       tuple(q[2] for q in pts_), levels)


@dataclass(frozen=True, eq=False)
class AlignabilityMap:
    """Best certified half-width (mm) for each theta_d, and what limits it.

    ``limiting[i]`` names the conditions that bind at the optimiser's solution where a
    design exists (the rows of the NLP at its optimum), or that rule designs out where none
    does (``half_width_mm[i] = 0``).
    """

    theta_d_deg: np.ndarray
    half_width_mm: np.ndarray
    limiting: tuple[str, ...]
    theta_C_deg: float
    theta_l_deg: float

    def to_dict(self) -> dict[str, Any]:
        return {"theta_d_deg": self.theta_d_deg.tolist(),
                "half_width_mm": self.half_width_mm.tolist(), "limiting": list(self.limiting),
                "theta_C_deg": self.theta_C_deg, "theta_l_deg": self.theta_l_deg}


def alignability_map(problem: Problem, theta_d_deg: Sequence[float] | None = None, *,
                     n: int = 16, progress: bool | None = None) -> AlignabilityMap:
    """For the part of ``problem``, the best window for each desired angle in (0, theta_l).

    Parameters
    ----------
    problem : Problem
        The part (its own theta_d is ignored).
    theta_d_deg : sequence of float, optional
        Angles to try (degrees); default ``n`` angles evenly inside (0, theta_l).
    n : int
        Number of default angles.
    progress : bool, optional
        tqdm bar (default: when stderr is a terminal).

    Returns
    -------
    AlignabilityMap
    """
    tl = math.degrees(problem.theta_l)
    if theta_d_deg is None:
        if not (isinstance(n, int) and n >= 1):
            raise GripAlignError(f"n: must be an integer >= 1, got {n!r}")
        angles = np.linspace(0.0, tl, n + 2)[1:-1]
    else:
        angles = np.asarray(theta_d_deg, dtype=float).ravel()
        bad = angles[~((angles > 0) & (angles < tl))]
        if bad.size:
            raise GripAlignError(f"theta_d_deg: {bad[0]:g} is not in (0, theta_l = {tl:.2f}) deg")
    bar = progress_bar(progress, angles.size, "alignability map", unit="angle")
    hw, why = [], []
    try:
        for a in angles:
            res = optimize_design(problem.with_theta_d(float(a)), progress=False)  # one bar
            hw.append(res.half_width_mm if res.success else 0.0)
            why.append(", ".join(res.limiting) if res.limiting else res.message)
            if bar is not None:
                bar.update()
    finally:
        if bar is not None:
            bar.close()
    return AlignabilityMap(angles, np.array(hw), tuple(why), math.degrees(problem.theta_C), tl)
