"""Part and problem: validation, canonical frame, mirror image, file I/O.

A *problem* is a convex part (the convex projection of an extruded polygon in the
vertical plane), its centre of mass, the desired rotation ``theta_d``, friction bounds,
the vertex clearance ``epsilon`` and the orientation tolerance.  Everything downstream
works in the paper's canonical frame: origin at the pivot vertex P (left end of the
resting edge), X along the table, Z up, vertices counter-clockwise from ``v1 = P`` and
the part turning counter-clockwise about P.  A clockwise task is solved on the mirror
image; :class:`FrameTransform` maps canonical points back to the user's frame.

Units at the interface: millimetres and degrees.  Attributes ending in ``_deg`` are
degrees; all other angles are radians.
"""

from __future__ import annotations

import json
import math
import tomllib
import warnings
from dataclasses import dataclass, field, replace
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .errors import GripAlignError

__all__ = [
    "Friction",
    "FrameTransform",
    "Problem",
    "load_problem",
    "embedded_parts",
    "PAPER_ALPHA_S_MAX_DEG",
    "PAPER_ALPHA_T_DEG",
]

#: Friction bounds of the paper's Sec. VIII, used when a part file gives none.
PAPER_ALPHA_S_MAX_DEG = 10.0
PAPER_ALPHA_T_DEG = (0.0, 5.0)

_FIELDS = {
    "name",
    "vertices",
    "com",
    "resting_edge",
    "theta_d_deg",
    "direction",
    "alpha_s_max_deg",
    "alpha_t_deg",
    "mu_s_max",
    "mu_t",
    "clearance",
    "orientation_tolerance_deg",
    "jaw_force_weights",
    "notes",
}


def _err(field_name: str, what: str) -> GripAlignError:
    return GripAlignError(f"{field_name}: {what}")


def _finite_number(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise _err(name, f"expected a number, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise _err(name, f"must be finite, got {x}")
    return x


def _point(value: Any, name: str) -> np.ndarray:
    if not isinstance(value, (list, tuple, np.ndarray)) or len(value) != 2:
        raise _err(name, f"expected a point [x, z], got {value!r}")
    return np.array([_finite_number(v, name) for v in value])


@dataclass(frozen=True)
class Friction:
    """Bounds on the friction coefficients.

    The part-table coefficient ``mu_s`` may be anything in ``[0, mu_s_max]``; the
    part-tip coefficient ``mu_t`` anything in ``[mu_t_min, mu_t_max]`` (one tip material,
    so all four tips share one value).

    Examples
    --------
    >>> f = Friction.from_angles(10.0, (0.0, 5.0))
    >>> round(f.mu_s_max, 4), round(f.mu_t_max, 4)
    (0.1763, 0.0875)
    """

    mu_s_max: float
    mu_t_min: float
    mu_t_max: float

    def __post_init__(self) -> None:
        for name in ("mu_s_max", "mu_t_min", "mu_t_max"):
            v = getattr(self, name)
            if not math.isfinite(v) or v < 0:
                raise _err(name, f"must be a finite number >= 0, got {v}")
        if self.mu_t_min > self.mu_t_max:
            raise _err("mu_t", f"inverted bounds [{self.mu_t_min}, {self.mu_t_max}]")

    @classmethod
    def from_angles(cls, alpha_s_max_deg: float, alpha_t_deg: tuple[float, float]) -> "Friction":
        """Build from friction-cone half-angles in degrees."""
        for name, v in (("alpha_s_max_deg", alpha_s_max_deg), ("alpha_t_deg", alpha_t_deg[0]),
                        ("alpha_t_deg", alpha_t_deg[1])):
            if not 0.0 <= v < 90.0:
                raise _err(name, f"cone half-angle must be in [0, 90) degrees, got {v}")
        if alpha_t_deg[0] > alpha_t_deg[1]:
            raise _err("alpha_t_deg", f"inverted bounds [{alpha_t_deg[0]}, {alpha_t_deg[1]}]")
        t = math.tan
        return cls(t(math.radians(alpha_s_max_deg)), t(math.radians(alpha_t_deg[0])),
                   t(math.radians(alpha_t_deg[1])))

    @property
    def alpha_s_max(self) -> float:
        """Largest part-table cone half-angle (rad)."""
        return math.atan(self.mu_s_max)

    @property
    def alpha_t(self) -> tuple[float, float]:
        """Part-tip cone half-angle bounds (rad)."""
        return math.atan(self.mu_t_min), math.atan(self.mu_t_max)

    def grid(self, n: int = 5) -> np.ndarray:
        """Friction values ``(mu_s, mu_t)`` covering the box, corners included.

        Returns an array of shape ``(m, 2)``; values are equally spaced in cone angle.
        A degenerate bound (min == max) contributes one value.
        """
        n = max(int(n), 2)
        a_s = np.unique(np.linspace(0.0, self.alpha_s_max, n))
        lo, hi = self.alpha_t
        a_t = np.unique(np.linspace(lo, hi, n))
        S, T = np.meshgrid(np.tan(a_s), np.tan(a_t), indexing="ij")
        return np.column_stack([S.ravel(), T.ravel()])

    def corners(self) -> np.ndarray:
        """The (up to four) corners of the friction box, shape ``(m, 2)``."""
        return np.unique(np.array([[s, t] for s in (0.0, self.mu_s_max)
                                   for t in (self.mu_t_min, self.mu_t_max)]), axis=0)


@dataclass(frozen=True, eq=False)
class FrameTransform:
    """Affine map from canonical to user coordinates: ``p_user = A @ p + b``.

    ``A`` is orthogonal; ``det(A) = -1`` for a clockwise task (mirror image).
    """

    A: np.ndarray
    b: np.ndarray

    def to_user(self, points: np.ndarray) -> np.ndarray:
        """Canonical (mm) -> user frame (mm); accepts shape ``(2,)`` or ``(m, 2)``."""
        p = np.asarray(points, dtype=float)
        return p @ self.A.T + self.b

    def to_canonical(self, points: np.ndarray) -> np.ndarray:
        """User frame (mm) -> canonical (mm)."""
        p = np.asarray(points, dtype=float)
        return (p - self.b) @ self.A  # A orthogonal: inverse is A.T

    @property
    def mirrored(self) -> bool:
        return bool(np.linalg.det(self.A) < 0)


@dataclass(frozen=True, eq=False)
class Problem:
    """A validated alignment task in the canonical frame.

    Build it with :meth:`from_spec` (a mapping with the part-file fields) or
    :func:`load_problem`; the constructor is for already-canonical data.

    Attributes
    ----------
    name : str
    vertices : ndarray, shape (n, 2)
        Canonical vertices (mm), counter-clockwise, ``vertices[0] = P = (0, 0)``,
        ``vertices[1] = (x_2, 0)``.
    com : ndarray, shape (2,)
        Centre of mass (mm), canonical.
    theta_d : float
        Desired rotation (rad), counter-clockwise about P.
    friction : Friction
    clearance : float
        Vertex clearance radius epsilon (mm): contacts at theta_d stay this far from the
        ends of their edges.
    orientation_tolerance : float
        How far the final pose may be from theta_d (rad).
    direction : {"ccw", "cw"}
    frame : FrameTransform
        Canonical -> user frame.
    spec : dict
        The part-file fields (normalised), so that a design file is self-contained.
    jaw_force_weights : float
        Squeeze of each jaw in part weights (default 10, as in the simulation): the push
        at which condition (15w), no wedged jam, is checked.
    """

    name: str
    vertices: np.ndarray
    com: np.ndarray
    theta_d: float
    friction: Friction
    clearance: float = 1.0
    orientation_tolerance: float = math.radians(2.0)
    direction: str = "ccw"
    frame: FrameTransform = field(default_factory=lambda: FrameTransform(np.eye(2), np.zeros(2)))
    spec: Mapping[str, Any] = field(default_factory=dict)
    dropped_vertices: tuple[tuple[float, float], ...] = ()
    jaw_force_weights: float = 10.0

    def __post_init__(self) -> None:
        v = np.array(self.vertices, dtype=float)
        v.setflags(write=False)
        c = np.array(self.com, dtype=float)
        c.setflags(write=False)
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "com", c)
        if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3:
            raise _err("vertices", "need at least 3 vertices [x, z]")
        if abs(v[0, 0]) > 1e-9 or abs(v[0, 1]) > 1e-9 or abs(v[1, 1]) > 1e-9 or v[1, 0] <= 0:
            raise _err("vertices", "not canonical (use Problem.from_spec for user input)")
        if not 0.0 < self.theta_d < self.theta_l:
            raise _err("theta_d_deg", f"must be in (0, theta_l = {math.degrees(self.theta_l):.2f}) "
                       f"degrees, got {math.degrees(self.theta_d):.4g}")
        if not math.isfinite(self.clearance) or self.clearance < 0:
            raise _err("clearance", f"must be a finite number >= 0 mm, got {self.clearance}")
        short = np.flatnonzero(self.lengths <= 2 * self.clearance)
        if short.size:
            i = int(short[0])
            raise _err("clearance", f"epsilon = {self.clearance} mm leaves edge e{i + 1} "
                       f"(length {self.lengths[i]:.3g} mm) no admissible contact")
        tol = self.orientation_tolerance
        if not math.isfinite(tol) or tol <= 0 or tol >= math.pi / 4:
            raise _err("orientation_tolerance_deg", f"must be in (0, 45) degrees, got "
                       f"{math.degrees(tol):.4g}")
        if self.direction not in ("ccw", "cw"):
            raise _err("direction", f"must be 'ccw' or 'cw', got {self.direction!r}")
        F = self.jaw_force_weights
        if isinstance(F, bool) or not isinstance(F, (int, float, np.integer, np.floating)) \
                or not math.isfinite(F) or F <= 0:
            raise _err("jaw_force_weights", f"must be a finite number > 0 part weights, got {F!r}")
        object.__setattr__(self, "jaw_force_weights", float(F))

    def __getstate__(self) -> dict:
        # the derived values are left out: a problem pickles alike whatever has been
        # asked of it, so the helper process (``_worker``) knows it again and keeps its
        # caches (fig11's repeat calls: 0.05 s)
        return {k: v for k, v in self.__dict__.items()
                if not isinstance(getattr(type(self), k, None), cached_property)}

    # ------------------------------------------------------------------ derived
    @property
    def n(self) -> int:
        """Number of edges."""
        return int(self.vertices.shape[0])

    @cached_property
    def edge_vectors(self) -> np.ndarray:
        """``v_{i+1} - v_i`` for each edge e_i, shape (n, 2), mm."""
        return np.roll(self.vertices, -1, axis=0) - self.vertices

    @cached_property
    def lengths(self) -> np.ndarray:
        """Edge lengths (mm), shape (n,)."""
        return np.hypot(self.edge_vectors[:, 0], self.edge_vectors[:, 1])

    @cached_property
    def psi(self) -> np.ndarray:
        """Edge directions psi_i at theta = 0 (rad), in [0, 2 pi)."""
        return np.mod(np.arctan2(self.edge_vectors[:, 1], self.edge_vectors[:, 0]), 2 * np.pi)

    @cached_property
    def omega(self) -> float:
        """Interior angle at P (rad): the direction of P -> v_n."""
        vn = self.vertices[-1]
        return float(math.atan2(vn[1], vn[0]))

    @cached_property
    def rho(self) -> float:
        """Distance from P to the COM (mm)."""
        return float(math.hypot(*self.com))

    @cached_property
    def eta(self) -> float:
        """Angle of the COM from +X at theta = 0 (rad)."""
        return float(math.atan2(self.com[1], self.com[0]))

    @cached_property
    def theta_C(self) -> float:
        """Critical transition angle: COM directly above P (rad)."""
        return math.pi / 2 - self.eta

    @cached_property
    def theta_l(self) -> float:
        """Angle at which e_n reaches the table, ending the rotation about P (rad)."""
        return math.pi - self.omega

    @cached_property
    def char_length(self) -> float:
        """Largest COM-to-vertex distance (mm); divides torques in the closure LP."""
        return float(np.max(np.hypot(*(self.vertices - self.com).T)))

    @property
    def theta_d_deg(self) -> float:
        return math.degrees(self.theta_d)

    def scaled(self, s: float) -> "Problem":
        """The same task on the part scaled by ``s`` about P (clearance scaled too).

        The user-frame part file (``spec``) is scaled about P's user position, so that
        ``Problem.from_spec(q.to_dict())`` rebuilds the scaled problem.
        """
        b = self.frame.b

        def about_P(pts: Any) -> list:
            return (b + s * (np.asarray(pts, dtype=float) - b)).tolist()

        spec = dict(self.spec)
        spec["vertices"] = about_P(spec["vertices"]) if "vertices" in spec else None
        spec["com"] = about_P(spec["com"]) if "com" in spec else None
        spec["clearance"] = self.clearance * s
        spec = {k: v for k, v in spec.items() if v is not None}
        dropped = tuple(tuple(q) for q in about_P(self.dropped_vertices)) \
            if self.dropped_vertices else ()
        return Problem(self.name, self.vertices * s, self.com * s, self.theta_d, self.friction,
                       self.clearance * s, self.orientation_tolerance, self.direction,
                       self.frame, spec, dropped, self.jaw_force_weights)

    def with_theta_d(self, theta_d_deg: float) -> "Problem":
        """The same part with another desired rotation ``theta_d_deg`` (degrees).

        Raises
        ------
        GripAlignError
            If the angle is not in (0, theta_l).
        """
        td = math.radians(_finite_number(theta_d_deg, "theta_d_deg"))
        spec = dict(self.spec)
        spec["theta_d_deg"] = float(theta_d_deg)
        return replace(self, theta_d=td, spec=spec)

    def to_dict(self) -> dict[str, Any]:
        """The part-file fields (user frame), as JSON-ready data."""
        return json.loads(json.dumps(dict(self.spec)))

    # ------------------------------------------------------------------ input
    @classmethod
    def from_spec(cls, spec: Mapping[str, Any], *, warn: bool = True) -> "Problem":
        """Validate part-file fields and normalise them to the canonical frame.

        Parameters
        ----------
        spec : mapping
            Fields as in a part file (DESIGN.md): ``vertices``, ``com``, ``theta_d_deg``
            are required; ``name``, ``resting_edge`` (1-based, in the order given),
            ``direction``, friction, ``clearance``, ``orientation_tolerance_deg``,
            ``jaw_force_weights`` and ``notes`` are optional.
        warn : bool
            Warn (``UserWarning``) when vertices are dropped by the convex hull.

        Raises
        ------
        GripAlignError
            With a one-line message naming the field.
        """
        if not isinstance(spec, Mapping):
            raise GripAlignError(f"part: expected a table of fields, got {type(spec).__name__}")
        unknown = sorted(set(spec) - _FIELDS)
        if unknown:
            raise _err(unknown[0], f"unknown field (allowed: {', '.join(sorted(_FIELDS))})")
        for req in ("vertices", "com", "theta_d_deg"):
            if req not in spec:
                raise _err(req, "required field is missing")
        if not isinstance(spec.get("notes", ""), str):
            raise _err("notes", f"expected a string, got {spec['notes']!r}")
        name = spec.get("name", "part")
        if not isinstance(name, str) or not name.strip():
            raise _err("name", f"expected a non-empty string, got {name!r}")

        raw = spec["vertices"]
        if isinstance(raw, np.ndarray):
            raw = raw.tolist()
        if not isinstance(raw, (list, tuple)) or len(raw) < 3:
            raise _err("vertices", "need a list of at least 3 points [x, z]")
        pts = np.array([_point(p, f"vertices[{k}]") for k, p in enumerate(raw)])
        com = _point(spec["com"], "com")
        direction = spec.get("direction", "ccw")
        if direction not in ("ccw", "cw"):
            raise _err("direction", f"must be 'ccw' or 'cw', got {direction!r}")
        theta_d_deg = _finite_number(spec["theta_d_deg"], "theta_d_deg")
        friction = _parse_friction(spec)
        clearance = _finite_number(spec.get("clearance", 1.0), "clearance")
        if clearance < 0:
            raise _err("clearance", f"must be >= 0 mm, got {clearance}")
        tol_deg = _finite_number(spec.get("orientation_tolerance_deg", 2.0),
                                 "orientation_tolerance_deg")
        if not 0 < tol_deg < 45:
            raise _err("orientation_tolerance_deg", f"must be in (0, 45) degrees, got {tol_deg}")
        jaw_force = _finite_number(spec.get("jaw_force_weights", 10.0), "jaw_force_weights")

        distinct = np.unique(np.round(pts, 9), axis=0)
        if len(distinct) < 3:
            raise _err("vertices", f"need at least 3 distinct vertices, got {len(distinct)}")
        scale = float(np.ptp(pts, axis=0).max())
        mirror = np.diag([-1.0, 1.0]) if direction == "cw" else np.eye(2)
        pts_m = pts @ mirror.T
        com_m = mirror @ com
        hull_idx = _convex_hull(pts_m, scale)
        hull_pts = pts[hull_idx]
        dropped = tuple(tuple(map(float, pts[k])) for k in range(len(pts))
                        if k not in set(hull_idx)
                        and not np.any(np.all(np.abs(hull_pts - pts[k]) <= 1e-12 * scale, axis=1)))
        if dropped and warn:
            shown = ", ".join(f"({x:g}, {z:g})" for x, z in dropped)
            warnings.warn(f"vertices: polygon is not convex (or has collinear points); using its "
                          f"convex hull, dropped {shown}", UserWarning, stacklevel=2)

        # Resting edge, as the index of the hull vertex at its left end (P).
        if "resting_edge" in spec:
            k = spec["resting_edge"]
            if isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= len(pts):
                raise _err("resting_edge", f"must be an edge index 1..{len(pts)}, got {k!r}")
            start = _hull_edge_of(pts_m, hull_idx, k - 1, k % len(pts), scale)
            if start is None:
                raise _err("resting_edge", f"e{k} does not lie on an edge of the convex hull")
        else:
            hv = pts_m[hull_idx]
            zmin = hv[:, 1].min()
            low = np.abs(hv[:, 1] - zmin) <= 1e-9 * max(scale, 1.0)
            cand = [j for j in range(len(hull_idx)) if low[j] and low[(j + 1) % len(hull_idx)]]
            if len(cand) != 1:
                raise _err("resting_edge", "required: the part has no single horizontal bottom edge")
            start = cand[0]
        order = np.roll(np.asarray(hull_idx), -start)
        hv = pts_m[order]
        P = hv[0]
        d = hv[1] - P
        beta = math.atan2(d[1], d[0])
        c, s = math.cos(beta), math.sin(beta)
        rot = np.array([[c, -s], [s, c]])  # canonical -> (mirrored) user
        verts = (hv - P) @ rot  # rows: rot.T @ (p - P)
        verts[0] = 0.0
        verts[1, 1] = 0.0
        com_c = rot.T @ (com_m - P)

        # COM strictly inside the hull, and above the resting edge.
        ev = np.roll(verts, -1, axis=0) - verts
        lens = np.hypot(ev[:, 0], ev[:, 1])
        rel = com_c - verts
        dist = (ev[:, 0] * rel[:, 1] - ev[:, 1] * rel[:, 0]) / lens
        if np.any(dist <= 1e-9 * scale):
            raise _err("com", f"({com[0]:g}, {com[1]:g}) is outside the convex hull or on its "
                       "boundary")
        if not 0.0 < com_c[0] < verts[1, 0]:
            raise _err("resting_edge", "resting pose is not stable: the COM is not strictly above "
                       "the resting edge")

        frame = FrameTransform(mirror @ rot, mirror @ P)  # mirror is its own inverse
        norm_spec: dict[str, Any] = {k: _jsonable(spec[k]) for k in spec}
        norm_spec.setdefault("name", name)
        try:
            return cls(name, verts, com_c, math.radians(theta_d_deg), friction, clearance,
                       math.radians(tol_deg), direction, frame, norm_spec, dropped, jaw_force)
        except GripAlignError:
            raise


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return value


def _parse_friction(spec: Mapping[str, Any]) -> Friction:
    if "alpha_s_max_deg" in spec and "mu_s_max" in spec:
        raise _err("mu_s_max", "give either alpha_s_max_deg or mu_s_max, not both")
    if "alpha_t_deg" in spec and "mu_t" in spec:
        raise _err("mu_t", "give either alpha_t_deg or mu_t, not both")

    def pair(name: str) -> tuple[float, float]:
        v = spec[name]
        if not isinstance(v, (list, tuple)) or len(v) != 2:
            raise _err(name, f"expected [min, max], got {v!r}")
        lo, hi = (_finite_number(x, name) for x in v)
        if lo > hi:
            raise _err(name, f"inverted bounds [{lo:g}, {hi:g}]")
        return lo, hi

    if "mu_s_max" in spec:
        mu_s = _finite_number(spec["mu_s_max"], "mu_s_max")
        if mu_s < 0:
            raise _err("mu_s_max", f"must be >= 0, got {mu_s:g}")
        a_s = math.degrees(math.atan(mu_s))
        if a_s >= 90.0:
            raise _err("mu_s_max", f"too large ({mu_s:g}): the cone half-angle must be < 90 degrees")
    else:
        a_s = _finite_number(spec.get("alpha_s_max_deg", PAPER_ALPHA_S_MAX_DEG), "alpha_s_max_deg")
        if not 0 <= a_s < 90:
            raise _err("alpha_s_max_deg", f"must be in [0, 90) degrees, got {a_s:g}")
    if "mu_t" in spec:
        lo, hi = pair("mu_t")
        if lo < 0:
            raise _err("mu_t", f"must be >= 0, got {lo:g}")
        a_t = (math.degrees(math.atan(lo)), math.degrees(math.atan(hi)))
        if a_t[1] >= 90.0:
            raise _err("mu_t", f"too large ({hi:g}): the cone half-angle must be < 90 degrees")
    else:
        a_t = pair("alpha_t_deg") if "alpha_t_deg" in spec else PAPER_ALPHA_T_DEG
        if not (0 <= a_t[0] < 90 and 0 <= a_t[1] < 90):
            raise _err("alpha_t_deg", f"must be in [0, 90) degrees, got [{a_t[0]:g}, {a_t[1]:g}]")
    return Friction.from_angles(a_s, a_t)


def _hull_edge_of(pts: np.ndarray, hull_idx: list[int], a: int, b: int, scale: float
                  ) -> int | None:
    """Position j of the hull edge hull[j] -> hull[j+1] that contains segment a-b."""
    pa, pb = pts[a], pts[b]
    if np.allclose(pa, pb):
        return None
    m = len(hull_idx)
    for j in range(m):
        u, v = pts[hull_idx[j]], pts[hull_idx[(j + 1) % m]]
        d = v - u
        L2 = float(d @ d)
        ok = True
        for q in (pa, pb):
            t = float((q - u) @ d) / L2
            off = abs(d[0] * (q - u)[1] - d[1] * (q - u)[0]) / math.sqrt(L2)
            ok &= -1e-9 <= t <= 1 + 1e-9 and off <= 1e-9 * max(scale, 1.0)
        if ok:
            return j
    return None


def _convex_hull(pts: np.ndarray, scale: float) -> list[int]:
    """Indices of the strict convex hull, counter-clockwise (collinear points dropped)."""
    centred = pts - pts.mean(axis=0)
    sv = np.linalg.svd(centred, compute_uv=False)
    if sv[-1] <= 1e-9 * max(sv[0], 1e-300):
        raise _err("vertices", "polygon has zero area (all vertices collinear)")
    from scipy.spatial import ConvexHull

    hull = ConvexHull(pts)
    idx = [int(i) for i in hull.vertices]  # 2-D: counter-clockwise
    # qhull may keep nearly collinear points; drop vertices with negligible turn.
    changed = True
    while changed and len(idx) > 3:
        changed = False
        for j in range(len(idx)):
            a, b, c = pts[idx[j - 1]], pts[idx[j]], pts[idx[(j + 1) % len(idx)]]
            cross = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])
            if abs(cross) <= 1e-12 * scale * scale:
                del idx[j]
                changed = True
                break
    return idx


# ---------------------------------------------------------------------- files
def embedded_parts() -> list[str]:
    """Names of the parts shipped with the package (``gripalign parts``)."""
    root = resources.files("gripalign_opt") / "data" / "parts"
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def _read_mapping(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise GripAlignError(f"part file: cannot read {path}: {exc.strerror}") from None
    try:
        if path.suffix.lower() == ".json":
            data = json.loads(text)
        else:
            data = tomllib.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as exc:
        raise GripAlignError(f"part file: {path.name} is not valid "
                             f"{'JSON' if path.suffix.lower() == '.json' else 'TOML'}: {exc}") from None
    if not isinstance(data, dict):
        raise GripAlignError(f"part file: {path.name} must hold a table of fields")
    return data


def load_problem(path_or_name: str | Path | Mapping[str, Any] = "fig11") -> Problem:
    """Load a problem from a part file (TOML or JSON), an embedded name, or a mapping.

    Parameters
    ----------
    path_or_name : str, Path or mapping
        A path to a ``.toml``/``.json`` part file, the name of an embedded part
        (see :func:`embedded_parts`; default ``"fig11"``, the paper's Fig. 11 part), or a
        mapping of part-file fields.

    Examples
    --------
    >>> p = load_problem("fig11")
    >>> round(p.theta_d_deg, 1), p.n
    (25.0, 5)
    """
    if isinstance(path_or_name, Mapping):
        return Problem.from_spec(path_or_name)
    s = str(path_or_name)
    path = Path(s)
    if path.suffix.lower() in (".toml", ".json") or path.exists():
        if not path.exists():
            raise GripAlignError(f"part file: {s} does not exist")
        return Problem.from_spec(_read_mapping(path))
    names = embedded_parts()
    if s not in names:
        raise GripAlignError(f"part: unknown embedded part {s!r} (known: {', '.join(names)})")
    res = resources.files("gripalign_opt") / "data" / "parts" / f"{s}.toml"
    return Problem.from_spec(tomllib.loads(res.read_text(encoding="utf-8")))
