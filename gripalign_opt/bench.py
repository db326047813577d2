"""Benchmarks of the exhaustive sampler (``gripalign bench``).

Everything is measured side by side in one run and printed as ratios and tables; no
test asserts a wall time.  Three parts:

1. fast against naive on the embedded ``fig11`` part at one k: the speed-up of
   ``sample_designs(..., rank=False)`` (both implementations timed the same way), the
   check that both return the same solution set, and, separately, the cost of ranking
   (``rank=True`` minus ``rank=False`` for the fast implementation).
2. The fast sampler's time (search and ranking) and peak memory at several k on
   ``fig11`` and at the largest k on ``many_vertices``; each run (rank=False, then
   rank=True) in a fresh subprocess, whose peak memory is read after the imports
   (baseline) and after the run.  The peak is VmHWM of ``/proc/self/status``;
   ``ru_maxrss`` is reported beside it, but on Linux a child inherits its parent's
   ``ru_maxrss`` across fork and exec, so it only bounds the child's own peak from above.
3. Growth with k and with n against the paper's O(n^4 k^4): fitted log-log exponents of
   the times and of the stage counts of :class:`~gripalign_opt.sampler.SamplerStats`.

Inside each timed run the sampler's search core and its call of ``certify_many`` are
timed separately by wrapping them for the duration of the run, so a reader sees which
stage dominates: ``search`` (the candidate stages: toppling pairs, accessibility, form
closure), ``certify`` (the one judge on every solution: without windows when
``rank=False``, with them when ``rank=True``) and ``other`` (sampling, sorting; designs
are built lazily).

Every timed run uses a freshly loaded part, so no cache of an earlier run carries over
(the fast search builds a rolling-bound table per part object); "warm" rows say when not.
Times are wall-clock seconds (``time.perf_counter``), memory in MB (1 MB = 1024 kB).
"""

from __future__ import annotations

import contextlib
import gc
import json
import math
import os
import resource
import subprocess
import sys
import time
from typing import Any, Iterator, Sequence, TextIO

import numpy as np

__all__ = ["main_bench"]

DEFAULT_KS = (5, 10, 20, 40)
ROLES = ("A", "A_prime", "B", "B_prime")
STAGE_KEYS = ("pairs_tested", "pairs_feasible", "B_accessible", "B_prime_accessible",
              "closure_checks", "solutions")
RANK_LIMIT_S = 300.0          # rank the big cases only when ranking is predicted under this
RANK_MEM_FRACTION = 0.5       # ... and its peak memory under this fraction of the RAM
CHILD_MEM_FRACTION = 0.8      # address-space limit of a child, to protect the machine


# --------------------------------------------------------------------------- timing helpers

class _Phases:
    """Times the sampler's search core and its ``certify_many`` call inside one run."""

    def __init__(self) -> None:
        self.t: dict[str, float] = {}

    @contextlib.contextmanager
    def patch(self) -> Iterator["_Phases"]:
        from . import sampler

        saved = {}

        def wrap(name: str, label: str) -> None:
            f = getattr(sampler, name, None)
            if not callable(f):
                return
            saved[name] = f

            def timed(*a: Any, **kw: Any) -> Any:
                t0 = time.perf_counter()
                try:
                    return f(*a, **kw)
                finally:
                    self.t[label] = self.t.get(label, 0.0) + time.perf_counter() - t0

            setattr(sampler, name, timed)

        for name in ("_fast", "_naive"):
            wrap(name, "search")
        wrap("_judge_solutions", "certify")
        try:
            yield self
        finally:
            for name, f in saved.items():
                setattr(sampler, name, f)


def _timed(problem: Any, k: int, implementation: str, rank: bool, workers: int | None = None
           ) -> tuple[Any, dict[str, float]]:
    """One call of ``sample_designs``; total time and its phases (s)."""
    from .sampler import sample_designs

    ph = _Phases()
    with ph.patch():
        t0 = time.perf_counter()
        res = sample_designs(problem, k, implementation=implementation, rank=rank,
                             progress=False, workers=workers)
        total = time.perf_counter() - t0
    t = {"total": total, "search": ph.t.get("search", math.nan),
         "certify": ph.t.get("certify", 0.0)}
    t["other"] = total - (0.0 if math.isnan(t["search"]) else t["search"]) - t["certify"]
    return res, t


def _best(runs: Sequence[tuple[Any, dict[str, float]]]) -> tuple[Any, dict[str, float]]:
    return min(runs, key=lambda r: r[1]["total"])


def tip_set(res: Any) -> set[tuple]:
    """The solutions of a sampler result as a set of tip tuples rounded to 1e-9 mm."""
    return {tuple((round(d.tips[r].x, 9), round(d.tips[r].z, 9)) for r in ROLES)
            for d in res.designs}


def _fresh(problem: Any) -> Any:
    """A new Problem equal to ``problem``: no cache of an earlier run carries over.

    The fast search keeps a rolling-bound table per Problem object (built on the first call
    with many toppling pairs); timing every run on a fresh object gives the cost of one call,
    as a user of ``gripalign design`` sees it, and keeps the runs comparable.
    """
    try:
        return type(problem).from_spec(problem.to_dict(), warn=False)
    except Exception:  # the API changed: time on the object itself
        return problem


def _maxrss_mb() -> float:
    """``ru_maxrss`` of this process (MB).

    On Linux it survives fork and exec: a child starts with its parent's peak, so it is an
    upper bound of the child's own peak (exact once the child outgrows its parent).
    """
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _hwm_mb() -> float | None:
    """Peak resident set of this process's own memory (VmHWM of /proc/self/status, MB)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except (OSError, ValueError, IndexError):
        pass
    return None


def _peaks() -> dict[str, float | None]:
    return {"maxrss_mb": _maxrss_mb(), "hwm_mb": _hwm_mb()}


def _ram_mb() -> float:
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**20
    except (ValueError, OSError, AttributeError):
        return math.inf


def _slope(x: Sequence[float], y: Sequence[float]) -> float:
    """Least-squares exponent b of y ~ a x^b (NaN with fewer than two usable points)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = (x > 0) & (y > 0) & np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 2 or np.ptp(np.log(x[ok])) == 0:
        return math.nan
    return float(np.polyfit(np.log(x[ok]), np.log(y[ok]), 1)[0])


def _f(v: Any, nd: int = 3) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if isinstance(v, float) and abs(v) >= 100:
        return f"{v:.0f}"
    if isinstance(v, float):
        return f"{v:.{nd}f}"
    return str(v)


def _table(out: TextIO, header: Sequence[str], rows: Sequence[Sequence[Any]],
           indent: str = "  ") -> None:
    cells = [[str(h) for h in header]] + [[_f(c) if not isinstance(c, str) else c for c in r]
                                          for r in rows]
    w = [max(len(r[i]) for r in cells) for i in range(len(header))]
    for j, r in enumerate(cells):
        print(indent + "  ".join(c.rjust(w[i]) if i else c.ljust(w[i])
                                 for i, c in enumerate(r)), file=out)
        if j == 0:
            print(indent + "  ".join("-" * x for x in w), file=out)


def _table_min_pairs() -> str:
    try:
        from .toppling import _TABLE_MIN_PAIRS

        return str(int(_TABLE_MIN_PAIRS))
    except Exception:
        return "some number of"


def _why_not_4(gk: dict[str, float], local: dict[str, list[float]], fig: list[dict[str, Any]],
               gn: dict[str, float], grid: tuple[int, int]) -> list[str]:
    """Explanation lines of the fitted exponents, from the measured numbers."""
    e = {key: _f(v, 1) for key, v in gk.items()}

    def top(key: str) -> str:
        v = [x for x in local.get(key, []) if x == x]
        return _f(v[-1], 1) if v else "-"

    lines = [f"why not 4: the paper's count of four-tip combinations grows as k^{e['combos']}; "
             f"the sampler tests the (A', A) pairs exhaustively (k^{e['pairs_tested']}) but forms "
             f"fixturing sets only for the feasible pairs (k^{e['pairs_feasible']}) from their "
             f"accessible B and B' (summed over those pairs: k^{e['B_accessible']}, "
             f"k^{e['B_prime_accessible']}); closure_checks ~ k^{e['closure_checks']}, "
             f"solutions ~ k^{e['solutions']}"]
    if fig:
        sh = [100 * c["stats"]["closure_checks"] / max(c["combos"], 1) for c in fig]
        rng = (f"closure checks are {min(sh):.2f}-{max(sh):.2f} % of them at k = "
               f"{fig[0]['k']}..{fig[-1]['k']}")
        if max(sh) <= 1.5 * min(sh):
            lines.append(
                f"  the pruning removes a share of the combinations that hardly depends on k "
                f"({rng}), so the counts keep the k^4 growth with a "
                f"~{100 / max(float(np.mean(sh)), 1e-9):.0f}x smaller constant: the exponent "
                "of the work is 4, the exponent of the time is not")
        else:
            lines.append(
                f"  the share of the combinations that survive the pruning changes with k "
                f"({rng}): with few points per edge the clearance and the toppling conditions "
                "reject a larger part of each edge, so counts fitted over small k grow faster "
                "than k^4 before they settle to it")
    lines.append(
        f"  time: over this range the rank=False run grows as k^{e['search s (rank=False run)']} "
        f"(local slope at the top k^{top('search s (rank=False run)')}), its search phase as "
        f"k^{e['search phase']} (top k^{top('search phase')}): at small k fixed costs dominate "
        f"(the checks run on a {grid[0]}-angle theta grid x {grid[1]} friction values, a "
        "constant factor at every k; the rolling-bound table is built once per part when >= "
        f"{_table_min_pairs()} (A', A) pairs are tested, and below that the pair conditions are evaluated without it "
        "at about the same cost); form closure is one vectorised call per feasible pair; the "
        f"per-solution work (the judge in array form, k^{e['certify phase (no windows)']}, top "
        f"k^{top('certify phase (no windows)')}; designs are built only when touched) takes "
        "over at large k, so the slope climbs towards the solution count's 4")
    lines.append(
        f"  ranking grows as k^{e['ranking s']} (top k^{top('ranking s')}): the window engine "
        "has a set-up cost of seconds and shares toppling pairs and fixturing contacts between "
        "designs, so it grows more slowly than the solution count")
    lines.append(
        f"  n: at fixed k only the visible (A, B) and invisible (B') edges multiply the "
        f"candidates, and most new combinations fail the toppling and accessibility stages; "
        f"fitted over parts of different shapes the exponents are search time "
        f"n^{_f(gn.get('search s (rank=False run)', math.nan), 1)}, closure checks "
        f"n^{_f(gn.get('closure_checks', math.nan), 1)}, solutions "
        f"n^{_f(gn.get('solutions', math.nan), 1)} (indicative only: shape matters more than n)")
    return lines


# --------------------------------------------------------------------------- the child

def _child(spec: dict[str, Any]) -> dict[str, Any]:
    """One run of the fast sampler in a fresh process: time, stage counts, peak memory."""
    lim = spec.get("as_limit_bytes")
    if lim:
        with contextlib.suppress(ValueError, OSError):
            resource.setrlimit(resource.RLIMIT_AS, (int(lim), int(lim)))
    from . import load_problem
    import importlib

    importlib.import_module(f"{__package__}.sampler")  # imported before the baseline is read

    p = load_problem(spec["part"])
    k, rank = int(spec["k"]), bool(spec["rank"])
    gc.collect()
    base = _peaks()  # after imports and loading the part: no sampler call yet
    key = "hwm_mb" if base["hwm_mb"] is not None else "maxrss_mb"
    out: dict[str, Any] = {"part": spec["part"], "n": int(p.n), "k": k, "rank": rank,
                           "rss_source": "VmHWM" if key == "hwm_mb" else "ru_maxrss",
                           "baseline": base, "baseline_mb": base[key]}
    try:
        res, t = _timed(p, k, "fast", rank, spec.get("workers"))
    except MemoryError:
        out["error"] = "out of memory (the child's address-space limit)"
        return out
    out["peaks"] = _peaks()
    out["peak_mb"] = out["peaks"][key]
    out["t"] = t
    out["stats"] = {s: int(getattr(res.stats, s)) for s in STAGE_KEYS}
    out["candidates"] = {r: int(c) for r, c in res.stats.candidates.items()}
    out["best_margin_mm"] = float(res.best.certificate.margin_mm) if res.best else None
    out["best_half_width_mm"] = (float(res.best.certificate.half_width_mm)
                                 if rank and res.best else None)
    return out


def _child_main() -> None:
    """Entry point of a child process: a JSON spec in argv[1], a JSON line on stdout."""
    spec = json.loads(sys.argv[1])
    print("@@BENCH@@" + json.dumps(_child(spec)), flush=True)


def _run_child(spec: dict[str, Any], timeout: float | None) -> dict[str, Any]:
    code = "import sys; from gripalign_opt.bench import _child_main; _child_main()"
    t0 = time.perf_counter()
    try:
        cp = subprocess.run([sys.executable, "-c", code, json.dumps(spec)], capture_output=True,
                            text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"part": spec["part"], "k": spec["k"], "error": f"timeout after {timeout:.0f} s"}
    wall = time.perf_counter() - t0
    line = next((ln for ln in cp.stdout.splitlines()[::-1] if ln.startswith("@@BENCH@@")), None)
    if cp.returncode != 0 or line is None:
        err = (cp.stderr.strip().splitlines() or ["no output"])[-1]
        return {"part": spec["part"], "k": spec["k"],
                "error": f"child exited with {cp.returncode}: {err}"}
    r = json.loads(line[len("@@BENCH@@"):])
    r["child_wall_s"] = wall
    return r


# --------------------------------------------------------------------------- the benchmark

def main_bench(*, quick: bool = False, ks: Sequence[int] = DEFAULT_KS,
               match_ks: Sequence[int] = (), out: TextIO = sys.stdout) -> dict[str, Any]:
    """Benchmark the exhaustive sampler; print a report and return its numbers.

    Parameters
    ----------
    quick : bool
        A small run (k = 3 and 5, naive at k = 5, n-growth at k = 3, one optimiser call): well
        under a minute, for tests.  With ``quick`` the default ``ks`` becomes (3, 5).
    ks : sequence of int
        Sample points per edge for the scaling runs on fig11; the largest is also run on
        many_vertices.
    match_ks : sequence of int
        More k for part 4 only: the sampler ranked on fig11 at each (a fresh subprocess,
        as in part 2), so that the speed-up at equal quality comes from this run where the
        sampler needs a large k to match the optimiser (fig11: k = 80, about 100 s and
        5 GB on 2 cores).
    out : text stream
        Where the report goes.

    Returns
    -------
    dict
        ``ratio`` (part 1), ``scaling`` (part 2, one entry per case), ``growth_k`` and
        ``growth_n`` (part 3), ``optimiser`` (part 4: its half-width and times against the
        sampler's), ``sets_match``, ``quick``, ``ks``, ``total_s``.
        Times in s, memory in MB, half-widths in mm.
    """
    from . import embedded_parts, load_problem
    from ._random import random_problem

    t_start = time.perf_counter()
    ks = tuple(sorted({int(k) for k in ks}))
    if quick and ks == DEFAULT_KS:
        ks = (3, 5)
    if not ks or min(ks) < 1:
        raise ValueError(f"ks: need whole numbers >= 1, got {ks!r}")
    match_ks = tuple(sorted({int(k) for k in match_ks} - set(ks)))
    if match_ks and min(match_ks) < 1:
        raise ValueError(f"match_ks: need whole numbers >= 1, got {match_ks!r}")
    k_ratio = 5 if quick else 10
    reps_fast = 2 if quick else 3
    k_n = 3 if quick else 8
    n_random = 0 if quick else 6
    n_reps = 1 if quick else 2
    big_part = "many_vertices"

    def say(*a: Any) -> None:
        print(*a, file=out)
        with contextlib.suppress(Exception):
            out.flush()

    say(f"gripalign bench{' (quick)' if quick else ''}: exhaustive sampler, fast vs naive, "
        "time and memory")
    say(f"python {sys.version.split()[0]}, numpy {np.__version__}, {os.cpu_count()} cores, "
        f"{_ram_mb() / 1024:.0f} GB RAM; times: wall s (perf_counter); memory: MB (1 MB = 1024 kB)")
    say("phases of a run: search = the sampler's candidate stages (toppling pairs, "
        "accessibility, form closure); certify = the judge (certify_many's array form, in "
        "blocks) on every solution (no windows when rank=False, windows when rank=True; "
        "the fast search hands it the pair and accessibility conditions it evaluated, the "
        "naive one does not); other = sampling, the ranking sort (designs are built only "
        "when touched)")

    # ------------------------------------------------------------------ 1. fast vs naive
    say("")
    say(f"1. fast vs naive on fig11 at k = {k_ratio}  (sample_designs(p, {k_ratio}, "
        "rank=False), both timed the same way)")
    fig11 = load_problem("fig11")
    for impl in ("fast", "naive"):  # first calls, off the clock
        _timed(_fresh(fig11), 3, impl, False)
    _timed(_fresh(fig11), 3, "fast", True)
    fast_runs = [_timed(_fresh(fig11), k_ratio, "fast", False) for _ in range(reps_fast)]
    res_fast, t_fast = _best(fast_runs)
    p_warm = _fresh(fig11)
    warm_runs = [_timed(p_warm, k_ratio, "fast", False) for _ in range(reps_fast + 1)][1:]
    t_warm = _best(warm_runs)[1]
    res_naive, t_naive = _timed(_fresh(fig11), k_ratio, "naive", False)
    t_naive_warm = _timed(p_warm, k_ratio, "naive", False)[1]  # reuses p_warm's table
    rank_runs = [_timed(_fresh(fig11), k_ratio, "fast", True) for _ in range(reps_fast)]
    res_rank, t_rank = _best(rank_runs)
    s_fast, s_naive, s_rank = tip_set(res_fast), tip_set(res_naive), tip_set(res_rank)
    sets_match = s_fast == s_naive and len(res_fast.designs) == len(res_naive.designs)
    say(f"  timing: every run on a freshly loaded part (no cache carried over: the cost of one "
        f"call); fast = best of {reps_fast}, naive = 1 run (it takes "
        f"{t_naive['total']:.1f} s); 'warm' = repeated calls on one part object after a first "
        "call built its cached rolling-bound table (fast: best of "
        f"{reps_fast}; naive: 1 run: its search never uses the table (it evaluates each A' "
        "height's toppling function directly), its judge reuses the table when it exists)")
    _table(out, ["run", "total s", "search s", "certify s", "other s", "solutions"],
           [["naive, 1 run", t_naive["total"], t_naive["search"], t_naive["certify"],
             t_naive["other"], len(res_naive.designs)],
            [f"fast, best of {reps_fast}", t_fast["total"], t_fast["search"], t_fast["certify"],
             t_fast["other"], len(res_fast.designs)],
            ["naive warm, 1 run", t_naive_warm["total"], t_naive_warm["search"],
             t_naive_warm["certify"], t_naive_warm["other"], len(res_naive.designs)],
            [f"fast warm, best of {reps_fast}", t_warm["total"], t_warm["search"],
             t_warm["certify"], t_warm["other"], len(warm_runs[0][0].designs)],
            [f"fast rank=True, best of {reps_fast}", t_rank["total"], t_rank["search"],
             t_rank["certify"], t_rank["other"], len(res_rank.designs)]])
    speedup = t_naive["total"] / t_fast["total"]
    speedup_search = t_naive["search"] / t_fast["search"]
    speedup_warm = t_naive_warm["total"] / t_warm["total"]
    speedup_warm_search = t_naive_warm["search"] / t_warm["search"]
    ranking_s = t_rank["total"] - t_fast["total"]
    say(f"  ratio naive/fast at k = {k_ratio} (rank=False): {speedup:.1f}x  "
        f"({t_naive['total']:.3f} s / {t_fast['total']:.3f} s; goal >= 50x: "
        f"{'met' if speedup >= 50 else 'NOT met'})")
    say("  naive = the paper's steps in plain loops: per A' height its toppling function "
        "(rolling bounds on every edge and angle, theta_T, theta_E, pushing), then each A "
        "against it; per feasible pair each B and B' by the exact accessibility test; each "
        "(B, B') by the signed minors; fast = the same stages vectorised over candidates and "
        "theta (rolling bounds from a table affine in d_A', chords once per height, wrench "
        "columns once per sample point)")
    say(f"  ratio of the search phase alone (certification excluded): {speedup_search:.1f}x; "
        f"warm (both reusing the table): {speedup_warm:.1f}x in total, "
        f"{speedup_warm_search:.1f}x for the search phase")
    say(f"  solution sets (tip tuples rounded to 1e-9 mm): naive == fast: {sets_match} "
        f"({len(s_naive)} naive, {len(s_fast)} fast); rank=True gives the same set: "
        f"{s_rank == s_fast}")
    say(f"  ranking cost (fast, rank=True minus rank=False): {ranking_s:.3f} s  "
        f"(search {t_fast['total']:.3f} s + ranking {ranking_s:.3f} s = "
        f"{t_rank['total']:.3f} s; certify with windows {t_rank['certify']:.3f} s vs without "
        f"{t_fast['certify']:.3f} s)")
    ratio = {"part": "fig11", "k": k_ratio, "naive_s": t_naive["total"],
             "fast_s": t_fast["total"], "fast_warm_s": t_warm["total"],
             "naive_warm_s": t_naive_warm["total"], "naive_warm_phases": t_naive_warm,
             "fast_repeats": reps_fast, "naive_repeats": 1, "speedup": speedup,
             "speedup_search": speedup_search, "speedup_warm": speedup_warm,
             "speedup_warm_search": speedup_warm_search,
             "naive_phases": t_naive, "fast_phases": t_fast, "fast_warm_phases": t_warm,
             "rank_true_s": t_rank["total"], "rank_true_phases": t_rank, "ranking_s": ranking_s,
             "sets_match": sets_match, "rank_set_match": s_rank == s_fast,
             "n_solutions": {"naive": len(s_naive), "fast": len(s_fast)}}
    del res_fast, res_naive, res_rank, fast_runs, warm_runs, rank_runs

    # ------------------------------------------------------------------ 2. scaling, memory
    say("")
    k_big = max(ks)
    say(f"2. fast sampler: time and peak memory, fig11 at k = {', '.join(map(str, ks))}; "
        f"{big_part} at k = {k_big}")
    from ._threads import default_workers

    n_workers = default_workers()
    say("  each run in its own fresh subprocess (1 run per case): rank=False ('search'), then "
        "rank=True; ranking = rank=True minus rank=False; baseline = peak RSS after imports and "
        f"loading the part; rank=True is tried unless its predicted peak memory exceeds "
        f"{RANK_MEM_FRACTION:.0%} of the RAM, and stopped after {RANK_LIMIT_S:.0f} s of ranking; "
        f"the search, the certificate and the ranking use the default {n_workers} worker "
        "thread(s) (the usable cores, at most 4; rankings of fewer than 40 000 solutions "
        "use one)")
    ram = _ram_mb()
    as_limit = int(ram * CHILD_MEM_FRACTION * 2**20) if math.isfinite(ram) else None
    cases = [("fig11", k) for k in ks] + [(big_part, k_big)]
    scaling: list[dict[str, Any]] = []
    mem_ratio = None
    for part, k in cases:
        base_spec = {"part": part, "k": k, "as_limit_bytes": as_limit}
        s0 = _run_child({**base_spec, "rank": False}, timeout=3600)
        if "error" in s0:
            say(f"  {part} k={k}: rank=False: {s0['error']}")
            scaling.append(s0)
            continue
        r = {"part": part, "n": s0["n"], "k": k, "rss_source": s0["rss_source"],
             "baseline": s0["baseline"], "baseline_mb": s0["baseline_mb"],
             "search_peaks": s0["peaks"], "peak_search_mb": s0["peak_mb"], "t_search": s0["t"],
             "stats": s0["stats"], "candidates": s0["candidates"],
             "best_margin_mm": s0["best_margin_mm"], "search_child_wall_s": s0["child_wall_s"]}
        inc_s = r["peak_search_mb"] - r["baseline_mb"]
        reason = ""
        if mem_ratio is not None:
            r["rank_predicted_mb"] = pred = r["baseline_mb"] + inc_s * mem_ratio
            if pred > ram * RANK_MEM_FRACTION:
                reason = (f"rank=True not tried: predicted peak {pred / 1024:.1f} GB (rank=False "
                          f"peak increment x {mem_ratio:.2f}, the ratio measured on fig11) > "
                          f"{RANK_MEM_FRACTION:.0%} of the RAM")
        if not reason:
            limit = RANK_LIMIT_S + r["t_search"]["total"] + 30.0
            s1 = _run_child({**base_spec, "rank": True}, timeout=limit)
            if "error" in s1:
                reason = (f"rank=True stopped: {s1['error']}"
                          + (f" (ranking > {RANK_LIMIT_S:.0f} s)" if "timeout" in s1["error"] else ""))
            else:
                r.update({"rank_peaks": s1["peaks"], "peak_rank_mb": s1["peak_mb"],
                          "rank_baseline_mb": s1["baseline_mb"], "t_rank": s1["t"],
                          "best_half_width_mm": s1["best_half_width_mm"],
                          "rank_child_wall_s": s1["child_wall_s"],
                          "rank_same_count": s1["stats"]["solutions"] == r["stats"]["solutions"]})
                inc_r = r["peak_rank_mb"] - r["rank_baseline_mb"]
                if part == "fig11" and inc_s > 200:  # a ratio of small increments is noise
                    mem_ratio = max(mem_ratio or 0.0, inc_r / inc_s)
        r["ranked"] = not reason
        r["rank_skipped"] = reason
        r["ranking_s"] = (r["t_rank"]["total"] - r["t_search"]["total"]) if r["ranked"] else None
        r["total_s"] = r["t_rank"]["total"] if r["ranked"] else r["t_search"]["total"]
        scaling.append(r)
    ok = [r for r in scaling if "error" not in r]
    _table(out, ["part", "n", "k", "search s", "(search", "certify", "other)", "ranking s",
                 "rank=True s", "solutions", "best half-width mm"],
           [[r["part"], r["n"], r["k"], r["t_search"]["total"], r["t_search"]["search"],
             r["t_search"]["certify"], r["t_search"]["other"],
             r["ranking_s"] if r["ranked"] else "skipped",
             r["t_rank"]["total"] if r["ranked"] else "skipped", r["stats"]["solutions"],
             r.get("best_half_width_mm") if r["ranked"] else "n/a (rank=False)"]
            for r in ok])
    say("  ('search s' is the rank=False run: its search, certify (no windows) and other "
        "phases in brackets)")
    src = ok[0]["rss_source"] if ok else "VmHWM"
    say(f"  memory (MB): peak RSS = {src} of the child (its own high-water mark); increment = "
        "peak minus the baseline after imports; ru_maxrss shown as read at the end of the "
        "child, but on Linux it carries the parent's peak across fork/exec (parent now "
        f"{_maxrss_mb():.0f} MB), so it is only an upper bound until the child outgrows the parent")
    _table(out, ["part", "k", "baseline", "peak search", "peak rank", "incr. search",
                 "incr. rank", "ru_maxrss search", "ru_maxrss rank"],
           [[r["part"], r["k"], r["baseline_mb"], r["peak_search_mb"],
             r["peak_rank_mb"] if r["ranked"] else "skipped",
             r["peak_search_mb"] - r["baseline_mb"],
             (r["peak_rank_mb"] - r["rank_baseline_mb"]) if r["ranked"] else "skipped",
             r["search_peaks"]["maxrss_mb"],
             r["rank_peaks"]["maxrss_mb"] if r["ranked"] else "skipped"]
            for r in ok])
    for r in ok:
        if not r["ranked"]:
            say(f"  {r['part']} k={r['k']}: rank=False only: {r['rank_skipped']}")
    big = next((r for r in ok if r["part"] == big_part), None)
    if big is not None:
        peak = max(big["peak_search_mb"], big["peak_rank_mb"] if big["ranked"] else 0.0)
        what = "rank=True" if big["ranked"] else "rank=False"
        say(f"  goal on {big_part} at k = {big['k']} ({what}): time {big['total_s']:.1f} s "
            f"(< 30 s: {'met' if big['total_s'] < 30 else 'NOT met'}), peak RSS "
            f"{peak / 1024:.2f} GB (< 2 GB: {'met' if peak < 2048 else 'NOT met'})")
        ph = dict(big["t_search"])
        parts = {"search": ph["search"], "certify (no windows)": ph["certify"],
                 "other (sort)": ph["other"]}
        if big["ranked"]:
            parts["ranking"] = big["ranking_s"]
        dom = max(parts, key=lambda kk: parts[kk] if parts[kk] == parts[kk] else -1)
        say(f"  dominant phase there: {dom} ({parts[dom]:.1f} s of "
            f"{sum(v for v in parts.values() if v == v):.1f} s)")
        if big["ranked"] and n_workers > 1:
            # the same run ranked in one thread: what the threads buy on this machine
            s1 = _run_child({"part": big_part, "k": big["k"], "as_limit_bytes": as_limit,
                             "rank": True, "workers": 1},
                            timeout=RANK_LIMIT_S + big["t_search"]["total"] + 30.0)
            if "error" in s1:
                say(f"  rank=True in one thread: {s1['error']}")
            else:
                big["t_rank_one_thread"] = s1["t"]["total"]
                big["peak_rank_one_thread_mb"] = s1["peak_mb"]
                say(f"  the same rank=True run in one thread: {s1['t']['total']:.1f} s, peak "
                    f"RSS {s1['peak_mb'] / 1024:.2f} GB (in {n_workers} threads: "
                    f"{big['total_s']:.1f} s, {s1['t']['total'] / big['total_s']:.2f}x faster)")

    # ------------------------------------------------------------------ 3. growth
    say("")
    say("3. growth against the paper's O(n^4 k^4)")
    fig = [r for r in ok if r["part"] == "fig11"]
    say("  stage counts on fig11 (res.stats); 'combos' = all four-tip combinations "
        "|A'||A||B||B'| (the paper's count, ~ k^4), 'checked' = closure_checks / combos:")
    for r in fig:
        r["combos"] = math.prod(r["candidates"].values())
    _table(out, ["k"] + list(STAGE_KEYS) + ["combos", "checked", "n^4 k^4"],
           [[r["k"]] + [r["stats"][s] for s in STAGE_KEYS]
            + [r["combos"], f"{100 * r['stats']['closure_checks'] / max(r['combos'], 1):.2f} %",
               r["n"] ** 4 * r["k"] ** 4] for r in fig])
    kk = [r["k"] for r in fig]
    series = {"search s (rank=False run)": [r["t_search"]["total"] for r in fig],
              "  search phase": [r["t_search"]["search"] for r in fig],
              "  certify phase (no windows)": [r["t_search"]["certify"] for r in fig],
              "ranking s": [r["ranking_s"] if r["ranked"] else math.nan for r in fig]}
    series.update({s: [r["stats"][s] for r in fig] for s in STAGE_KEYS})
    series["combos"] = [r["combos"] for r in fig]
    growth_k = {name.strip(): _slope(kk, v) for name, v in series.items()}
    local = {name.strip(): [_slope(kk[i:i + 2], v[i:i + 2]) for i in range(len(kk) - 1)]
             for name, v in series.items()}
    say(f"  exponents vs k on fig11 (log-log least squares over k = {', '.join(map(str, kk))}; "
        "local slopes between consecutive k):")
    _table(out, ["quantity", "exponent", "local slopes"],
           [[name, growth_k[name.strip()],
             " ".join(_f(s, 2) for s in local[name.strip()])] for name in series])

    # n-growth: embedded parts and random parts at a fixed k
    say(f"  growth with n at k = {k_n}: the embedded parts"
        + (f" and {n_random} random parts (random_problem, seed 0, n_max=12)" if n_random else "")
        + f"; fast, rank=False, best of {n_reps} run(s) on fresh part objects")
    probs = [(name, load_problem(name)) for name in embedded_parts()]
    rng = np.random.default_rng(0)
    for i in range(n_random):
        with contextlib.suppress(RuntimeError):
            probs.append((f"random #{i}", random_problem(rng, n_max=12)))
    rows_n = []
    for name, p in probs:
        runs = [_timed(_fresh(p), k_n, "fast", False) for _ in range(n_reps)]
        res, t = _best(runs)
        rows_n.append({"part": name, "n": int(p.n), "k": k_n, "t": t,
                       "stats": {s: int(getattr(res.stats, s)) for s in STAGE_KEYS}})
        del runs, res
    rows_n.sort(key=lambda r: (r["n"], r["part"]))
    _table(out, ["part", "n", "search s", "search phase", "certify phase"] + list(STAGE_KEYS),
           [[r["part"], r["n"], r["t"]["total"], r["t"]["search"], r["t"]["certify"]]
            + [r["stats"][s] for s in STAGE_KEYS] for r in rows_n])
    nn = [r["n"] for r in rows_n]
    growth_n = {"search s (rank=False run)": _slope(nn, [r["t"]["total"] for r in rows_n]),
                "search phase": _slope(nn, [r["t"]["search"] for r in rows_n]),
                "pairs_tested": _slope(nn, [r["stats"]["pairs_tested"] for r in rows_n]),
                "closure_checks": _slope(nn, [r["stats"]["closure_checks"] for r in rows_n]),
                "solutions": _slope(nn, [r["stats"]["solutions"] for r in rows_n])}
    say(f"  exponents vs n (k = {k_n}, n = {min(nn)}..{max(nn)}; different shapes, so only "
        "indicative): " + ", ".join(f"{kq} {_f(v, 2)}" for kq, v in growth_n.items()))
    gk = growth_k
    try:
        from .certificate import DEFAULT_RESOLUTION_DEG
        from .offset import theta_grid

        grid = (int(theta_grid(fig11.theta_d, DEFAULT_RESOLUTION_DEG).size),
                int(fig11.friction.grid().shape[0]))
    except Exception:
        grid = (0, 0)
    why = _why_not_4(gk, local, fig, growth_n, grid)
    growth_k["explanation"] = why
    for line in why:
        say("  " + line)
    # ------------------------------------------------------------------ 4. optimiser
    say("")
    say("4. the optimiser against the sampler on fig11 (optimize_design; one certificate judges "
        "both; sampler times = its rank=True runs of part 2)")
    from .optimize import optimize_design

    p_cold = _fresh(fig11)
    t0 = time.perf_counter()
    r_cold = optimize_design(p_cold)
    t_cold = time.perf_counter() - t0
    warm = []
    r_warm = r_cold
    for _ in range(0 if quick else 3):  # quick: the first call stands for the repeats too
        t0 = time.perf_counter()
        r_warm = optimize_design(p_cold)
        warm.append(time.perf_counter() - t0)
    t_opt = min(warm) if warm else t_cold
    hw = r_cold.half_width_mm if r_cold.success else 0.0
    st = r_warm.stats
    rep = (f"repeat calls best of {len(warm)} {t_opt:.2f} s" if warm else
           "no repeat calls (quick: 'repeat' below is the first call)")
    say(f"  optimiser: half-width {hw:.3f} mm, window {r_cold.offset_window_mm}; first call "
        f"{t_cold:.2f} s (builds the NLP for the part, {r_cold.stats.build_s:.2f} s of it), "
        f"{rep} (NLP {st.nlp_s:.2f} s, closure LP "
        f"{st.lp_s:.2f} s, certificate {st.certify_s:.2f} s, polish {st.polish_s:.2f} s, "
        f"second start {st.seed_s:.2f} s beside them, {st.seed_wait_s:.2f} s waited for; "
        f"{st.starts} starts; returned: {st.start}'s)")
    ranked = [(r["k"], r.get("best_half_width_mm") or 0.0, r["t_rank"]["total"])
              for r in scaling if r.get("part") == "fig11" and r.get("ranked")]
    for k in match_ks:
        m = _run_child({"part": "fig11", "k": k, "rank": True, "as_limit_bytes": as_limit},
                       timeout=3600)
        if "error" in m:
            say(f"  fig11 k={k} (rank=True, for equal quality): {m['error']}")
            continue
        ranked.append((k, m["best_half_width_mm"] or 0.0, m["t"]["total"]))
        say(f"  fig11 k={k} (rank=True, for equal quality): {m['stats']['solutions']} "
            f"solutions, peak RSS {m['peak_mb'] / 1024:.1f} GB")
    rows_o = []
    equal = None
    for k, hs, ts in sorted(ranked):
        rows_o.append([k, hs, ts, hw / hs if hs else "-", ts / t_opt, ts / t_cold])
        if equal is None and hs >= hw - 1e-9:
            equal = (k, ts)
    _table(out, ["sampler k", "best half-width mm", "time s", "optimised / sampled width",
                 "time / optimiser (repeat)", "time / optimiser (first)"], rows_o)
    if equal is not None:
        say(f"  equal quality: the sampler first reaches the optimiser's half-width at k = "
            f"{equal[0]} (of the k run here): {equal[1] / t_opt:.0f}x the optimiser's repeat "
            f"time, {equal[1] / t_cold:.0f}x its first call")
    elif rows_o:
        say(f"  equal quality: the sampler does not reach the optimiser's half-width up to k = "
            f"{rows_o[-1][0]}; the speed-up at equal quality is then more than "
            f"{rows_o[-1][2] / t_opt:.0f}x (repeat calls) / {rows_o[-1][2] / t_cold:.0f}x "
            "(first call)")
    opt_out = {"half_width_mm": hw, "first_s": t_cold, "repeat_s": t_opt, "rows": rows_o,
               "equal_k": None if equal is None else equal[0]}
    total = time.perf_counter() - t_start
    say("")
    say(f"total benchmark time: {total:.1f} s")
    return {"quick": quick, "ks": list(ks), "match_ks": list(match_ks), "ratio": ratio,
            "sets_match": sets_match, "scaling": scaling,
            "growth_k": {"ks": kk, "exponents": growth_k, "local": local},
            "growth_n": {"k": k_n, "rows": rows_n, "exponents": growth_n},
            "optimiser": opt_out, "total_s": total}
