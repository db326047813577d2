"""Physics check: rigid-body simulation of the jaws closing on the part (issue 5).

Engines: pymunk (Chipmunk2D, planar; the default) and MuJoCo, behind one interface,
:func:`simulate`.  Outcomes are judged from geometry (part pose and tip positions).
"""

from .core import ENGINES, OUTCOMES, SimResult, Trajectory, draw_friction, simulate

__all__ = ["ENGINES", "OUTCOMES", "SimResult", "Trajectory", "draw_friction", "simulate"]
