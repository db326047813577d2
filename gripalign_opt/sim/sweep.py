"""The paper's Experiment 1 in simulation: success rate against gripper height offset.

Trials run in parallel over processes (``spawn`` context, top-level worker functions); a
script that calls :func:`sweep` with ``processes > 1`` needs the usual
``if __name__ == "__main__":`` guard.
Trial ``j`` uses the same friction draw at every offset (common random numbers), so rates
at neighbouring offsets differ by the mechanics, not by the draw.
"""

from __future__ import annotations

import math
import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ..design import Design, design_from_dict
from ..errors import GripAlignError
from ..problem import Problem
from .core import OUTCOMES, draw_friction, simulate
from .._progress import progress_bar

__all__ = ["SweepResult", "sweep", "yaw_sweep", "simulated_window", "default_offsets"]

#: An offset counts in the simulated window when at least this share of trials succeed.
WINDOW_RATE = 0.95


def default_offsets(lo: float = -3.0, hi: float = 3.0, step: float = 0.25) -> np.ndarray:
    """Offsets from ``lo`` to ``hi`` (mm) in ``step`` (the issue's default grid)."""
    if not (step > 0 and hi >= lo):
        raise GripAlignError(f"offsets: need lo <= hi and step > 0, got {lo}, {hi}, {step}")
    n = int(math.floor((hi - lo) / step + 1e-9)) + 1
    return np.round(lo + step * np.arange(n), 10)


def simulated_window(offsets: np.ndarray, rate: np.ndarray, threshold: float = WINDOW_RATE
                     ) -> tuple[float, float] | None:
    """Largest run of offsets around 0 whose rate is >= ``threshold``, as ``(lo, hi)`` mm.

    The run must contain the offset nearest 0; None when that offset fails.
    """
    offsets = np.asarray(offsets, float)
    order = np.argsort(offsets)
    o, r = offsets[order], np.asarray(rate, float)[order]
    i0 = int(np.argmin(np.abs(o)))
    if r[i0] < threshold:
        return None
    lo = hi = i0
    while lo > 0 and r[lo - 1] >= threshold:
        lo -= 1
    while hi < len(o) - 1 and r[hi + 1] >= threshold:
        hi += 1
    return float(o[lo]), float(o[hi])


@dataclass(frozen=True, eq=False)
class SweepResult:
    """Outcome counts per offset of a simulated Experiment 1.

    Attributes
    ----------
    offsets : ndarray (K,)
        Gripper height offsets delta (mm).
    trials : int
        Trials per offset.
    counts : dict[str, ndarray (K,)]
        Trials per outcome and offset.
    settled : ndarray (K,)
        Trials that succeeded or shifted into the four-tip pocket within the tolerance.
    final_theta_deg : ndarray (K, trials)
        Angle at the stall of every trial.
    window_mm : tuple or None
        The simulated window: offsets around 0 where >= 95 % of trials succeed.
    settled_window_mm : tuple or None
        The same with "settled" in place of "success".
    engine : str
    wall_s : float
        Wall time of the sweep (s); ``s_per_trial`` is the mean CPU time of one trial.
    """

    offsets: np.ndarray
    trials: int
    counts: dict
    settled: np.ndarray
    final_theta_deg: np.ndarray
    window_mm: tuple[float, float] | None
    settled_window_mm: tuple[float, float] | None
    engine: str
    wall_s: float
    s_per_trial: float
    processes: int
    variable: str = "offset_mm"

    @property
    def success_rate(self) -> np.ndarray:
        return self.counts["success"] / self.trials

    @property
    def settled_rate(self) -> np.ndarray:
        return self.settled / self.trials

    def to_dict(self) -> dict[str, Any]:
        return {"offsets_mm": self.offsets.tolist(), "trials": self.trials,
                "counts": {k: v.tolist() for k, v in self.counts.items()},
                "success_rate": self.success_rate.tolist(),
                "settled_rate": self.settled_rate.tolist(),
                "window_mm": None if self.window_mm is None else list(self.window_mm),
                "settled_window_mm": (None if self.settled_window_mm is None
                                      else list(self.settled_window_mm)),
                "engine": self.engine, "wall_s": self.wall_s, "s_per_trial": self.s_per_trial,
                "processes": self.processes, "variable": self.variable}

    def table(self) -> str:
        """The Fig. 16 table: one row per offset, success rate and outcome counts."""
        short = {"success": "ok", "shifted": "shift", "dropped": "drop", "jam": "jam",
                 "no rotation": "norot", "wrong orientation": "wrong", "ejected": "eject"}
        var = "delta mm" if self.variable == "offset_mm" else "yaw deg"
        unit = "mm" if self.variable == "offset_mm" else "deg"
        head = (f"{var:>8}  {'success':>7}  {'settled':>7}  "
                + "  ".join(f"{short[o]:>5}" for o in OUTCOMES))
        lines = [head]
        for k, d in enumerate(self.offsets):
            lines.append(f"{d:8.2f}  {self.success_rate[k]:7.0%}  {self.settled_rate[k]:7.0%}  "
                         + "  ".join(f"{int(self.counts[o][k]):>5}" for o in OUTCOMES))
        w = self.window_mm
        sw = self.settled_window_mm
        lines.append(f"simulated window (>= {WINDOW_RATE:.0%} success): "
                     + ("none" if w is None else f"[{w[0]:+.2f}, {w[1]:+.2f}] {unit}"))
        lines.append(f"settled window (>= {WINDOW_RATE:.0%} success or shifted into the pocket): "
                     + ("none" if sw is None else f"[{sw[0]:+.2f}, {sw[1]:+.2f}] {unit}"))
        lines.append(f"{self.trials} trials x {len(self.offsets)} offsets, {self.engine}, "
                     f"{self.processes} processes: {self.wall_s:.1f} s wall, "
                     f"{self.s_per_trial:.2f} s per trial")
        return "\n".join(lines)


# ------------------------------------------------------------------ workers
_WORKER: dict[str, Any] = {}


def _init_worker(design_dict: dict, options: dict) -> None:
    d = design_from_dict(design_dict)
    _WORKER["design"] = d
    _WORKER["options"] = options


def _run_one(task: tuple) -> tuple[str, bool, float, float]:
    delta, mu_s, mu_t = task[:3]
    d = _WORKER["design"]
    opts = dict(_WORKER["options"])
    if len(task) > 3:     # Experiment 2: the yaw of the 3D gripper
        opts["engine_options"] = dict(opts.get("engine_options") or {}, yaw_deg=task[3])
    t0 = time.process_time()
    r = simulate(d.problem, d, offset_mm=delta, mu_s=mu_s, mu_t=mu_t, **opts)
    return r.outcome, r.settled, r.final_theta_deg, time.process_time() - t0


def pool_map(fn, tasks: Sequence, *, processes: int, progress: bool, desc: str,
             initializer=None, initargs: tuple = (), chunksize: int | None = None) -> list:
    """``[fn(t) for t in tasks]`` with a progress bar, on ``processes`` spawned workers when
    ``processes > 1`` (``fn`` must be a top-level function); order kept."""
    bar = progress_bar(progress, len(tasks), desc, unit="trial")
    out = []
    try:
        if processes <= 1:
            if initializer is not None:
                initializer(*initargs)
            for t in tasks:
                out.append(fn(t))
                if bar is not None:
                    bar.update()
        else:
            import multiprocessing as mp

            ctx = mp.get_context("spawn")
            chunk = chunksize or max(1, min(8, len(tasks) // (4 * processes)))
            with ProcessPoolExecutor(processes, mp_context=ctx, initializer=initializer,
                                     initargs=initargs) as ex:
                for res in ex.map(fn, tasks, chunksize=chunk):
                    out.append(res)
                    if bar is not None:
                        bar.update()
    finally:
        if bar is not None:
            bar.close()
    return out


def run_tasks(design: Design, tasks: Sequence[tuple[float, float, float]], *, processes: int,
              options: dict, progress: bool, desc: str = "simulating"
              ) -> list[tuple[str, bool, float, float]]:
    """Run ``(delta, mu_s, mu_t)`` trials of one design, in parallel when ``processes > 1``."""
    return pool_map(_run_one, tasks, processes=processes, progress=progress, desc=desc,
                    initializer=_init_worker, initargs=(design.to_dict(), options))


def sweep(problem: Problem, design: Design, *, offsets: Sequence[float] | None = None,
          trials: int = 50, engine: str = "pymunk", processes: int | None = 2,
          progress: bool = True, seed: int = 0, **sim_options: Any) -> SweepResult:
    """Simulate Experiment 1 (Fig. 16): ``trials`` trials at each height offset.

    Parameters
    ----------
    problem, design
    offsets : sequence of float, optional
        Offsets delta (mm); default -3 ... +3 in 0.25 mm steps.
    trials : int
        Trials per offset (the paper: 50); friction is drawn uniformly inside the bounds.
    engine : {"pymunk", "mujoco"}
    processes : int, optional
        Worker processes (default 2; None = all cores; 1 = in this process).
    progress : bool
        Show a tqdm progress bar.
    seed : int
        Seed of the friction draws.
    **sim_options
        Passed to :func:`~gripalign_opt.sim.simulate` (``tip_radius``, ``force_weights`` ...).

    Returns
    -------
    SweepResult
    """
    if not isinstance(trials, int) or trials < 1:
        raise GripAlignError(f"trials: expected a positive integer, got {trials!r}")
    if design.problem is not problem and design.problem.to_dict() != problem.to_dict():
        raise GripAlignError("design: it belongs to another problem than the one given")
    offs = default_offsets() if offsets is None else np.asarray(offsets, float)
    if offs.ndim != 1 or offs.size == 0 or not np.all(np.isfinite(offs)):
        raise GripAlignError("offsets: expected a non-empty list of finite numbers (mm)")
    procs = (os.cpu_count() or 1) if processes is None else int(processes)
    if procs < 1:
        raise GripAlignError(f"processes: expected a positive integer, got {processes!r}")
    rng = np.random.default_rng(seed)
    fr = [draw_friction(problem, rng) for _ in range(trials)]
    tasks = [(float(d), ms, mt) for d in offs for ms, mt in fr]
    opts = dict(sim_options, engine=engine)
    t0 = time.perf_counter()
    res = run_tasks(design, tasks, processes=procs, options=opts, progress=progress,
                    desc=f"sweep ({engine})")
    return _aggregate(offs, trials, res, engine, time.perf_counter() - t0, procs)


def _aggregate(values: np.ndarray, trials: int, res: list, engine: str, wall: float,
               procs: int, **extra: Any) -> SweepResult:
    """Outcome counts, settled counts, final angles and windows per swept value."""
    K = values.size
    counts = {o: np.zeros(K, int) for o in OUTCOMES}
    settled = np.zeros(K, int)
    theta = np.zeros((K, trials))
    for i, (outcome, ok, th, _) in enumerate(res):
        k, j = divmod(i, trials)
        counts[outcome][k] += 1
        settled[k] += bool(ok)
        theta[k, j] = th
    rate = counts["success"] / trials
    return SweepResult(values, trials, counts, settled, theta, simulated_window(values, rate),
                       simulated_window(values, settled / trials), engine, wall,
                       float(np.mean([r[3] for r in res])), procs, **extra)


def yaw_sweep(problem: Problem, design: Design, *, yaws_deg: Sequence[float] | None = None,
              trials: int = 50, offset_mm: float = 0.0, processes: int | None = 2,
              progress: bool = True, seed: int = 0, **sim_options: Any) -> SweepResult:
    """Simulate Experiment 2 (Figs. 17-18): success rate against gripper yaw error (deg).

    Uses the 3D MuJoCo model (``engine="mujoco3d"``): the gripper is turned by the yaw about
    the vertical, so the jaws close at that angle to the part's plane.  The result's
    ``offsets`` are the yaw angles (deg) and ``variable`` is ``"yaw_deg"``; the window is
    the range of yaws around 0 where >= 95 % of trials succeed.
    """
    if not isinstance(trials, int) or trials < 1:
        raise GripAlignError(f"trials: expected a positive integer, got {trials!r}")
    yaws = (np.arange(-20.0, 20.001, 2.5) if yaws_deg is None
            else np.asarray(yaws_deg, float))
    if yaws.ndim != 1 or yaws.size == 0 or not np.all(np.isfinite(yaws)) or np.any(
            np.abs(yaws) >= 60):
        raise GripAlignError("yaws_deg: expected finite angles below 60 degrees")
    procs = (os.cpu_count() or 1) if processes is None else int(processes)
    rng = np.random.default_rng(seed)
    fr = [draw_friction(problem, rng) for _ in range(trials)]
    tasks = [(float(offset_mm), ms, mt, float(y)) for y in yaws for ms, mt in fr]
    opts = dict(sim_options, engine="mujoco3d")
    t0 = time.perf_counter()
    res = run_tasks(design, tasks, processes=procs, options=opts, progress=progress,
                    desc="yaw sweep (mujoco3d)")
    return _aggregate(yaws, trials, res, "mujoco3d", time.perf_counter() - t0, procs,
                      variable="yaw_deg")
