"""Engine-neutral scene: part mass properties, tip placement, geometric contact state.

Everything here is plain numpy in the canonical frame at theta = 0 (P at the origin, the
table at z = 0), mm.  The engines build their worlds from a :class:`Scene` and report poses;
outcomes are judged here, from geometry, never from an engine's contact list.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..design import ROLES, Design
from ..errors import GripAlignError
from ..geometry import rotated_vertices
from ..problem import Problem

G_MM_S2 = 9810.0  # gravity, mm/s^2

#: Which jaw carries each tip: +1 the right jaw (moves left), -1 the left jaw.
JAW_OF = {"A": 1, "B": 1, "A_prime": -1, "B_prime": -1}


def polygon_mass_properties(vertices: np.ndarray, thickness: float, density: float
                            ) -> tuple[float, np.ndarray, float]:
    """Mass (g), centroid (mm) and polar moment about the centroid (g mm^2) of a plate."""
    x, z = vertices[:, 0], vertices[:, 1]
    xn, zn = np.roll(x, -1), np.roll(z, -1)
    cr = x * zn - xn * z
    area = cr.sum() / 2.0
    c = np.array([((x + xn) * cr).sum(), ((z + zn) * cr).sum()]) / (6.0 * area)
    # second moments about the origin, then moved to the centroid
    ixx = ((z * z + z * zn + zn * zn) * cr).sum() / 12.0
    izz = ((x * x + x * xn + xn * xn) * cr).sum() / 12.0
    j0 = ixx + izz
    jc = j0 - area * float(c @ c)
    m = density * thickness * area
    return float(m), c, float(density * thickness * jc)


def _outward_normal(V: np.ndarray, edge0: int) -> np.ndarray:
    e = V[(edge0 + 1) % len(V)] - V[edge0]
    e = e / np.hypot(*e)
    return np.array([e[1], -e[0]])


def _minkowski_hull(V: np.ndarray, r: float, n_arc: int = 96) -> np.ndarray:
    from scipy.spatial import ConvexHull

    if r <= 0:
        return V
    a = np.linspace(0, 2 * np.pi, n_arc, endpoint=False)
    pts = (V[:, None, :] + r * np.stack([np.cos(a), np.sin(a)], -1)[None]).reshape(-1, 2)
    return pts[ConvexHull(pts).vertices]


def _chord_ends(H: np.ndarray, z: float) -> tuple[float, float] | None:
    """Leftmost and rightmost x of the convex polygon H at height z, or None."""
    xs = []
    Hn = np.roll(H, -1, axis=0)
    for a, b in zip(H, Hn):
        if (a[1] - z) * (b[1] - z) <= 0 and a[1] != b[1]:
            t = (z - a[1]) / (b[1] - a[1])
            xs.append(a[0] + t * (b[0] - a[0]))
    if not xs:
        return None
    return min(xs), max(xs)


@dataclass(frozen=True, eq=False)
class Jaw:
    """A rigid jaw: tip centres relative to the jaw's reference point (mm); ``side`` +1 right."""

    side: int
    roles: tuple[str, ...]
    offsets: np.ndarray     # (k, 2): tip centre = (x_ref + dx, dz)
    x0: float               # start position of the reference point


@dataclass(frozen=True, eq=False)
class Scene:
    """Everything an engine needs for one trial (mm, g, s).

    Attributes
    ----------
    vertices : ndarray (n, 2)
        The part at its start pose (canonical frame, theta = 0), mm.
    com : ndarray (2,)
    mass : float
        g.
    moment : float
        About the COM, g mm^2.
    mu_s, mu_t : float
        Part-table and part-tip friction coefficients.
    tip_radius : float
        mm.
    jaws : tuple of Jaw
    force : float
        Jaw drive force, g mm/s^2 (each jaw).
    speed : float
        Free closing speed of each jaw, mm/s.
    """

    vertices: np.ndarray
    com: np.ndarray
    mass: float
    moment: float
    mu_s: float
    mu_t: float
    tip_radius: float
    jaws: tuple[Jaw, ...]
    force: float
    speed: float
    extras: dict = field(default_factory=dict)


def place_tips(problem: Problem, design: Design, offset_mm: float, tip_radius: float
               ) -> dict[str, np.ndarray]:
    """Tip centres (mm) in the theta_d frame shifted by ``offset_mm`` in height.

    Each centre sits ``tip_radius`` off the design's contact point along the outward normal
    of its edge, so that at theta_d with delta = 0 the round tips touch exactly at the
    design's points (the model's point tips).
    """
    V = rotated_vertices(problem, problem.theta_d)[0]
    out = {}
    for r in ROLES:
        c = design.tips[r]
        n = _outward_normal(V, c.edge - 1)
        out[r] = np.array([c.x, c.z + offset_mm]) + tip_radius * n
    return out


def build_scene(problem: Problem, design: Design, *, offset_mm: float, mu_s: float, mu_t: float,
                tip_radius: float = 0.5, thickness: float = 10.0, density: float = 2.7e-3,
                force_weights: float = 10.0, speed: float = 10.0, gap_left: float = 0.5,
                gap_right: float = 3.0) -> Scene:
    """The scene of one trial: part at rest at theta = 0, jaws open by the given gaps (mm).

    The left jaw starts ``gap_left`` from its first contact and the right jaw ``gap_right``
    from its own, so that A' meets the part first and pushes it toward A (the paper's
    assumption, formulations/pushing_phase.md).
    """
    for name, v in (("tip_radius", tip_radius), ("thickness", thickness), ("density", density),
                    ("force_weights", force_weights), ("speed", speed)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise GripAlignError(f"{name}: expected a positive number, got {v!r}")
    for name, v in (("mu_s", mu_s), ("mu_t", mu_t)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
            raise GripAlignError(f"{name}: expected a friction coefficient >= 0, got {v!r}")
    V = np.asarray(problem.vertices, float)
    m, _, jc = polygon_mass_properties(V, thickness, density)
    cen = polygon_mass_properties(V, 1.0, 1.0)[1]
    com = np.asarray(problem.com, float)
    moment = jc + m * float((cen - com) @ (cen - com))
    tips = place_tips(problem, design, offset_mm, tip_radius)
    H = _minkowski_hull(V, tip_radius)
    jaws = []
    for side, roles in ((1, ("A", "B")), (-1, ("A_prime", "B_prime"))):
        ref = tips[roles[0]]
        offs = np.array([[tips[r][0] - ref[0], tips[r][1]] for r in roles])
        hits = []
        for dx, z in offs:
            ends = _chord_ends(H, z)
            if ends is not None:
                hits.append((ends[1] if side > 0 else ends[0]) - dx)
        gap = gap_right if side > 0 else gap_left
        if hits:
            x0 = max(hits) + gap if side > 0 else min(hits) - gap
        else:  # no tip of this jaw meets the part at theta = 0: start clear of it
            x0 = (H[:, 0].max() - offs[:, 0].min() + gap if side > 0
                  else H[:, 0].min() - offs[:, 0].max() - gap)
        jaws.append(Jaw(side, roles, offs, float(x0)))
    return Scene(V, com, m, moment, float(mu_s), float(mu_t), float(tip_radius), tuple(jaws),
                 float(force_weights * m * G_MM_S2), float(speed))


# ---------------------------------------------------------------- geometry of a pose
def part_vertices(scene: Scene, pos: np.ndarray, angle: float) -> np.ndarray:
    """World vertices of the part whose COM is at ``pos`` turned by ``angle`` (rad)."""
    c, s = math.cos(angle), math.sin(angle)
    R = np.array([[c, -s], [s, c]])
    return (scene.vertices - scene.com) @ R.T + pos


def point_polygon_distance(p: np.ndarray, V: np.ndarray) -> float:
    """Signed distance (mm) from p to the convex CCW polygon V: negative inside."""
    Vn = np.roll(V, -1, axis=0)
    e = Vn - V
    L = np.hypot(e[:, 0], e[:, 1])
    s = np.clip(np.einsum("ij,ij->i", p - V, e) / L ** 2, 0, 1)
    q = V + s[:, None] * e
    d = float(np.hypot(*(p - q).T).min())
    inside = np.all(e[:, 0] * (p[1] - V[:, 1]) - e[:, 1] * (p[0] - V[:, 0]) >= 0)
    return -d if inside else d


def tip_gaps(scene: Scene, pos: np.ndarray, angle: float, jaw_x: dict[int, float],
             lift: float = 0.0) -> dict[str, float]:
    """Gap (mm) between each round tip and the part, by role (<= ~0 means contact)."""
    W = part_vertices(scene, pos, angle)
    out = {}
    for jaw in scene.jaws:
        for r, (dx, z) in zip(jaw.roles, jaw.offsets):
            c = np.array([jaw_x[jaw.side] + dx, z + lift])
            out[r] = point_polygon_distance(c, W) - scene.tip_radius
    return out
