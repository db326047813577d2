"""Figures of the physics check: the Fig. 16 sweep and an animation of one trial."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .core import SimResult
from .sweep import SweepResult

__all__ = ["plot_sweep", "animate_trial"]


def plot_sweep(result: SweepResult, *, ax=None, model_window_mm: tuple[float, float] | None = None,
               label: str | None = None):
    """Success rate against offset (the paper's Fig. 16); returns the axes.

    Draws the strict success rate and the "settled" rate (success or shifted into the
    four-tip pocket); the model's window, when given, as a shaded band.
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 3.5))
    o = result.offsets
    ax.plot(o, 100 * result.success_rate, "o-", label=(label or "") + " success")
    ax.plot(o, 100 * result.settled_rate, "s--", ms=4, alpha=0.7,
            label=(label or "") + " success or settled when lifted")
    if model_window_mm is not None:
        ax.axvspan(*model_window_mm, color="0.85", zorder=0, label="model window")
    ax.axhline(95, color="0.5", lw=0.8, ls=":")
    ax.set_xlabel("gripper height offset δ (mm)")
    ax.set_ylabel("trials (%)")
    ax.set_ylim(-3, 103)
    ax.set_title(f"{result.trials} trials per offset ({result.engine})")
    ax.legend(fontsize=7, loc="best")
    return ax


def animate_trial(result: SimResult, path: str, *, fps: int = 25, every: int = 2) -> Any:
    """Write an animation (GIF via Pillow) of a trial recorded with ``trajectory=True``.

    Returns the matplotlib animation object.
    """
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter
    from matplotlib.patches import Circle, Polygon

    from ..errors import GripAlignError
    from ._scene import part_vertices

    tr = result.trajectory
    if tr is None:
        raise GripAlignError("trajectory: simulate with trajectory=True to animate")
    sc = tr.scene
    fig, ax = plt.subplots(figsize=(5, 4))
    V = sc.vertices
    span = float(np.ptp(V[:, 0]))
    ax.set_xlim(V[:, 0].min() - 0.3 * span, V[:, 0].max() + 0.3 * span)
    ax.set_ylim(-5, V[:, 1].max() + 0.3 * span)
    ax.set_aspect("equal")
    ax.axhline(0, color="k", lw=1)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("z (mm) above the table")
    fig.subplots_adjust(left=0.16, bottom=0.14)
    part = Polygon(V, closed=True, fc="0.8", ec="k")
    ax.add_patch(part)
    tips = {}
    for jaw in sc.jaws:
        for role, (dx, z) in zip(jaw.roles, jaw.offsets):
            c = Circle((jaw.x0 + dx, z), max(sc.tip_radius, 0.01 * span),
                       color="C3" if jaw.side > 0 else "C0")
            ax.add_patch(c)
            tips[role] = (jaw.side, dx, z, c)
    text = ax.text(0.02, 0.95, "", transform=ax.transAxes, va="top", fontsize=8)
    frames = range(0, len(tr.t), max(1, every))

    def draw(i):
        W = part_vertices(sc, np.array([tr.x[i], tr.z[i]]), math.radians(tr.theta_deg[i]))
        part.set_xy(W)
        for side, dx, z, c in tips.values():
            x = (tr.right_x if side > 0 else tr.left_x)[i]
            c.center = (x + dx, z + tr.lift[i])
        text.set_text(f"t = {tr.t[i]:.2f} s  θ = {tr.theta_deg[i]:.1f}°  ({result.outcome})")
        return [part, text, *(c for *_, c in tips.values())]

    anim = FuncAnimation(fig, draw, frames=frames, blit=False)
    anim.save(path, writer=PillowWriter(fps=fps))
    plt.close(fig)
    return anim
