"""The optimised design against the best sampled design at several k, by one certificate."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Sequence

from .design import Design
from .errors import GripAlignError
from .optimize import OptimizeResult, _task_key, optimize_design
from .problem import Problem
from .sampler import sample_designs

__all__ = ["CompareRow", "Comparison", "compare"]


@dataclass(frozen=True, eq=False)
class CompareRow:
    """One method's best design and the certificate's figures (mm; time in s)."""

    method: str
    k: int | None
    solutions: int
    window_mm: tuple[float, float] | None
    half_width_mm: float
    margin_mm: float | None
    closure_margin: float | None
    time_s: float
    design: Design | None = field(repr=False)

    def to_dict(self) -> dict[str, Any]:
        return {"method": self.method, "k": self.k, "solutions": self.solutions,
                "offset_window_mm": None if self.window_mm is None else list(self.window_mm),
                "half_width_mm": self.half_width_mm, "margin_mm": self.margin_mm,
                "closure_margin": self.closure_margin, "time_s": round(self.time_s, 4),
                "design": None if self.design is None else self.design.to_dict()}


@dataclass(frozen=True, eq=False)
class Comparison:
    """Rows of :func:`compare`, the optimiser first."""

    problem: Problem
    rows: tuple[CompareRow, ...]

    def table(self) -> str:
        """The comparison as a plain-text table."""
        head = (f"{'method':<10}{'k':>4}{'solutions':>11}{'window [mm]':>20}{'half-width':>12}"
                f"{'margin_mm':>11}{'closure':>9}{'time [s]':>10}")
        lines = [head, "-" * len(head)]
        for r in self.rows:
            win = "-" if r.window_mm is None else f"[{r.window_mm[0]:+.3f}, {r.window_mm[1]:+.3f}]"
            lines.append(
                f"{r.method:<10}{'-' if r.k is None else r.k:>4}{r.solutions:>11}{win:>20}"
                f"{r.half_width_mm:>12.3f}"
                f"{'-' if r.margin_mm is None else format(r.margin_mm, '.3f'):>11}"
                f"{'-' if r.closure_margin is None else format(r.closure_margin, '.3f'):>9}"
                f"{r.time_s:>10.2f}")
        opt = self.rows[0]
        for r in self.rows[1:]:
            if r.half_width_mm > 0 and opt.half_width_mm > 0:
                lines.append(f"optimised / sampled k={r.k}: half-width x"
                             f"{opt.half_width_mm / r.half_width_mm:.2f}; sampler time / "
                             f"optimiser time = {r.time_s / max(opt.time_s, 1e-9):.2f}")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        return {"problem": self.problem.to_dict(), "rows": [r.to_dict() for r in self.rows]}


def _row(method: str, k: int | None, n: int, design: Design | None, t: float) -> CompareRow:
    c = None if design is None else design.certificate
    if c is None or not c.valid:
        return CompareRow(method, k, n, None, 0.0, None, None, t, None)
    return CompareRow(method, k, n, c.offset_window_mm, c.half_width_mm, c.margin_mm,
                      c.closure_margin, t, design)


def compare(problem: Problem, ks: Sequence[int] = (5, 10, 20, 40), *,
            result: OptimizeResult | None = None, progress: bool | None = None
            ) -> Comparison:
    """The optimised design against the best sampled design at each ``k``.

    Every design is judged by the same certificate (``certify``); the sampler ranks its
    solutions by the certified half-width.  Times are wall-clock seconds of each method
    alone (the optimiser's includes building its NLP on the first call for a problem).

    Parameters
    ----------
    problem : Problem
    ks : sequence of int
        Sample points per edge for the sampler runs (k = 40 takes minutes on a 5-vertex part).
    result : OptimizeResult, optional
        An :func:`optimize_design` result for ``problem``, to compare instead of a new run
        (its time is the one it took, ``result.stats.time_s``).
    progress : bool, optional
        Progress bars of the sampler runs.

    Returns
    -------
    Comparison
    """
    ks = list(ks)
    for k in ks:
        if not (isinstance(k, int) and k >= 1):
            raise GripAlignError(f"ks: each k must be an integer >= 1, got {k!r}")
    if result is not None and not (isinstance(result, OptimizeResult) and (
            result.design is None or _task_key(result.design.problem) == _task_key(problem))):
        raise GripAlignError("result: expected an optimize_design result for this problem")
    t0 = time.perf_counter()
    res = optimize_design(problem, progress=progress) if result is None else result
    t_opt = time.perf_counter() - t0 if result is None else res.stats.time_s
    rows = [_row("optimise", None, 1 if res.success else 0, res.design, t_opt)]
    for k in ks:
        t0 = time.perf_counter()
        sres = sample_designs(problem, k, progress=progress)
        rows.append(_row("sample", k, len(sres.designs), sres.best, time.perf_counter() - t0))
    return Comparison(problem, tuple(rows))
