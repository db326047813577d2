"""Model against simulation (issue 5, item 6).

* :func:`compare_windows` -- the model's offset window (``offset_window``) against the simulated
  one, offset by offset, for given designs (Fig. 12, the best sampled designs).
* :func:`compare_random` -- certified random designs (random parts, random friction inside
  the bounds): the certificate's verdict and the offset-response rule against the simulated
  outcome, at a few offsets; also uncertified random designs, for the other side of the
  confusion matrix.
* :func:`main` -- ``python -m gripalign_opt.sim.validate [--quick] [-o FILE]`` runs both and
  prints the report that formulations/simulation.md quotes.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ..design import Design, design_from_dict
from ..problem import Problem
from .core import draw_friction, simulate
from .sweep import SweepResult, pool_map, sweep

__all__ = ["WindowComparison", "RandomComparison", "compare_windows", "compare_random",
           "classify_continuation", "main"]


@dataclass(frozen=True, eq=False)
class WindowComparison:
    """Model window against simulated window for one design (mm)."""

    label: str
    model_window_mm: tuple[float, float]
    sweep: SweepResult
    model_aligned: np.ndarray          # offset_response(...).aligned at the sweep's offsets
    model_outcomes: tuple[str, ...]

    @property
    def agreement_success(self) -> float:
        """Share of offsets where model-aligned equals simulated success >= 95 %."""
        return float(np.mean(self.model_aligned == (self.sweep.success_rate >= 0.95)))

    @property
    def agreement_settled(self) -> float:
        return float(np.mean(self.model_aligned == (self.sweep.settled_rate >= 0.95)))

    def to_dict(self) -> dict[str, Any]:
        return {"label": self.label, "model_window_mm": list(self.model_window_mm),
                "simulated_window_mm": self.sweep.window_mm and list(self.sweep.window_mm),
                "settled_window_mm": (self.sweep.settled_window_mm
                                      and list(self.sweep.settled_window_mm)),
                "agreement_success": self.agreement_success,
                "agreement_settled": self.agreement_settled,
                "model_outcomes": list(self.model_outcomes), "sweep": self.sweep.to_dict()}


def compare_windows(items: Sequence[tuple[str, Problem, Design]], *,
                    offsets: Sequence[float] | None = None, trials: int = 10,
                    processes: int = 2, progress: bool = True, seed: int = 0,
                    **sim_options: Any) -> list[WindowComparison]:
    """Model against simulated offset window for each ``(label, problem, design)``."""
    from ..offset import offset_response, offset_window

    offs = np.round(np.arange(-1.5, 1.5001, 0.1), 6) if offsets is None else np.asarray(offsets)
    out = []
    for label, problem, design in items:
        mw = offset_window(problem, design)
        sw = sweep(problem, design, offsets=offs, trials=trials, processes=processes,
                   progress=progress, seed=seed, **sim_options)
        resp = [offset_response(problem, design, float(d)) for d in offs]
        out.append(WindowComparison(label, mw, sw, np.array([r.aligned for r in resp]),
                                    tuple(r.outcome for r in resp)))
    return out


# ------------------------------------------------------------------ random designs
def _random_task(task: tuple) -> dict:
    design_dict, delta, mu_s, mu_t, options = task
    d = design_from_dict(design_dict)
    r = simulate(d.problem, d, offset_mm=delta, mu_s=mu_s, mu_t=mu_t, **options)
    out = r.to_dict()
    out.pop("trajectory")
    out["settled"] = r.settled
    return out


def _map(fn, tasks, processes: int, progress: bool, desc: str) -> list:
    return pool_map(fn, tasks, processes=processes, progress=progress, desc=desc, chunksize=4)


def classify_continuation(model_first: str | None, theta_1: float | None, sim: dict,
                          theta_d: float) -> str:
    """What the simulation did after the model's first fixturing contact.

    ``"stalled at theta_1"`` (the model's rule), ``"went on to theta_d"`` (the part kept
    turning into the four-tip pocket), ``"stopped between"``, ``"past theta_d"``, or
    ``"before theta_1"`` (the motion ended earlier) -- all angles in degrees, 0.3 deg bands.
    """
    if model_first is None or theta_1 is None or not math.isfinite(theta_1):
        return "no fixturing contact in the model"
    if abs(theta_1 - theta_d) <= 0.3:
        return "theta_1 = theta_d"
    th = sim["final_theta_deg"]
    if abs(th - theta_1) <= 0.3:
        return "stalled at theta_1"
    if abs(th - theta_d) <= 0.3:
        return "went on to theta_d"
    lo, hi = sorted((theta_1, theta_d))
    if lo < th < hi:
        return "stopped between"
    if th < theta_1:
        return "before theta_1"
    return "past theta_d"


@dataclass(frozen=True, eq=False)
class RandomComparison:
    """Certified random designs against simulation.

    ``rows`` holds one dict per (design, offset): the model's verdicts and the simulated
    result.  ``uncertified`` the same at delta = 0 for random designs that fail the
    certificate.
    """

    rows: list
    uncertified: list
    n_parts: int
    wall_s: float
    notes: dict = field(default_factory=dict)
    designs: list = field(default_factory=list, repr=False)   # design dicts, rows' "design"

    def _at(self, delta: float) -> list:
        return [r for r in self.rows if abs(r["delta"] - delta) < 1e-9]

    def agreement(self, *, delta: float = 0.0, settled: bool = False) -> float:
        """Share of certified designs the simulation confirms at ``delta``."""
        rows = self._at(delta)
        key = "settled" if settled else "success"
        return float(np.mean([r["sim"][key] if key == "settled" else
                              r["sim"]["outcome"] == "success" for r in rows])) if rows else math.nan

    def confusion(self, delta: float = 0.0) -> dict[str, int]:
        """Model verdict (certified / offset rule) against sim success at ``delta``."""
        c = {"model ok, sim ok": 0, "model ok, sim fails": 0, "model fails, sim ok": 0,
             "model fails, sim fails": 0}
        rows = [r for r in self._at(delta)]
        if delta == 0.0:
            rows = rows + self.uncertified
        for r in rows:
            m = r["model_ok"]
            s = r["sim"]["outcome"] == "success"
            c[f"model {'ok' if m else 'fails'}, sim {'ok' if s else 'fails'}"] += 1
        return c

    def continuation(self) -> dict[str, dict[str, int]]:
        """After the first fixturing contact: count by (first tip, sign of delta)."""
        out: dict[str, dict[str, int]] = {}
        for r in self.rows:
            if r["model_first"] is None:
                continue
            key = f"{r['model_first']} first, delta {'<' if r['delta'] < 0 else '>=' } 0"
            k2 = r["continuation"]
            out.setdefault(key, {})
            out[key][k2] = out[key].get(k2, 0) + 1
        return out

    def disagreements(self, delta: float = 0.0) -> dict[str, int]:
        """Simulated outcomes of the certified designs that did not succeed at ``delta``."""
        out: dict[str, int] = {}
        for r in self._at(delta):
            o = r["sim"]["outcome"]
            if o != "success":
                out[o] = out.get(o, 0) + 1
        return out

    def to_dict(self) -> dict[str, Any]:
        deltas = sorted({r["delta"] for r in self.rows})
        return {"n_designs": len(self._at(0.0)), "n_parts": self.n_parts,
                "n_uncertified": len(self.uncertified), "wall_s": self.wall_s,
                "agreement": {str(d): self.agreement(delta=d) for d in deltas},
                "agreement_settled": {str(d): self.agreement(delta=d, settled=True)
                                      for d in deltas},
                "confusion_delta0": self.confusion(0.0),
                "disagreements": {str(d): self.disagreements(d) for d in deltas},
                "continuation": self.continuation(), "rows": self.rows,
                "uncertified": self.uncertified, "notes": self.notes,
                "designs": self.designs}


def compare_random(n_designs: int = 200, *, per_part: int = 2, k: int = 4,
                   offsets: Sequence[float] = (-0.5, 0.0, 0.5), n_uncertified: int = 50,
                   seed: int = 0, processes: int = 2, progress: bool = True,
                   **sim_options: Any) -> RandomComparison:
    """Certified random designs (sampler solutions on random parts) against simulation.

    Each random part (``gripalign_opt._random.random_problem``) is solved by the sampler
    (``k`` points per edge, certified); ``per_part`` of its solutions are drawn at random.
    Each design is simulated once per offset with friction drawn inside the bounds.  Then
    ``n_uncertified`` random designs (``random_design``) that fail the certificate are
    simulated at delta = 0.
    """
    from .._random import random_design, random_problem
    from ..certificate import certify
    from ..offset import offset_response
    from ..sampler import sample_designs

    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    designs: list[Design] = []
    n_parts = 0
    while len(designs) < n_designs:
        p = random_problem(rng)
        res = sample_designs(p, k=k, rank=False, progress=False)
        if not res.designs:
            continue
        n_parts += 1
        idx = rng.choice(len(res.designs), size=min(per_part, len(res.designs)), replace=False)
        designs.extend(res.designs[int(i)] for i in idx)
    designs = designs[:n_designs]
    bad: list[Design] = []
    tries = 0
    while len(bad) < n_uncertified and tries < 50 * max(1, n_uncertified):
        tries += 1
        p = random_problem(rng)
        d = random_design(p, rng)
        if not certify(p, d, window=False).valid:
            bad.append(d)

    opts = dict(sim_options)
    tasks, meta = [], []
    for i, d in enumerate(designs):
        dd = d.to_dict()
        for delta in offsets:
            ms, mt = draw_friction(d.problem, rng)
            tasks.append((dd, float(delta), ms, mt, opts))
            m = offset_response(d.problem, d, float(delta))
            meta.append({"design": i, "delta": float(delta), "model_ok": m.aligned,
                         "model_outcome": m.outcome, "model_first": m.first_contact,
                         "model_theta_1": m.theta_1_deg,
                         "theta_d_deg": d.problem.theta_d_deg, "certified": True})
    for i, d in enumerate(bad):
        ms, mt = draw_friction(d.problem, rng)
        tasks.append((d.to_dict(), 0.0, ms, mt, opts))
        m = offset_response(d.problem, d, 0.0)
        meta.append({"design": -1 - i, "delta": 0.0, "model_ok": False,
                     "model_outcome": m.outcome, "model_first": m.first_contact,
                     "model_theta_1": m.theta_1_deg,
                     "theta_d_deg": d.problem.theta_d_deg, "certified": False})
    sims = _map(_random_task, tasks, processes, progress, "random designs")
    rows, unc = [], []
    for m, s in zip(meta, sims):
        m = dict(m, sim=s)
        m["continuation"] = classify_continuation(m["model_first"], m["model_theta_1"], s,
                                                  m["theta_d_deg"])
        (rows if m["certified"] else unc).append(m)
    return RandomComparison(rows, unc, n_parts, time.perf_counter() - t0,
                            {"k": k, "per_part": per_part, "offsets": list(offsets),
                             "seed": seed}, [d.to_dict() for d in designs])


# ------------------------------------------------------------------ report
def embedded_items(*, k: int = 6) -> list[tuple[str, Problem, Design]]:
    """Fig. 12 on fig11, and the best sampled design of every embedded part."""
    from ..design import example_design
    from ..problem import embedded_parts, load_problem
    from ..sampler import sample_designs

    items = [("fig11 / paper Fig. 12", load_problem("fig11"), example_design("fig12"))]
    for name in embedded_parts():
        p = load_problem(name)
        res = sample_designs(p, k=10 if name == "fig11" else k, progress=False)
        if res.best is not None:
            items.append((f"{name} / best sampled (k={10 if name == 'fig11' else k})", p,
                          res.best))
    return items


def report(windows: list[WindowComparison], rand: RandomComparison | None) -> str:
    lines = ["Model window against simulated window (mm)"]
    for w in windows:
        sw, st = w.sweep.window_mm, w.sweep.settled_window_mm
        f = lambda x: "none" if x is None else f"[{x[0]:+.2f}, {x[1]:+.2f}]"  # noqa: E731
        lines.append(f"  {w.label:<40} model {f(w.model_window_mm)}  sim success {f(sw)}  "
                     f"sim settled {f(st)}  agreement per offset: success "
                     f"{w.agreement_success:.0%}, settled {w.agreement_settled:.0%}")
    if rand is not None:
        d = rand.to_dict()
        lines.append(f"Random certified designs: {d['n_designs']} designs on {d['n_parts']} parts"
                     f", {d['n_uncertified']} uncertified ({d['wall_s']:.0f} s)")
        for k, v in d["agreement"].items():
            lines.append(f"  delta {float(k):+.2f} mm: sim success {v:.1%}, settled "
                         f"{d['agreement_settled'][k]:.1%}; failures {d['disagreements'][k]}")
        lines.append(f"  confusion at delta 0 (with the uncertified): {d['confusion_delta0']}")
        lines.append("  after the model's first fixturing contact:")
        for k, v in sorted(d["continuation"].items()):
            lines.append(f"    {k}: {v}")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m gripalign_opt.sim.validate",
                                 description="Model against simulation (issue 5).")
    ap.add_argument("--quick", action="store_true", help="a small run")
    ap.add_argument("--designs", type=int, default=200, help="random certified designs")
    ap.add_argument("--trials", type=int, default=10, help="trials per offset (windows)")
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--engine", choices=("pymunk", "mujoco"), default="pymunk")
    ap.add_argument("--no-windows", action="store_true")
    ap.add_argument("--no-random", action="store_true")
    ap.add_argument("-o", "--output", help="write the full comparison as JSON")
    a = ap.parse_args(argv)
    n = 20 if a.quick else a.designs
    trials = 3 if a.quick else a.trials
    wins = [] if a.no_windows else compare_windows(
        embedded_items(k=4 if a.quick else 6)[: 2 if a.quick else None],
        trials=trials, processes=a.processes, engine=a.engine)
    rand = None if a.no_random else compare_random(n, processes=a.processes,
                                                   n_uncertified=10 if a.quick else 50,
                                                   engine=a.engine)
    print(report(wins, rand))
    if a.output:
        with open(a.output, "w", encoding="utf-8") as fh:
            json.dump({"windows": [w.to_dict() for w in wins],
                       "random": None if rand is None else rand.to_dict()}, fh, indent=1,
                      default=float)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())


def wedge_equilibrium(problem: Problem, design: Design, theta_deg: float, mu_s: float,
                      mu_t: float, *, push_weights: float = 10.0) -> bool:
    """Whether A, A' and P can hold the part still at ``theta_deg`` (a wedge, a jam).

    A linear feasibility problem: forces anywhere inside the three friction cones (A and A'
    with ``mu_t``, P with ``mu_s``), A' pushing horizontally with ``push_weights`` part
    weights, in equilibrium with the weight.  The rolling condition (15) checks one sliding
    mode (forces on given cone edges); this checks that no sticking, wedged equilibrium
    exists -- the jam the simulation finds at high friction (formulations/simulation.md).
    """
    from scipy.optimize import linprog

    from ..geometry import chord, com_position, rotated_vertices

    th = math.radians(theta_deg)
    h = design.heights
    V = rotated_vertices(problem, th)[0]
    ch = chord(problem, th, h["d_A"])
    chp = chord(problem, th, h["d_A_prime"])
    eA, eAp = int(ch.edge_right[0]), int(chp.edge_left[0])
    if eA < 0 or eAp < 0:
        return False

    def inward(e: int) -> np.ndarray:
        t = V[(e + 1) % len(V)] - V[e]
        t = t / np.hypot(*t)
        return np.array([-t[1], t[0]])

    contacts = [(np.array([ch.x_right[0], h["d_A"]]), inward(eA), mu_t),
                (np.array([chp.x_left[0], h["d_A_prime"]]), inward(eAp), mu_t),
                (V[0], np.array([0.0, 1.0]), mu_s)]
    cols = []
    for q, n, mu in contacts:
        t = np.array([-n[1], n[0]])
        for f in (n + mu * t, n - mu * t):
            cols.append([f[0], f[1], q[0] * f[1] - q[1] * f[0]])
    M = np.array(cols).T
    c = com_position(problem, np.array([th]))[0]
    weight = np.array([0.0, -1.0, -c[0]])
    push = np.zeros(6)
    push[2:4] = M[0, 2:4]       # horizontal component of the A' force
    r = linprog(np.zeros(6), A_eq=np.vstack([M, push]),
                b_eq=np.concatenate([-weight, [push_weights]]), bounds=[(0, None)] * 6)
    return r.status == 0
