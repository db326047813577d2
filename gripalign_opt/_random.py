"""Random parts and designs for property tests and benchmarks (private)."""

from __future__ import annotations

import math

import numpy as np

from .design import Design
from .errors import GripAlignError
from .geometry import rotated_vertices, visible_edges
from .problem import Problem


def _centroid(v: np.ndarray) -> np.ndarray:
    x, z = v[:, 0], v[:, 1]
    xn, zn = np.roll(x, -1), np.roll(z, -1)
    cr = x * zn - xn * z
    a = cr.sum() / 2
    return np.array([((x + xn) * cr).sum(), ((z + zn) * cr).sum()]) / (6 * a)


def random_problem(rng: np.random.Generator, *, n_max: int = 8, fig11_like: bool = True,
                   max_tries: int = 1000) -> Problem:
    """A random convex part with a stable resting edge and ``theta_d < theta_C``.

    ``fig11_like`` draws the upper vertices so that the left edge leans left and the COM
    sits fairly high, like the paper's example: such parts often admit designs.
    """
    for _ in range(max_tries):
        k = int(rng.integers(3, n_max))
        base = rng.uniform(30, 70)
        if fig11_like:
            ang = np.sort(rng.uniform(0.15, 0.95 * np.pi, k))[::-1]
            r = rng.uniform(0.6, 1.4, k) * base
            c = np.array([base * rng.uniform(0.25, 0.6), base * rng.uniform(0.3, 0.8)])
            up = c + np.c_[r * np.cos(ang), r * np.sin(ang) * rng.uniform(0.6, 1.3)]
        else:
            up = np.c_[rng.uniform(-0.8, 1.8, k) * base, rng.uniform(0.2, 2.0, k) * base]
        pts = np.vstack([[0.0, 0.0], [base, 0.0], up[up[:, 1] > 1.0]])
        try:
            from scipy.spatial import ConvexHull

            hull = ConvexHull(pts)
        except Exception:  # degenerate draw
            continue
        if 0 not in hull.vertices or 1 not in hull.vertices:
            continue
        v = pts[hull.vertices]
        com = _centroid(v) + rng.normal(0, 0.03 * base, 2)
        spec = {"vertices": v.tolist(), "com": com.tolist(), "theta_d_deg": 1.0,
                "alpha_s_max_deg": float(rng.uniform(3, 20)),
                "alpha_t_deg": sorted(float(a) for a in rng.uniform(0, 10, 2)),
                "clearance": float(rng.uniform(0.2, 1.5))}
        j = [i for i in range(len(v)) if np.allclose(v[i], [0, 0])][0]
        spec["resting_edge"] = j + 1
        try:
            p = Problem.from_spec(spec, warn=False)
        except GripAlignError:
            continue
        top = min(p.theta_C, p.theta_l) * 0.9
        if top < math.radians(3):
            continue
        spec["theta_d_deg"] = math.degrees(rng.uniform(0.3, 1.0) * top)
        try:
            return Problem.from_spec(spec, warn=False)
        except GripAlignError:
            continue
    raise RuntimeError("random_problem: no valid part drawn")


def random_design(problem: Problem, rng: np.random.Generator) -> Design:
    """Random contacts at theta_d on edges of the right kind (A' on e_n), eps-clear."""
    td = problem.theta_d
    V = rotated_vertices(problem, td)[0]
    vis = visible_edges(problem, td)[0]
    eps = problem.clearance
    L = problem.lengths

    def point(e: int) -> tuple[float, float]:
        w = rng.uniform(eps, L[e] - eps)
        d = (np.roll(V, -1, axis=0)[e] - V[e]) / L[e]
        q = V[e] + w * d
        return float(q[0]), float(q[1])

    right = [i for i in range(problem.n) if vis[i]]
    left = [i for i in range(problem.n) if not vis[i]]
    pts = {"A": point(int(rng.choice(right))), "B": point(int(rng.choice(right))),
           "A_prime": point(problem.n - 1), "B_prime": point(int(rng.choice(left)))}
    return Design.from_points(problem, pts, method="random")


def random_part_race(seed: int, i: int, *, k: int = 6, cap_mm: float | None = None,
                     scale: float = 1.0) -> tuple[int, bool, float, bool, float, str]:
    """Part ``i`` of the sequence ``random_problem(default_rng(seed))``, scaled by ``scale``:
    the sampler at ``k`` against the optimiser.  Returns (i, sampler found, its best
    half-width, optimiser found, its half-width, its message), in mm of the scaled part.

    With ``cap_mm`` the half-widths are min(half-width, cap_mm): every sampled window is
    scanned up to the cap, and the optimiser is asked for the sampler's best half-width
    (``target_mm``), where the race is decided; the design it returns is certified in full
    all the same.  A window of many mm costs a long scan and says nothing more about the
    race.  A top-level function, for process pools.
    """
    from .offset import LATTICE_MM, _engine_arrays
    from .optimize import optimize_design
    from .sampler import sample_designs

    rng = np.random.default_rng(seed)
    for _ in range(i + 1):
        p = random_problem(rng)
    if scale != 1.0:
        p = p.scaled(scale)
    s = sample_designs(p, k, rank=cap_mm is None, progress=False)
    if cap_mm is None:
        o = optimize_design(p)
        s_hw = s.best.certificate.half_width_mm if s.success else 0.0
        return (i, s.success, s_hw, o.success, o.half_width_mm, o.message)
    s_hw = 0.0
    if s.success:   # only the best half-width: the argmax scan, on the sampler's arrays
        s_hw = float(np.max(_engine_arrays(p, *s.designs.arrays()).half_widths(cap_mm,
                                                                                top=True)))
    o = optimize_design(p, target_mm=max(s_hw, LATTICE_MM))
    return (i, s.success, s_hw, o.success, min(o.half_width_mm, cap_mm), o.message)
