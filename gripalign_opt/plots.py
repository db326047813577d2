"""Figures: every result as a picture (the paper's Figs. 6, 9, 12, 16 and more).

Every function takes ``ax=None`` (a new figure is made when it is ``None``), draws on it
and returns the axes (``plot_design_pair`` returns the figure).  Nothing here picks a
backend or calls ``show()``.  Units on the axes: mm and degrees.

The plotted data can be read back: each data line carries a ``gid`` (e.g. ``"R"``,
``"V3"``, ``"H2*"``, ``"lower:e2"``, ``"tip:A"``) so that tests and users can find it with
:func:`lines_by_gid`.

Functions that draw results of other modules (the optimiser's Pareto front and
alignability map, the simulator's success rates) take plain arrays and mappings, so they
do not depend on those modules; :func:`plot_pareto_front`, :func:`plot_map` and
:func:`plot_sweeps` take the result objects themselves and hand their arrays on.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np

from .design import ROLES, Design
from .errors import GripAlignError
from .export import jaw_faces
from .geometry import chord, com_position, rotated_vertices, vertex_functions
from .problem import Problem
from .toppling import rolling_bounds, rolling_function, toppling_slacks

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from .sampler import SampleResult
    from .sim.sweep import SweepResult
    from .tradeoffs import AlignabilityMap, ParetoFront

__all__ = [
    "plot_functions",
    "plot_toppling",
    "plot_design",
    "plot_design_pair",
    "plot_feasible_region",
    "feasible_region",
    "plot_pareto",
    "plot_alignability_map",
    "plot_success_rate",
    "plot_pareto_front",
    "plot_map",
    "plot_sweeps",
    "lines_by_gid",
    "jaw_faces",
    "tip_positions",
    "toppling_band",
    "default_d_A_prime",
    "pareto_mask",
    "save_figure",
]

_ROLE_LABEL = {"A": "A", "A_prime": "A'", "B": "B", "B_prime": "B'"}
_ROLE_COLOR = {"A": "tab:red", "A_prime": "tab:blue", "B": "tab:orange", "B_prime": "tab:purple"}


def _new_ax(ax: "Axes | None", figsize: tuple[float, float] = (8.0, 5.0)) -> "Axes":
    if ax is not None:
        return ax
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=figsize, layout="constrained")
    return fig.add_subplot()


def lines_by_gid(ax: "Axes") -> dict[str, Any]:
    """The artists of ``ax`` that carry a gid, by gid (lines, patches, collections)."""
    out: dict[str, Any] = {}
    for art in list(ax.lines) + list(ax.patches) + list(ax.collections) + list(ax.images):
        gid = art.get_gid()
        if gid:
            out[gid] = art
    return out


def save_figure(fig: "Figure", path: str, *, dpi: int = 150) -> None:
    """Save ``fig`` to ``path``; the format comes from the suffix (png, svg or pdf).

    Raises
    ------
    GripAlignError
        For any other suffix.
    """
    suffix = str(path).rsplit(".", 1)[-1].lower() if "." in str(path) else ""
    if suffix not in ("png", "svg", "pdf"):
        raise GripAlignError(f"-o: output must end in .png, .svg or .pdf, got {path!r}")
    # tight: legends placed outside the axes (right or below) stay inside the file
    fig.savefig(path, dpi=dpi, format=suffix, bbox_inches="tight")


def _mark_angles(ax: "Axes", marks: Sequence[tuple[str, float]], xmax: float) -> None:
    """Vertical lines at named angles (deg) with labels staggered so they never overlap."""
    ls = {"θ_d": "-", "θ_C": "--", "θ_l": ":"}
    # one text row per mark: labels of nearby lines can never collide
    level = 0
    for name, x in sorted(marks, key=lambda m: m[1]):
        if not 0 <= x <= xmax * 1.0001:
            continue
        ax.axvline(x, color="0.25", lw=1.0, ls=ls.get(name, "-."), gid=f"mark:{name}")
        right = x > 0.75 * xmax  # near the right edge the label goes left of its line
        ax.text(x, 0.98 - 0.07 * level, f" {name} = {x:.1f}° " if right else f" {name} = {x:.1f}°",
                transform=ax.get_xaxis_transform(), ha="right" if right else "left", va="top",
                fontsize=8, color="0.15",
                bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.8))
        level += 1


def _end_labels(ax: "Axes", x: float, ys: Sequence[float], names: Sequence[str],
                min_gap: float) -> None:
    """Labels at the right end of curves; names of curves that end close together share one."""
    order = np.argsort(ys)
    groups: list[list[int]] = []
    for k in order:
        if groups and ys[k] - ys[groups[-1][-1]] < min_gap:
            groups[-1].append(k)
        else:
            groups.append([k])
    for g in groups:
        y = float(np.mean([ys[k] for k in g]))
        ax.text(x, y, " " + ", ".join(names[k] for k in sorted(g)), fontsize=8, color="0.35",
                va="center", ha="left", clip_on=False)


# ---------------------------------------------------------------- Fig. 6 analogue
def default_d_A_prime(problem: Problem) -> float:
    """A pushing-tip height for plots when none is given: 10 % of v_n's height at θ_d (mm)."""
    return 0.1 * float(vertex_functions(problem, problem.theta_d)[0, -1])


def plot_functions(problem: Problem, *, d_A_prime: float | None = None, n_theta: int = 721,
                   ax: "Axes | None" = None) -> "Axes":
    """The paper's Fig. 6: R(θ), every V_i(θ) and the rolling functions H_i*(θ).

    Parameters
    ----------
    problem : Problem
    d_A_prime : float, optional
        Height of the pushing tip A' (mm) for the rolling functions; default
        :func:`default_d_A_prime`.
    n_theta : int
        Number of angles on [0, θ_l].
    ax : matplotlib Axes, optional

    Returns
    -------
    Axes
        Lines with gids ``"R"``, ``"V1"`` ... ``"Vn"`` and ``"H<i>*"`` (edges visible
        somewhere on the range; worst case over the friction bounds, the paper's left cone
        edge, :func:`toppling.rolling_function`; NaN where e_i is invisible or where an
        upper bound on the tip height lies below H_i*, so that no height of A rolls the
        part on e_i, as past θ_C).  x in degrees,
        y in mm; θ_C, θ_d and θ_l are marked.
    """
    ax = _new_ax(ax)
    dAp = default_d_A_prime(problem) if d_A_prime is None else float(d_A_prime)
    tl = problem.theta_l
    th = np.linspace(0.0, tl * (1 - 1e-6), int(n_theta))
    deg = np.degrees(th)
    V = vertex_functions(problem, th)
    R = com_position(problem, th)[:, 1]
    H = rolling_function(problem, th, dAp)
    # past theta_C (mu_s = 0 in the bounds) an upper bound overtakes H_i*: no height rolls
    # the part, and a lower bound alone would mislead
    rb = rolling_bounds(problem, th, dAp, cone="left")
    H = np.where(rb.lo < rb.hi, H, np.nan)
    top = float(np.nanmax(V))
    colors = [f"C{i % 10}" for i in range(problem.n)]
    ax.plot(deg, R, color="black", lw=2.2, label="R(θ)  COM height", gid="R")
    for i in range(problem.n):
        ax.plot(deg, V[:, i], color=colors[i], lw=1.2, label=f"V{i + 1}(θ)", gid=f"V{i + 1}")
    for i in range(problem.n):
        h = np.where(np.isfinite(H[:, i]), H[:, i], np.nan)
        if np.all(np.isnan(h)):
            continue
        ax.plot(deg, h, color=colors[i], lw=1.4, ls="--", label=f"H{i + 1}*(θ)  (e{i + 1})",
                gid=f"H{i + 1}*")
    _mark_angles(ax, [("θ_C", math.degrees(problem.theta_C)), ("θ_d", problem.theta_d_deg),
                      ("θ_l", math.degrees(tl))], math.degrees(tl))
    ax.set_xlim(0, math.degrees(tl))
    ax.set_ylim(min(0.0, float(np.nanmin(V))) - 0.02 * top, 1.12 * top)
    ax.set_xlabel("rotation θ about P (deg)")
    ax.set_ylabel("height above the table (mm)")
    ax.set_title(f"{problem.name}: radius, vertex and rolling functions (d_A' = {dAp:.2f} mm)")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    return ax


# ---------------------------------------------------------------- Fig. 9 analogue
def _same_problem(problem: Problem, design: Design) -> None:
    if design.problem is not problem and design.problem.to_dict() != problem.to_dict():
        raise GripAlignError("design: its problem differs from the one given")


def _heights(design_or_heights: Design | Mapping[str, float]) -> tuple[float, float]:
    if isinstance(design_or_heights, Design):
        h = design_or_heights.heights
    elif isinstance(design_or_heights, Mapping):
        h = design_or_heights
    else:
        raise GripAlignError("design_or_heights: expected a Design or a mapping with d_A and "
                             "d_A_prime")
    for k in ("d_A", "d_A_prime"):
        if k not in h:
            raise GripAlignError(f"{k}: required (mm)")
    return float(h["d_A"]), float(h["d_A_prime"])


def toppling_band(problem: Problem, theta: np.ndarray, d_A_prime: float
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Per visible edge, the heights of A that satisfy (15) and (16) there: (lower, upper).

    A tip at height h touches e_i when V_i(θ) < h <= V_{i+1}(θ) (the right chord end);
    there (15) asks H_i^lo < h < H_i^hi, worst case over the friction grid and both
    cone edges (:func:`toppling.rolling_bounds`, as the certificate does), and (16) holds
    because h <= V_{i+1} <= max V.  So the feasible heights at θ are the union over the
    edges of ``(lower_i, upper_i)`` with ``lower_i = max(V_i, H_i^lo)`` and
    ``upper_i = min(V_{i+1}, H_i^hi)``; NaN where the band of e_i is empty.

    Returns
    -------
    lower, upper : ndarray, shape (T, n), mm
    """
    th = np.atleast_1d(np.asarray(theta, dtype=float))
    V = vertex_functions(problem, th)
    Vn = np.roll(V, -1, axis=1)
    rb = rolling_bounds(problem, th, d_A_prime)
    vis = Vn > V
    lower = np.maximum(V, rb.lo)
    upper = np.minimum(Vn, rb.hi)
    ok = vis & (upper > lower)
    return np.where(ok, lower, np.nan), np.where(ok, upper, np.nan)


def plot_toppling(problem: Problem, design_or_heights: Design | Mapping[str, float], *,
                  n_theta: int = 541, ax: "Axes | None" = None) -> "Axes":
    """The paper's Fig. 9: the toppling function with the design's tip-height line.

    Parameters
    ----------
    problem : Problem
    design_or_heights : Design or mapping
        A design, or a mapping with ``d_A`` and ``d_A_prime`` (mm).
    n_theta : int
        Number of angles on the plotted range [0, min(θ_l, 1.1 max(θ_C, θ_d))].
    ax : matplotlib Axes, optional

    Returns
    -------
    Axes
        Shaded: the heights at which A keeps rolling the part, per edge (see
        :func:`toppling_band`), with boundary lines of gids ``"lower:e<i>"`` and
        ``"upper:e<i>"``; thin grey vertex functions ``"V<i>"``; the design's line
        ``"d_A"`` over [0, θ_d], red where (15) or (16) fails
        (:func:`toppling.toppling_slacks`), gid ``"d_A:fail"``.
    """
    if isinstance(design_or_heights, Design):
        _same_problem(problem, design_or_heights)
    ax = _new_ax(ax)
    dA, dAp = _heights(design_or_heights)
    td = problem.theta_d
    t_end = min(problem.theta_l * (1 - 1e-6), 1.1 * max(problem.theta_C, td))
    th = np.linspace(0.0, t_end, int(n_theta))
    deg = np.degrees(th)
    V = vertex_functions(problem, th)
    lower, upper = toppling_band(problem, th, dAp)
    top = float(np.nanmax(V))
    for i in range(problem.n):
        ax.plot(deg, V[:, i], color="0.55", lw=0.9, gid=f"V{i + 1}",
                label="vertex functions V_i" if i == 0 else None)
    shown = [i for i in range(problem.n) if V[-1, i] > 0.02 * top]
    _end_labels(ax, float(deg[-1]), [float(V[-1, i]) for i in shown],
                [f"V{i + 1}" for i in shown], 0.035 * top)
    for i in range(problem.n):
        lo, hi = lower[:, i], upper[:, i]
        if np.all(np.isnan(lo)):
            continue
        c = f"C{i % 10}"
        ax.fill_between(deg, lo, hi, where=~np.isnan(lo), color=c, alpha=0.25, lw=0,
                        label=f"A rolls the part on e{i + 1}", gid=f"band:e{i + 1}")
        ax.plot(deg, lo, color=c, lw=1.2, gid=f"lower:e{i + 1}")
        ax.plot(deg, hi, color=c, lw=0.6, gid=f"upper:e{i + 1}")
    on = th <= td + 1e-12
    sl = toppling_slacks(problem, th[on], dA, dAp)
    bad = (sl["s15"] <= 0) | (sl["s16"] <= 0)
    ax.plot(deg[on], np.full(on.sum(), dA), color="black", lw=2.0, gid="d_A",
            label=f"d_A = {dA:.2f} mm (A' at {dAp:.2f} mm)")
    if np.any(bad):
        ax.plot(deg[on], np.where(bad, dA, np.nan), color="red", lw=3.0, gid="d_A:fail",
                label="(15) or (16) fails")
    _mark_angles(ax, [("θ_C", math.degrees(problem.theta_C)), ("θ_d", problem.theta_d_deg)],
                 float(deg[-1]))
    ax.set_xlim(0, float(deg[-1]))
    ax.set_ylim(0, 1.08 * top)
    ax.set_xlabel("rotation θ about P (deg)")
    ax.set_ylabel("height of the toppling tip A (mm)")
    ax.set_title(f"{problem.name}: toppling function")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.06, 1.0), fontsize=8, frameon=False)
    return ax


# ---------------------------------------------------------------- Fig. 12 analogue
def _rot(v: np.ndarray, a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def tip_positions(problem: Problem, design: Design, theta: float) -> dict[str, np.ndarray]:
    """Where the four tips are when the part has turned by ``theta`` (rad), P at the origin.

    A and A' touch the part (right and left chord ends at their heights); B and B' keep
    their jaw offsets ``x_AB`` and ``x_A'B'``.  At θ_d these are the design's contacts.
    NaN x where a driving tip misses the part.
    """
    h = design.heights
    o = design.offsets
    cA = chord(problem, theta, h["d_A"])
    cAp = chord(problem, theta, h["d_A_prime"])
    xA, xAp = float(cA.x_right[0]), float(cAp.x_left[0])
    return {"A": np.array([xA, h["d_A"]]), "A_prime": np.array([xAp, h["d_A_prime"]]),
            "B": np.array([xA + o["x_AB"], h["d_B"]]),
            "B_prime": np.array([xAp + o["x_A_prime_B_prime"], h["d_B_prime"]])}


def _cone(ax: "Axes", p: np.ndarray, normal: np.ndarray, half_angle: float, L: float,
          color: str, gid: str) -> None:
    from matplotlib.patches import Polygon

    a = math.atan2(normal[1], normal[0])
    pts = [p, p + L * np.array([math.cos(a + half_angle), math.sin(a + half_angle)]),
           p + L * np.array([math.cos(a - half_angle), math.sin(a - half_angle)])]
    ax.add_patch(Polygon(pts, closed=True, fc=color, ec=color, alpha=0.35, lw=0.8, gid=gid))


def plot_design(problem: Problem, design: Design, *, theta_deg: float | None = None,
                cones: bool = True, ax: "Axes | None" = None) -> "Axes":
    """The part, the four tips and the two jaws at one angle (the paper's Fig. 12).

    Parameters
    ----------
    problem : Problem
    design : Design
    theta_deg : float, optional
        Rotation of the part (deg); default θ_d (the final pose).  At θ = 0 the jaws
        are drawn where A and A' first both touch the resting part.
    cones : bool
        Draw the friction cones (half-angle alpha_t max) at the tips that touch the part
        and the table cone (alpha_s max) at P.
    ax : matplotlib Axes, optional

    Returns
    -------
    Axes
        Equal-aspect axes in mm (canonical frame, P at the origin; for a clockwise task
        that is the mirror image of the user's part).  gids: ``"part"``
        (polygon), ``"tip:<role>"`` (markers), ``"com"``, ``"cone:<role>"``, ``"jaw:right"``,
        ``"jaw:left"``.
    """
    from matplotlib.patches import Polygon, Rectangle

    _same_problem(problem, design)
    ax = _new_ax(ax, (6.0, 6.0))
    th = problem.theta_d if theta_deg is None else math.radians(float(theta_deg))
    if not -1e-12 <= th < problem.theta_l:
        raise GripAlignError(f"theta_deg: must be in [0, θ_l = {math.degrees(problem.theta_l):.2f})"
                             f" degrees, got {math.degrees(th):.4g}")
    Lc = problem.char_length
    V = rotated_vertices(problem, th)[0]
    com = com_position(problem, th)[0]
    tips = tip_positions(problem, design, th)
    zs = np.concatenate([V[:, 1], [t[1] for t in tips.values()]])
    xs0 = np.concatenate([V[:, 0], [t[0] for t in tips.values() if np.isfinite(t[0])]])
    span = float(max(np.ptp(xs0), np.ptp(zs)))
    # jaws: a plate behind each pair of tips (offset from the driving tip fixed: rigid jaw)
    pin, plate = 0.06 * span, 0.07 * span
    faces = jaw_faces(problem, design)
    jaws = {}
    for side, roles in (("right", ("A", "B")), ("left", ("A_prime", "B_prime"))):
        pts = np.array([tips[r] for r in roles])
        if not np.all(np.isfinite(pts)):
            continue
        sgn = 1.0 if side == "right" else -1.0
        face = pts[0, 0] + faces[side] + sgn * pin
        zlo = max(pts[:, 1].min() - 0.06 * span, 0.3 * pts[:, 1].min())
        zhi = pts[:, 1].max() + 0.06 * span
        jaws[side] = (roles, pts, sgn, face, zlo, zhi)
    xs = np.concatenate([xs0] + [[j[3] + j[2] * (plate + 0.08 * span)] for j in jaws.values()])
    # table
    x0, x1 = float(xs.min()) - 0.03 * span, float(xs.max()) + 0.03 * span
    ax.add_patch(Rectangle((x0, -0.05 * span), x1 - x0, 0.05 * span, fc="0.85", ec="none",
                           gid="table"))
    ax.axhline(0.0, color="0.3", lw=1.0)
    ax.add_patch(Polygon(V, closed=True, fc="#dfe9f5", ec="#1f3b5c", lw=1.6, gid="part"))
    # edge labels outside the part
    ev = np.roll(V, -1, axis=0) - V
    tip_pts = np.array([t for t in tips.values() if np.isfinite(t[0])])
    for i in range(problem.n):
        out = np.array([ev[i, 1], -ev[i, 0]]) / problem.lengths[i]
        # the label goes where along the edge it is farthest from the tips' own labels
        cand = [V[i] + f * ev[i] + 0.045 * span * out for f in (0.5, 0.3, 0.7)]
        q = max(cand, key=lambda c: min(np.hypot(*(tip_pts - c).T).min(), 0.12 * span))
        ax.text(q[0], q[1], f"e{i + 1}", ha="center", va="center", fontsize=9, color="#1f3b5c")
    ax.text(0.0, -0.025 * span, "P", ha="center", va="center", fontsize=9)
    ax.plot(*com, marker="o", ms=8, mfc="white", mec="black", ls="none", gid="com",
            label="COM")
    ax.plot(*com, marker="+", ms=8, color="black")
    # which tips touch: the driving tips always, a fixturing tip when its gap is ~0
    contact: dict[str, int] = {}
    for role in ROLES:
        p = tips[role]
        if not np.isfinite(p[0]):
            continue
        c = chord(problem, th, p[1])
        right = role in ("A", "B")
        xe = float((c.x_right if right else c.x_left)[0])
        e = int((c.edge_right if right else c.edge_left)[0])
        if e >= 0 and abs(xe - p[0]) <= 1e-6 * Lc:
            contact[role] = e
    alpha_t = problem.friction.alpha_t[1]
    if cones:
        for role, e in contact.items():
            n = np.array([-ev[e, 1], ev[e, 0]]) / problem.lengths[e]
            _cone(ax, tips[role], n, alpha_t, 0.16 * Lc, _ROLE_COLOR[role], f"cone:{role}")
        _cone(ax, np.zeros(2), np.array([0.0, 1.0]), problem.friction.alpha_s_max, 0.16 * Lc,
              "0.4", "cone:P")
    for side, (roles, pts, sgn, face, zlo, zhi) in jaws.items():
        xr = face if side == "right" else face - plate
        ax.add_patch(Rectangle((xr, zlo), plate, zhi - zlo, fc="0.7", ec="0.2", lw=1.0,
                               hatch="//", gid=f"jaw:{side}"))
        for r, p in zip(roles, pts):
            ax.plot([p[0], face], [p[1], p[1]], color="0.2", lw=2.0, solid_capstyle="butt")
        ax.annotate("", xy=(face + sgn * (plate + 0.07 * span), (zlo + zhi) / 2),
                    xytext=(face + sgn * (plate + 0.01 * span), (zlo + zhi) / 2),
                    arrowprops=dict(arrowstyle="<-", color="0.3"))
    placed: list[np.ndarray] = []
    for role in ROLES:
        p = tips[role]
        if not np.isfinite(p[0]):
            continue
        ax.plot(*p, marker="o", ms=7, color=_ROLE_COLOR[role], mec="black", ls="none",
                gid=f"tip:{role}", label=f"{_ROLE_LABEL[role]}  ({p[0]:.1f}, {p[1]:.1f}) mm")
        dx = 0.035 * span * (1 if role in ("A", "B") else -1)
        q = np.array([p[0] + dx, p[1] + 0.03 * span])
        # two tips a few mm apart (A and B on one edge): the second label goes below its tip
        if any(np.hypot(*(q - r)) < 0.06 * span for r in placed):
            q = np.array([p[0] + dx, p[1] - 0.07 * span])
        placed.append(q)
        ax.text(q[0], q[1], _ROLE_LABEL[role], fontsize=10, weight="bold",
                color=_ROLE_COLOR[role], ha="center")
    ax.set_aspect("equal")
    ax.set_xlim(x0, x1)
    ax.set_ylim(-0.05 * span, float(zs.max()) + 0.15 * span)
    ax.set_xlabel("x (mm), P at the origin")
    ax.set_ylabel("z (mm) above the table")
    deg = math.degrees(th)
    ax.set_title(f"{problem.name}, {design.method}: θ = {deg:.1f}°"
                 + (" (θ_d)" if abs(th - problem.theta_d) < 1e-9 else ""), fontsize=10)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=3, fontsize=7,
              frameon=False)
    return ax


def plot_design_pair(problem: Problem, design: Design, *, fig: "Figure | None" = None
                     ) -> "Figure":
    """:func:`plot_design` at θ = 0 and at θ_d, side by side; returns the figure."""
    if fig is None:
        import matplotlib.pyplot as plt

        fig = plt.figure(figsize=(12.0, 6.0), layout="constrained")
    a0, a1 = fig.subplots(1, 2)
    plot_design(problem, design, theta_deg=0.0, ax=a0)
    plot_design(problem, design, ax=a1)
    return fig


# ---------------------------------------------------------------- feasible region
def feasible_region(problem: Problem, *, n: int = 70, d_A_prime: Any = None, d_A: Any = None,
                    resolution_deg: float | None = None) -> dict[str, np.ndarray]:
    """The toppling pairs (d_A', d_A) that pass every pair condition of the certificate.

    Brute force on an ``n x n`` grid: the pushing phase, θ_d < θ_T, θ_d < θ_E, (15),
    (16) and A' on e_n, with the certificate's functions, grid and friction values.
    By default d_A' runs over (0, min V_n) (A' must stay on e_n) and d_A over
    (0, max V) (A must not pass over the part); ``d_A_prime`` / ``d_A`` (mm, 1-D) give
    the grid axes instead.

    Returns
    -------
    dict
        ``d_A_prime`` (n,), ``d_A`` (n,) in mm; ``feasible`` (n_A, n_A') bool;
        ``margin_mm`` (n_A, n_A'): the smallest mm slack of those conditions (NaN where
        infeasible).
    """
    from .certificate import DEFAULT_RESOLUTION_DEG, _PAIR_CONDITIONS, _pair_conditions
    from .offset import theta_grid

    res = DEFAULT_RESOLUTION_DEG if resolution_deg is None else float(resolution_deg)
    th = theta_grid(problem.theta_d, res)
    V = vertex_functions(problem, th)
    n = int(n)
    if n < 2:
        raise GripAlignError(f"n: need at least 2 grid points, got {n}")
    ap_max, a_max = float(V[:, -1].min()), float(V.max())
    ap = np.linspace(ap_max / n, ap_max * (1 - 0.5 / n), n) if d_A_prime is None \
        else _as_1d(d_A_prime, "d_A_prime")
    a = np.linspace(a_max / n, a_max * (1 - 0.5 / n), n) if d_A is None else _as_1d(d_A, "d_A")
    AP, A = np.meshgrid(ap, a)
    pc = _pair_conditions(problem, A.ravel(), AP.ravel(), th, problem.friction.grid())
    ok = np.ones(A.size, dtype=bool)
    for name in _PAIR_CONDITIONS:
        ok &= pc[name][0] > 0
    mm = np.min([pc[k][0] for k in ("pushing phase", "toppling (15)", "toppling (16)",
                                    "A' on e_n")], axis=0)
    return {"d_A_prime": ap, "d_A": a, "feasible": ok.reshape(A.shape),
            "margin_mm": np.where(ok, mm, np.nan).reshape(A.shape)}


def _pair_of(x: Any) -> tuple[float, float]:
    if isinstance(x, Design):
        h = x.heights
        return h["d_A_prime"], h["d_A"]
    if isinstance(x, Mapping):
        return float(x["d_A_prime"]), float(x["d_A"])
    a = np.asarray(x, dtype=float)
    if a.shape != (2,):
        raise GripAlignError("optimum: expected a Design, {d_A_prime, d_A} or (d_A', d_A)")
    return float(a[0]), float(a[1])


def _best_half_widths(designs: Sequence[Design], pairs: np.ndarray) -> np.ndarray:
    """Per (d_A', d_A) row of ``pairs``, the largest certified half-width among the designs
    that use it (NaN where none has a window)."""
    best = np.full(len(pairs), np.nan)
    for d in designs:
        c = d.certificate
        if c is None or c.offset_window_mm is None:
            continue
        k = np.flatnonzero(np.all(pairs == np.array(_pair_of(d)), axis=1))
        if k.size:
            best[k[0]] = np.fmax(best[k[0]], c.half_width_mm)
    return best


def plot_feasible_region(problem: Problem, *, sample: "SampleResult | None" = None,
                         optimum: Any = None, optimum_label: str = "optimum", n: int = 70,
                         region: Mapping | None = None, ax: "Axes | None" = None) -> "Axes":
    """The toppling pairs that work, in the (d_A', d_A) plane, shaded by their margin.

    Parameters
    ----------
    problem : Problem
    sample : SampleResult, optional
        The sampler's run: its candidate pairs (grey dots, from
        :func:`sampler.sample_points` at the run's k) and the pairs of its solutions
        (circles), filled by the best offset-window half-width of the solutions on each
        pair when the run was ranked (the window needs the fixturing tips, so it exists
        only where a whole design does).
    optimum : Design, mapping or (d_A', d_A), optional
        Marked with a star, labelled ``optimum_label``.
    n : int
        Grid points per axis (:func:`feasible_region`).
    region : mapping, optional
        A precomputed :func:`feasible_region` result.
    ax : matplotlib Axes, optional

    Returns
    -------
    Axes
        The image (gid ``"region"``) is shaded by ``margin_mm`` of the pair conditions
        (the offset window needs fixturing tips too, so it is not a property of the pair);
        grey where some condition fails.  Points: gids ``"sample:candidates"``,
        ``"sample:solutions"``, ``"sample:half_width"`` (a scatter), ``"optimum"``.
    """
    import matplotlib.pyplot as plt

    ax = _new_ax(ax, (8.5, 6.0))
    reg = feasible_region(problem, n=n) if region is None else region
    ap, a, m = reg["d_A_prime"], reg["d_A"], reg["margin_mm"]
    dx, dy = ap[1] - ap[0], a[1] - a[0]
    ext = (ap[0] - dx / 2, ap[-1] + dx / 2, a[0] - dy / 2, a[-1] + dy / 2)
    ax.imshow(np.where(reg["feasible"], np.nan, 1.0), origin="lower", extent=ext, aspect="auto",
              cmap="Greys", vmin=0, vmax=5, interpolation="nearest", gid="infeasible")
    im = ax.imshow(m, origin="lower", extent=ext, aspect="auto", cmap="viridis",
                   interpolation="nearest", gid="region")
    if np.any(reg["feasible"]):
        plt.colorbar(im, ax=ax, label="margin_mm of the toppling pair (mm)")
    if sample is not None:
        from .sampler import sample_points

        pts = sample_points(problem, sample.stats.k)
        AP, A = np.meshgrid(pts["A_prime"].z, pts["A"].z)
        ax.plot(AP.ravel(), A.ravel(), ls="none", marker=".", ms=3, color="0.45",
                gid="sample:candidates", label=f"sampled pairs (k = {sample.stats.k})")
        sol = np.unique(np.array([_pair_of(d) for d in sample.designs]).reshape(-1, 2), axis=0)
        ax.plot(sol[:, 0], sol[:, 1], ls="none", marker="o", ms=5, mfc="none", mec="black",
                mew=1.2, gid="sample:solutions", label="pairs of the sampler's solutions")
        best = _best_half_widths(sample.designs, sol)
        if np.any(np.isfinite(best)):
            sc = ax.scatter(sol[:, 0], sol[:, 1], c=best, cmap="autumn_r", s=22, zorder=3,
                            edgecolors="black", linewidths=0.6, gid="sample:half_width")
            plt.colorbar(sc, ax=ax, label="best offset-window half-width of the\n"
                                          "sampler's designs on the pair (mm)")
    if optimum is not None:
        p = _pair_of(optimum)
        ax.plot(*p, ls="none", marker="*", ms=17, mfc="deepskyblue", mec="black", gid="optimum",
                label=f"{optimum_label} ({p[0]:.2f}, {p[1]:.2f}) mm")
    ax.set_xlim(ext[0], ext[1])
    ax.set_ylim(ext[2], ext[3])
    ax.set_xlabel("d_A' : height of the pushing tip A' (mm)")
    ax.set_ylabel("d_A : height of the toppling tip A (mm)")
    ax.set_title(f"{problem.name}: toppling pairs that pass every pair condition")
    if sample is not None or optimum is not None:
        ax.legend(loc="lower right", fontsize=8, framealpha=0.9)
    return ax


# ---------------------------------------------------------------- data-driven figures
def _as_1d(x: Any, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float).ravel()
    if a.size == 0:
        raise GripAlignError(f"{name}: expected a non-empty array")
    return a


def pareto_mask(window_mm: Any, closure_margin: Any) -> np.ndarray:
    """Points not dominated when both figures are to be maximised (bool array)."""
    w, c = _as_1d(window_mm, "window_mm"), _as_1d(closure_margin, "closure_margin")
    ok = np.isfinite(w) & np.isfinite(c)
    keep = ok.copy()
    for i in np.flatnonzero(ok):
        dom = ok & (w >= w[i]) & (c >= c[i]) & ((w > w[i]) | (c > c[i]))
        keep[i] = not dom.any()
    return keep


def plot_pareto(window_mm: Any, closure_margin: Any, *, labels: Sequence[str] | None = None,
                ax: "Axes | None" = None) -> "Axes":
    """Offset-window half-width against closure margin, with the non-dominated front.

    Parameters
    ----------
    window_mm : array (N,)
        Offset-window half-widths (mm).
    closure_margin : array (N,)
        Form-closure margins (dimensionless, at most 0.25).
    labels : sequence of str, optional
        A name per point (annotated).
    ax : matplotlib Axes, optional

    Returns
    -------
    Axes
        gids ``"points"`` (all) and ``"front"`` (the non-dominated points, sorted by
        closure margin).
    """
    ax = _new_ax(ax, (7.0, 5.0))
    w, c = _as_1d(window_mm, "window_mm"), _as_1d(closure_margin, "closure_margin")
    if w.size != c.size:
        raise GripAlignError(f"closure_margin: {c.size} values for {w.size} windows")
    if labels is not None and len(labels) != w.size:
        raise GripAlignError(f"labels: {len(labels)} labels for {w.size} points")
    keep = pareto_mask(w, c)
    ax.plot(c, w, ls="none", marker="o", ms=4, color="0.6", gid="points", label="designs")
    o = np.argsort(c[keep])
    ax.plot(c[keep][o], w[keep][o], marker="o", ms=6, color="tab:red", lw=1.5,
            drawstyle="steps-post", gid="front", label="Pareto front")
    if labels is not None:
        for x, y, s in zip(c, w, labels):
            ax.annotate(s, (x, y), xytext=(4, 4), textcoords="offset points", fontsize=8)
    ax.set_xlabel("closure margin (dimensionless, 0.25 best)")
    ax.set_ylabel("offset-window half-width (mm)")
    ax.set_title("robustness trade-off")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return ax


def plot_alignability_map(theta_d_deg: Any, half_width_mm: Any, limiting: Sequence[str | None]
                          | None = None, *, ax: "Axes | None" = None) -> "Axes":
    """Best offset-window half-width over the desired rotation θ_d.

    Parameters
    ----------
    theta_d_deg : array (N,)
        Desired rotations (deg).
    half_width_mm : array (N,)
        Best half-width found at each θ_d (mm); NaN (or <= 0) where no design exists.
    limiting : sequence of str or None, optional
        Per θ_d, the name of the condition that rules out every design (e.g.
        ``"toppling (15)"``); ``None``/"" where a design exists.  Shown as coloured
        markers on the θ axis with a legend entry per name.
    ax : matplotlib Axes, optional

    Returns
    -------
    Axes
        gids ``"half_width"`` and ``"limiting:<name>"``.
    """
    ax = _new_ax(ax, (8.0, 4.5))
    t, h = _as_1d(theta_d_deg, "theta_d_deg"), _as_1d(half_width_mm, "half_width_mm")
    if t.size != h.size:
        raise GripAlignError(f"half_width_mm: {h.size} values for {t.size} angles")
    o = np.argsort(t)
    t, h = t[o], h[o]
    has = np.isfinite(h) & (h > 0)
    ax.plot(t, np.where(has, h, np.nan), marker="o", ms=4, color="tab:blue", lw=1.5,
            gid="half_width", label="best half-width")
    if limiting is not None:
        if len(limiting) != o.size:
            raise GripAlignError(f"limiting: {len(limiting)} names for {o.size} angles")
        lim = [limiting[i] or "" for i in o]
        names = [s for s in dict.fromkeys(lim) if s]
        markers = "sXD^v<>p"
        for k, name in enumerate(names):
            sel = np.array([s == name for s in lim])
            ax.plot(t[sel], np.zeros(sel.sum()), ls="none", marker=markers[k % len(markers)],
                    ms=8, color=f"C{(k + 1) % 10}", clip_on=False, gid=f"limiting:{name}",
                    label=f"no design: {name}")
    ax.set_ylim(bottom=0)
    ax.set_xlabel("desired rotation θ_d (deg)")
    ax.set_ylabel("offset-window half-width (mm)")
    ax.set_title("alignability map")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return ax


def plot_success_rate(curves: Mapping[str, tuple[Any, Any]], *,
                      model_windows: Mapping[str, tuple[float, float]] | None = None,
                      threshold: float = 0.95, ax: "Axes | None" = None) -> "Axes":
    """Simulated success rate against gripper height offset (the paper's Fig. 16).

    Parameters
    ----------
    curves : mapping
        Design name -> ``(offsets_mm, success_rate)``, arrays of equal length; success
        rates as fractions in [0, 1].
    model_windows : mapping, optional
        Design name -> the model's offset window ``(lo, hi)`` (mm), drawn as a bar in the
        curve's colour under the axis title.
    threshold : float
        Success-rate line drawn for the simulated window (DESIGN.md: 95 %).
    ax : matplotlib Axes, optional

    Returns
    -------
    Axes
        gids ``"rate:<name>"`` and ``"window:<name>"``; y in percent.
    """
    ax = _new_ax(ax, (8.0, 4.8))
    if not curves:
        raise GripAlignError("curves: expected at least one design")
    names = list(curves)
    for k, name in enumerate(names):
        x, y = (_as_1d(v, f"curves[{name!r}]") for v in curves[name])
        if x.size != y.size:
            raise GripAlignError(f"curves[{name!r}]: {x.size} offsets, {y.size} rates")
        if np.any((y < 0) | (y > 1)):
            raise GripAlignError(f"curves[{name!r}]: success rates must be fractions in [0, 1]")
        o = np.argsort(x)
        ax.plot(x[o], 100 * y[o], marker="os^Dv"[k % 5], ms=5, lw=1.5, color=f"C{k % 10}",
                gid=f"rate:{name}", label=name)
    if model_windows:
        for k, name in enumerate(names):
            if name not in model_windows:
                continue
            lo, hi = (float(v) for v in model_windows[name])
            y = 104 + 3.5 * k
            ax.plot([lo, hi], [y, y], lw=4, color=f"C{k % 10}", solid_capstyle="butt",
                    gid=f"window:{name}", clip_on=False)
        ax.text(0.01, 0.995, "bars: model offset window", transform=ax.transAxes, fontsize=7,
                va="top", color="0.3")
    ax.axhline(100 * threshold, color="0.4", ls=":", lw=1)
    ax.set_ylim(0, 106 + 3.5 * max(len(names), 1) if model_windows else 104)
    ax.set_xlabel("gripper height offset δ (mm)")
    ax.set_ylabel("success rate (%)")
    ax.set_title("alignment success against height offset")
    ax.grid(alpha=0.3)
    # outside the axes: the curves fill the whole plot from 0 % to 100 %
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    return ax


# ---------------------------------------------------------------- result objects
def plot_pareto_front(front: "ParetoFront", *, ax: "Axes | None" = None) -> "Axes":
    """:func:`plot_pareto` of a :func:`tradeoffs.pareto_front` result.

    The points are the front's certified designs (half-width in mm against closure
    margin); the largest half-width is the optimiser's design.
    """
    ax = plot_pareto(front.half_width_mm, front.closure_margin, ax=ax)
    # every point of a ParetoFront is on the front: the grey "designs" entry would repeat it
    lines_by_gid(ax)["points"].set_label("_nolegend_")
    k = int(np.argmax(front.half_width_mm))
    ax.annotate("optimiser's design", (front.closure_margin[k], front.half_width_mm[k]),
                xytext=(8, -14), textcoords="offset points", fontsize=8)
    ax.set_title("offset window against closure margin (certified designs)")
    ax.legend(loc="upper right", fontsize=8)
    return ax


def plot_map(amap: "AlignabilityMap", *, ax: "Axes | None" = None) -> "Axes":
    """:func:`plot_alignability_map` of a :func:`tradeoffs.alignability_map` result.

    Angles without a design (half-width 0) are marked on the θ axis by what rules them
    out; θ_C is drawn as a vertical line.  Where a design exists the map's ``limiting``
    names the binding conditions, which are not drawn.
    """
    hw = np.asarray(amap.half_width_mm, dtype=float)
    lim = [s if h <= 0 else None for s, h in zip(amap.limiting, hw)]
    ax = plot_alignability_map(amap.theta_d_deg, hw, lim, ax=ax)
    _mark_angles(ax, [("θ_C", amap.theta_C_deg)], amap.theta_l_deg)
    ax.set_xlim(0, amap.theta_l_deg)
    return ax


def plot_sweeps(sweeps: "Mapping[str, SweepResult]", *,
                model_windows: Mapping[str, tuple[float, float]] | None = None,
                ax: "Axes | None" = None) -> "Axes":
    """:func:`plot_success_rate` of simulated sweeps (:func:`sim.sweep`), one per design.

    Parameters
    ----------
    sweeps : mapping
        Design name -> SweepResult; its offsets (mm) and strict success rates are drawn.
    model_windows : mapping, optional
        Design name -> the certificate's offset window (mm).
    ax : matplotlib Axes, optional
    """
    if not sweeps:
        raise GripAlignError("sweeps: expected at least one design")
    curves = {name: (s.offsets, s.success_rate) for name, s in sweeps.items()}
    ax = plot_success_rate(curves, model_windows=model_windows, ax=ax)
    trials = sorted({s.trials for s in sweeps.values()})
    ax.set_title("simulated success against height offset ("
                 + "/".join(map(str, trials)) + " trials per offset)")
    return ax
