"""One simulated trial: close the jaws until they stall, lift, judge the outcome from geometry.

Engine-neutral: the engines (``_pymunk``, ``_mujoco``) build a world from a
:class:`~gripalign_opt.sim._scene.Scene` and expose ``step``, ``state``, ``set_lift_speed``.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..design import Design
from ..errors import GripAlignError
from ..problem import Problem
from ._scene import Scene, build_scene, part_vertices, tip_gaps

__all__ = ["OUTCOMES", "SimResult", "Trajectory", "simulate", "ENGINES", "draw_friction"]

#: Outcomes of a trial (issue 5).
OUTCOMES = ("success", "shifted", "dropped", "jam", "no rotation", "wrong orientation",
            "ejected")
ENGINES = ("pymunk", "mujoco")
#: Engines ``simulate`` accepts; "mujoco3d" is the 3D model of Experiment 2 (yaw error).
_ALL_ENGINES = ENGINES + ("mujoco3d",)

CONTACT_TOL_MM = 0.05    # a tip within this gap of the part touches it (geometry)
NO_ROTATION_DEG = 1.0    # stalled below this angle: the part never toppled
SHIFT_MM = 0.2           # part motion relative to the jaws during the lift that counts
SHIFT_DEG = 0.5


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Sampled motion of one trial (every ``record_dt`` s).

    ``x``, ``z`` the COM (mm), ``theta_deg`` the part angle, ``right_x`` / ``left_x`` the jaw
    reference points (mm), ``lift`` the gripper height above its start (mm).  ``scene`` is
    what the animation needs to draw the part and the tips.
    """

    t: np.ndarray
    x: np.ndarray
    z: np.ndarray
    theta_deg: np.ndarray
    right_x: np.ndarray
    left_x: np.ndarray
    lift: np.ndarray
    scene: Scene = field(repr=False)

    def to_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k).tolist()
                for k in ("t", "x", "z", "theta_deg", "right_x", "left_x", "lift")}


@dataclass(frozen=True, eq=False)
class SimResult:
    """The outcome of one simulated trial.

    Attributes
    ----------
    outcome : str
        One of :data:`OUTCOMES`.
    final_theta_deg : float
        Part angle when the jaws stalled (or when the trial ended), degrees.
    stall_time_s : float or None
        Simulated time at which the jaws stalled; None if they never did.
    held : bool
        The part left the table with the gripper when lifted.
    contacts : tuple of str
        Tips touching the part at the stall (judged from geometry).
    max_theta_deg : float
        Largest angle reached while closing.
    p_lift_mm : float
        Height of the pivot P above the table at the stall (0 = P on the table).
    shift_mm, shift_deg : float or None
        How far the part moved relative to the jaws during the lift.
    lifted_theta_deg : float or None
        Part angle after the lift (degrees).
    lifted_contacts : tuple of str
        Tips touching the part after the lift.
    lifted_within_tolerance : bool
        The angle after the lift is within the orientation tolerance of theta_d.
    """

    outcome: str
    final_theta_deg: float
    stall_time_s: float | None
    held: bool
    engine: str
    offset_mm: float
    mu_s: float
    mu_t: float
    contacts: tuple[str, ...]
    max_theta_deg: float
    p_lift_mm: float
    shift_mm: float | None = None
    shift_deg: float | None = None
    lifted_theta_deg: float | None = None
    lifted_contacts: tuple[str, ...] = ()
    lifted_within_tolerance: bool = False
    trajectory: Trajectory | None = field(default=None, repr=False)

    @property
    def success(self) -> bool:
        return self.outcome == "success"

    @property
    def settled(self) -> bool:
        """Success, or shifted into the four-tip pocket within the tolerance when lifted."""
        return self.outcome == "success" or (self.outcome == "shifted"
                                             and len(self.lifted_contacts) == 4
                                             and self.lifted_within_tolerance)

    def to_dict(self) -> dict[str, Any]:
        d = {k: getattr(self, k) for k in ("outcome", "final_theta_deg", "stall_time_s", "held",
                                           "engine", "offset_mm", "mu_s", "mu_t",
                                           "max_theta_deg", "p_lift_mm", "shift_mm",
                                           "shift_deg", "lifted_theta_deg")}
        d["contacts"] = list(self.contacts)
        d["lifted_contacts"] = list(self.lifted_contacts)
        d["settled"] = self.settled
        d["trajectory"] = None if self.trajectory is None else self.trajectory.to_dict()
        return d


def draw_friction(problem: Problem, rng: np.random.Generator) -> tuple[float, float]:
    """``(mu_s, mu_t)`` drawn uniformly inside the problem's friction bounds."""
    f = problem.friction
    return float(rng.uniform(0.0, f.mu_s_max)), float(rng.uniform(f.mu_t_min, f.mu_t_max))


def make_world(engine: str, scene: Scene, **opts: Any):
    """The engine's world for ``scene`` (imports the engine lazily)."""
    if engine == "pymunk":
        from ._pymunk import PymunkWorld

        return PymunkWorld(scene, **opts)
    if engine == "mujoco":
        from ._mujoco import MujocoWorld

        return MujocoWorld(scene, **opts)
    if engine == "mujoco3d":
        from ._mujoco3d import Mujoco3DWorld

        return Mujoco3DWorld(scene, **opts)
    raise GripAlignError(f"engine: expected one of {', '.join(ENGINES)}, got {engine!r}")


def simulate(problem: Problem, design: Design, *, offset_mm: float = 0.0,
             engine: str = "pymunk", mu_s: float | None = None, mu_t: float | None = None,
             seed: int | None = None, trajectory: bool = False, tip_radius: float = 0.5,
             force_weights: float | None = None, speed: float = 10.0, thickness: float = 10.0,
             density: float = 2.7e-3, lift_mm: float = 3.0, engine_options: dict | None = None
             ) -> SimResult:
    """Simulate the jaws closing on the part with the gripper shifted by ``offset_mm``.

    The part starts at rest at theta = 0; the jaws start open (A' 0.5 mm from the part, A
    3 mm) and close, each pushed by ``force_weights`` times the part's weight with damping
    for a free speed of ``speed`` mm/s, so that they stall on a jammed part.  After the
    stall the gripper lifts ``lift_mm`` (plus ``-offset_mm`` below 0, the drop into the
    pocket) and the part is judged held, shifted or dropped.

    Parameters
    ----------
    problem, design
        The task and the jaw design (contacts at theta_d, canonical frame).
    offset_mm : float
        Height offset delta of the whole gripper (mm).
    engine : {"pymunk", "mujoco", "mujoco3d"}
        "mujoco3d" is the 3D model of Experiment 2 (give ``engine_options={"yaw_deg": ...}``).
    mu_s, mu_t : float, optional
        Part-table and part-tip friction; each one not given is drawn uniformly inside the
        problem's bounds from ``seed``.
    seed : int, optional
    trajectory : bool
        Record the motion (for plots and animations).
    tip_radius : float
        Radius of the round tips (mm); each tip centre sits this far off its design contact
        point along the edge normal, so the tips touch at the design points at theta_d.
    force_weights, speed, thickness, density, lift_mm
        Drive force (part weights; default the model's ``problem.jaw_force_weights``),
        free jaw speed (mm/s), plate thickness (mm), density (g/mm^3), lift height (mm;
        held means at least half of it above the table at the end).
    engine_options : dict, optional
        Passed to the engine's world (e.g. ``dt``).

    Returns
    -------
    SimResult

    Examples
    --------
    >>> from gripalign_opt import load_problem, example_design
    >>> p = load_problem("fig11")
    >>> r = simulate(p, example_design("fig12"), mu_s=0.1, mu_t=0.05)
    >>> r.outcome, round(r.final_theta_deg)
    ('success', 25)
    """
    if not isinstance(offset_mm, (int, float)) or not math.isfinite(offset_mm):
        raise GripAlignError(f"offset_mm: expected a finite number of mm, got {offset_mm!r}")
    if engine not in _ALL_ENGINES:
        raise GripAlignError(f"engine: expected one of {', '.join(_ALL_ENGINES)}, "
                             f"got {engine!r}")
    if design.problem is not problem and design.problem.to_dict() != problem.to_dict():
        raise GripAlignError("design: it belongs to another problem than the one given")
    if force_weights is None:
        force_weights = problem.jaw_force_weights
    rng = np.random.default_rng(seed)
    ds, dt_ = draw_friction(problem, rng)
    mu_s = ds if mu_s is None else mu_s
    mu_t = dt_ if mu_t is None else mu_t
    scene = build_scene(problem, design, offset_mm=float(offset_mm), mu_s=mu_s, mu_t=mu_t,
                        tip_radius=tip_radius, thickness=thickness, density=density,
                        force_weights=force_weights, speed=speed,
                        # a yawed pin meets the prism's corner early: start the jaws wider
                        **({"gap_left": 2.0, "gap_right": 4.0} if engine == "mujoco3d" else {}))
    opts = dict(engine_options or {})

    def trial(**more) -> SimResult:
        return run_trial(make_world(engine, scene, **dict(opts, **more)), scene, problem,
                         offset_mm=float(offset_mm), lift_mm=lift_mm, record=trajectory)

    try:
        return trial()
    except Exception as exc:
        if engine != "mujoco" or opts.get("multiccd") is False:
            raise
        from ._mujoco import multiccd_abort

        if not multiccd_abort(exc):
            raise
    # MuJoCo's multi-contact collision aborted a step: the trial again, single-contact
    # (a random part's design crashed at every offset and friction tried, 0 and +1.19 mm)
    return trial(multiccd=False)


def run_trial(world, scene: Scene, problem: Problem, *, offset_mm: float = 0.0,
              lift_mm: float = 3.0, lift_speed: float = 10.0, hold_s: float = 0.2,
              stall_s: float = 0.1, record: bool = False, record_dt: float = 0.01
              ) -> SimResult:
    """Run the closing, stall and lift phases in ``world`` and classify the outcome."""
    chunk = max(1, int(round(record_dt / world.dt)))
    sep0 = scene.jaws[0].x0 - scene.jaws[1].x0
    # time for the jaws to pass through each other entirely: nothing can stall them later
    width = float(np.ptp(scene.vertices[:, 0]))
    t_close = (sep0 + width) / (2 * scene.speed) + 1.0
    rows: list[tuple] = []

    def log(s):
        if record:
            rows.append((s["t"], s["pos"][0], s["pos"][1], math.degrees(s["angle"]),
                         s["jaw_x"][1], s["jaw_x"][-1], s["lift"]))

    s = world.state()
    log(s)
    th_max, stall_t = 0.0, None
    # stalled: over the last stall_s the jaws and the part stayed within what creeping at
    # 2 % of the closing speed (0.3 deg/s) would cover.  A range, not the velocities: MuJoCo
    # 4.2's multi-contact pins chatter (0.02 deg, 0.01 mm) and never read still
    n_quiet = max(1, int(math.ceil(stall_s / (chunk * world.dt))))
    reach = 0.02 * scene.speed * n_quiet * chunk * world.dt
    turn = math.radians(0.3) * n_quiet * chunk * world.dt
    recent: deque = deque(maxlen=n_quiet + 1)
    while world.time < t_close:
        world.step(chunk)
        s = world.state()
        log(s)
        th_max = max(th_max, s["angle"])
        recent.append((*s["jaw_x"].values(), *s["pos"], s["angle"]))
        if len(recent) == recent.maxlen:
            span = np.ptp(np.array(recent), axis=0)
            if (span[:-3].max() < reach and float(np.hypot(*span[-3:-1])) < reach
                    and span[-1] < turn):
                stall_t = s["t"] - n_quiet * chunk * world.dt
                break
        if not np.all(np.isfinite(s["pos"])) or abs(s["pos"][0] - scene.com[0]) > 5 * width:
            break
    theta = math.degrees(s["angle"])
    gaps = (world.tip_gaps(s) if hasattr(world, "tip_gaps")
            else tip_gaps(scene, s["pos"], s["angle"], s["jaw_x"], s["lift"]))
    contacts = tuple(r for r, g in gaps.items() if g < CONTACT_TOL_MM)
    W = part_vertices(scene, s["pos"], s["angle"])
    p_lift = float(W[0, 1])
    td = problem.theta_d_deg
    tol = math.degrees(problem.orientation_tolerance)
    th_max_deg = math.degrees(th_max)
    common = dict(engine=world.engine, offset_mm=offset_mm, mu_s=scene.mu_s, mu_t=scene.mu_t,
                  max_theta_deg=th_max_deg, p_lift_mm=p_lift)

    def done(outcome, held=False, shift=None, shift_deg=None, lifted=None):
        traj = None
        if record:
            a = np.array(rows, dtype=float).T
            traj = Trajectory(*a, scene=scene)
        extra = {}
        if lifted is not None:
            extra = dict(lifted_theta_deg=lifted[0], lifted_contacts=lifted[1],
                         lifted_within_tolerance=abs(lifted[0] - td) <= tol)
        return SimResult(outcome, theta, stall_t, held, contacts=contacts, shift_mm=shift,
                         shift_deg=shift_deg, trajectory=traj, **extra, **common)

    right = any(r in contacts for r in ("A", "B"))
    left = any(r in contacts for r in ("A_prime", "B_prime"))
    if stall_t is None or not (right and left):
        return done("ejected")
    if abs(theta - td) > tol:
        if theta > td + tol or theta < -tol or th_max_deg > td + tol:
            return done("wrong orientation")
        return done("no rotation" if theta < NO_ROTATION_DEG else "jam")

    # lift: the part should rise with the jaws without moving in them
    ref0 = np.array([s["jaw_x"][1], s["lift"]])
    rel0, ang0 = s["pos"] - ref0, s["angle"]
    world.set_lift_speed(lift_speed)
    # below 0 the pocket is -offset lower in the jaws: lift that much more, so that a part
    # that drops into it ends lift_mm above the table (tall_thin at -2 mm was "dropped"
    # with all four tips on it, 1 mm up after a 3 mm lift)
    n_lift = int(round((lift_mm + max(0.0, -offset_mm)) / lift_speed / world.dt))
    world.step(n_lift)
    world.set_lift_speed(0.0)
    world.step(int(round(hold_s / world.dt)))
    s2 = world.state()
    log(s2)
    W2 = part_vertices(scene, s2["pos"], s2["angle"])
    held = float(W2[:, 1].min()) > 0.5 * lift_mm
    rel = s2["pos"] - np.array([s2["jaw_x"][1], s2["lift"]])
    shift = float(np.hypot(*(rel - rel0)))
    shift_deg = abs(math.degrees(s2["angle"] - ang0))
    g2 = (world.tip_gaps(s2) if hasattr(world, "tip_gaps")
          else tip_gaps(scene, s2["pos"], s2["angle"], s2["jaw_x"], s2["lift"]))
    lifted = (math.degrees(s2["angle"]), tuple(r for r, g in g2.items() if g < CONTACT_TOL_MM))
    if not held:
        return done("dropped", False, shift, shift_deg, lifted)
    if shift > SHIFT_MM or shift_deg > SHIFT_DEG:
        return done("shifted", True, shift, shift_deg, lifted)
    return done("success", True, shift, shift_deg, lifted)
