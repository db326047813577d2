"""A jaw design: four contacts at theta_d, their heights and the two jaw offsets.

Coordinates are in the canonical frame rotated by theta_d (the final pose), mm.  Roles:
``A`` toppling tip and ``B`` fixturing tip on the right jaw; ``A_prime`` pushing tip and
``B_prime`` fixturing tip on the left jaw.  Edge indices in files are 1-based (e1 = 1).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

from .closure import wrench_matrix
from .errors import GripAlignError
from .geometry import chord, rotated_vertices
from .problem import Problem, _point, load_problem

if TYPE_CHECKING:
    from .certificate import Certificate

def _rotate_point(q: np.ndarray, theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([c * q[0] - s * q[1], s * q[0] + c * q[1]])


__all__ = ["ROLES", "Contact", "Design", "load_design", "example_design", "example_designs"]

ROLES = ("A", "A_prime", "B", "B_prime")
_HEIGHT = {"A": "d_A", "A_prime": "d_A_prime", "B": "d_B", "B_prime": "d_B_prime"}


def _jaw_offsets(problem: Problem, H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Jaw offsets ``(x_AB, x_A'B')`` (N, 2) (mm) of the designs with heights ``H`` (N, 4)
    (``d_A, d_A', d_B, d_B'``, mm), as :meth:`Design.from_heights` would give them, and
    whether all four heights meet the part at theta_d (N,) (else that raises)."""
    H = np.asarray(H, dtype=float)
    ch = chord(problem, problem.theta_d, H.reshape(-1))
    xr, xl = ch.x_right.reshape(H.shape), ch.x_left.reshape(H.shape)
    er, el = ch.edge_right.reshape(H.shape), ch.edge_left.reshape(H.shape)
    on = (er[:, 0] >= 0) & (el[:, 1] >= 0) & (er[:, 2] >= 0) & (el[:, 3] >= 0)
    return np.column_stack([xr[:, 2] - xr[:, 0], xl[:, 3] - xl[:, 1]]), on


@dataclass(frozen=True)
class Contact:
    """A tip contact at theta_d: point (mm), edge (1-based ``e_i``), distance ``w`` along it."""

    x: float
    z: float
    edge: int
    w: float

    def to_dict(self) -> dict[str, float | int]:
        return {"x": self.x, "z": self.z, "edge": self.edge, "w": self.w}


@dataclass(frozen=True, eq=False)
class Design:
    """Four contacts, heights and offsets; optionally its certificate.

    Build with :meth:`from_heights` or :meth:`from_points`; read with :func:`load_design`.
    ``snapped`` holds, per role, how far (mm) an input point was moved onto the boundary.
    """

    problem: Problem
    tips: Mapping[str, Contact]
    method: str = "user"
    certificate: "Certificate | None" = None
    snapped: Mapping[str, float] = field(default_factory=dict)

    @property
    def heights(self) -> dict[str, float]:
        """``d_A, d_A_prime, d_B, d_B_prime`` (mm above the table)."""
        return {_HEIGHT[r]: self.tips[r].z for r in ROLES}

    @property
    def offsets(self) -> dict[str, float]:
        """``x_AB = x_B - x_A`` and ``x_A_prime_B_prime = x_B' - x_A'`` (mm, final pose)."""
        t = self.tips
        return {"x_AB": t["B"].x - t["A"].x, "x_A_prime_B_prime": t["B_prime"].x - t["A_prime"].x}

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """``(d_A, d_A', d_B, d_B')`` and ``(x_AB, x_A'B')`` as arrays (mm)."""
        h, o = self.heights, self.offsets
        return (np.array([h["d_A"], h["d_A_prime"], h["d_B"], h["d_B_prime"]]),
                np.array([o["x_AB"], o["x_A_prime_B_prime"]]))

    def wrench(self) -> np.ndarray:
        """The 3 x 4 wrench matrix of the four contacts at theta_d (formulations/form_closure.md)."""
        p = self.problem
        V = rotated_vertices(p, p.theta_d)[0]
        ev = np.roll(V, -1, axis=0) - V
        pts = np.array([[self.tips[r].x, self.tips[r].z] for r in ROLES])
        e = ev[[self.tips[r].edge - 1 for r in ROLES]]
        nrm = np.column_stack([-e[:, 1], e[:, 0]])  # inward: the CCW edge turned +90 deg
        com = _rotate_point(p.com, p.theta_d)
        return wrench_matrix(pts, nrm, com, p.char_length)

    def with_certificate(self, certificate: "Certificate") -> "Design":
        return replace(self, certificate=certificate)

    # ------------------------------------------------------------- builders
    @classmethod
    def from_heights(cls, problem: Problem, d_A: float, d_A_prime: float, d_B: float,
                     d_B_prime: float, *, method: str = "user") -> "Design":
        """Contacts where horizontal lines at the four heights meet the part at theta_d.

        A and B take the right chord end, A' and B' the left.

        Raises
        ------
        GripAlignError
            If a height misses the part at theta_d.
        """
        heights = {"A": d_A, "A_prime": d_A_prime, "B": d_B, "B_prime": d_B_prime}
        for role, h in heights.items():
            if not isinstance(h, (int, float, np.floating)) or not math.isfinite(h):
                raise GripAlignError(f"{_HEIGHT[role]}: expected a finite height in mm, got {h!r}")
        hs = [float(h) for h in heights.values()]
        ch = chord(problem, problem.theta_d, np.array(hs))    # the four heights in one call
        tips = {}
        for i, (role, h) in enumerate(zip(heights, hs)):
            right = role in ("A", "B")
            x = (ch.x_right if right else ch.x_left)[i]
            e = int((ch.edge_right if right else ch.edge_left)[i])
            w = (ch.w_right if right else ch.w_left)[i]
            if e < 0:
                raise GripAlignError(f"{_HEIGHT[role]}: height {h:g} mm misses the part at theta_d")
            tips[role] = Contact(float(x), h, e + 1, float(w))
        return cls(problem, tips, method)

    @classmethod
    def from_points(cls, problem: Problem, points: Mapping[str, Any], *,
                    method: str = "user") -> "Design":
        """Snap four points (theta_d frame, mm) to the nearest boundary points.

        ``points`` maps each role to ``(x, z)`` or ``{"x":, "z":}``.
        """
        V = rotated_vertices(problem, problem.theta_d)[0]
        a, ev = V, np.roll(V, -1, axis=0) - V
        L = problem.lengths
        tips, moved = {}, {}
        for role in ROLES:
            if role not in points:
                raise GripAlignError(f"tips.{role}: missing")
            pt = points[role]
            if isinstance(pt, Mapping):
                if "x" not in pt or "z" not in pt:
                    raise GripAlignError(f"tips.{role}: needs x and z")
                pt = (pt["x"], pt["z"])
            p = _point(pt, f"tips.{role}")
            s = np.clip(np.einsum("ij,ij->i", p - a, ev) / L ** 2, 0.0, 1.0)
            q = a + s[:, None] * ev
            d = np.hypot(*(q - p).T)
            j = int(np.argmin(d))
            tips[role] = Contact(float(q[j, 0]), float(q[j, 1]), j + 1, float(s[j] * L[j]))
            moved[role] = float(d[j])
        return cls(problem, tips, method, snapped=moved)

    # ------------------------------------------------------------- output
    def to_dict(self) -> dict[str, Any]:
        """The design file's JSON (DESIGN.md)."""
        out: dict[str, Any] = {
            "method": self.method,
            "tips": {r: self.tips[r].to_dict() for r in ROLES},
            "heights": self.heights,
            "offsets": self.offsets,
        }
        out["certificate"] = None if self.certificate is None else self.certificate.to_dict()
        out["problem"] = self.problem.to_dict()
        return out

    def save(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n", encoding="utf-8")


def design_from_dict(data: Mapping[str, Any]) -> Design:
    """Build a design from file data: ``tips`` -> {role: {x, z}} and ``problem``."""
    if not isinstance(data, Mapping):
        raise GripAlignError("design: expected a JSON object")
    if "problem" not in data:
        raise GripAlignError("problem: required field is missing")
    if "tips" not in data or not isinstance(data["tips"], Mapping):
        raise GripAlignError("tips: required field is missing")
    prob = data["problem"]
    problem = load_problem(prob) if isinstance(prob, (str, Mapping)) else None
    if problem is None:
        raise GripAlignError("problem: expected part-file fields or an embedded part name")
    return Design.from_points(problem, data["tips"], method=str(data.get("method", "user")))


def load_design(path: str | Path) -> Design:
    """Read a design JSON file; points are snapped to the boundary (see ``snapped``)."""
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise GripAlignError(f"design file: cannot read {p}: {exc.strerror}") from None
    except json.JSONDecodeError as exc:
        raise GripAlignError(f"design file: {p.name} is not valid JSON: {exc}") from None
    return design_from_dict(data)


def example_designs() -> list[str]:
    """Names of the embedded example designs."""
    root = resources.files("gripalign_opt") / "data" / "designs"
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".json"))


def example_design(name: str = "fig12") -> Design:
    """An embedded example design; ``"fig12"`` is the paper's Fig. 12 design."""
    if name not in example_designs():
        raise GripAlignError(f"example: unknown design {name!r} "
                             f"(known: {', '.join(example_designs())})")
    res = resources.files("gripalign_opt") / "data" / "designs" / f"{name}.json"
    return design_from_dict(json.loads(res.read_text(encoding="utf-8")))
