"""pymunk (Chipmunk2D) backend: the scene in the vertical plane, mm / g / s.

Why these settings: Chipmunk's default collision slop (0.1) is meant for pixels and would let
the tips sink a tenth of a millimetre, a sixth of the Fig. 12 window; it is set to 2 um.
The jaws are dynamic bodies (kinematic ones cannot stall) that slide on a horizontal groove
of a kinematic carriage (which later lifts the gripper), pushed by a constant force with
viscous damping: terminal speed ``speed``, stall force ``force``.  Their mass makes the
velocity time constant ``tau`` = m / c much longer than the step, so that the explicit
damping is stable and a stalled jaw presses with the full drive force.
"""

from __future__ import annotations


import numpy as np

from ._scene import G_MM_S2, Scene

_CAT_TABLE, _CAT_PART, _CAT_TIP = 0b001, 0b010, 0b100


class PymunkWorld:
    """One trial's world.  ``dt`` s, ``substeps`` solver steps per :meth:`step` call."""

    engine = "pymunk"

    def __init__(self, scene: Scene, *, dt: float = 5e-4, iterations: int = 30,
                 tau: float = 0.01, jaw_drive: bool = True, synchronized: bool = True,
                 lever_mm: float = 2000.0):
        import pymunk

        self.scene = scene
        self.dt = dt
        sp = self.space = pymunk.Space()
        sp.gravity = (0.0, -G_MM_S2)
        sp.iterations = iterations
        sp.collision_slop = 0.002
        sp.collision_bias = (1.0 - 0.2) ** 60  # close 20 % of an overlap per 1/60 s
        sp.idle_speed_threshold = 0.0
        sp.sleep_time_threshold = float("inf")

        table = pymunk.Poly(sp.static_body, [(-1e4, -50.0), (1e4, -50.0), (1e4, 0.0), (-1e4, 0.0)])
        table.friction = scene.mu_s
        table.elasticity = 0.0
        table.filter = pymunk.ShapeFilter(categories=_CAT_TABLE, mask=_CAT_PART)
        sp.add(table)

        part = self.part = pymunk.Body(scene.mass, scene.moment)
        part.position = tuple(scene.com)
        poly = pymunk.Poly(part, [tuple(v) for v in scene.vertices - scene.com])
        poly.friction = 1.0          # arbiter friction = product: mu_s with the table, mu_t with tips
        poly.elasticity = 0.0
        poly.filter = pymunk.ShapeFilter(categories=_CAT_PART, mask=_CAT_TABLE | _CAT_TIP)
        sp.add(part, poly)
        self.part_shape = poly

        car = self.carriage = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        car.position = (0.0, 0.0)
        sp.add(car)

        self.damping = scene.force / scene.speed
        m_jaw = tau * self.damping
        self.jaws, self.tip_shapes = {}, {}
        for jaw in scene.jaws:
            b = pymunk.Body(m_jaw, float("inf"))
            b.position = (jaw.x0, 0.0)
            b.velocity_func = _no_gravity
            sp.add(b)
            for role, (dx, z) in zip(jaw.roles, jaw.offsets):
                c = pymunk.Circle(b, scene.tip_radius, (float(dx), float(z)))
                c.friction = scene.mu_t
                c.elasticity = 0.0
                c.filter = pymunk.ShapeFilter(categories=_CAT_TIP, mask=_CAT_PART)
                sp.add(c)
                self.tip_shapes[c] = role
            groove = pymunk.GrooveJoint(car, b, (-1e4, 0.0), (1e4, 0.0), (0.0, 0.0))
            sp.add(groove)
            self.jaws[jaw.side] = b
        if synchronized and len(self.jaws) == 2:
            self._synchronize(car, lever_mm, m_jaw)
        self.drive = jaw_drive
        self.time = 0.0
        self.lift_speed = 0.0

    def _synchronize(self, car, L: float, m_jaw: float) -> None:
        """Couple the jaws like a parallel gripper's mechanism: x_R + x_L stays constant.

        A long light bar turns about the gripper centre; the right jaw follows its upper end
        and the left jaw its lower end horizontally (vertical grooves), so the two move by
        equal and opposite amounts for any bar angle.
        """
        import pymunk

        xr, xl = self.jaws[1].position.x, self.jaws[-1].position.x
        c = 0.5 * (xr + xl)
        # the bar's ends start below/above the jaw reference points: offset them sideways
        bar = pymunk.Body(0.01 * m_jaw, 0.01 * m_jaw * L * L)
        bar.position = (c, 0.0)
        bar.velocity_func = _no_gravity
        self.space.add(bar)
        self.space.add(pymunk.PivotJoint(car, bar, (c, 0.0), (0.0, 0.0)))
        for side, end in ((1, L), (-1, -L)):
            jb = self.jaws[side]
            dx = c - jb.position.x     # jaw-local x of the bar end at the start
            g = pymunk.GrooveJoint(jb, bar, (dx, -3 * L), (dx, 3 * L), (0.0, end))
            self.space.add(g)
        self.bar = bar

    # --------------------------------------------------------------- stepping
    def step(self, n: int = 1) -> None:
        F, c = self.scene.force, self.damping
        for _ in range(n):
            for side, b in self.jaws.items():
                # the right jaw (side +1) is pushed left
                fx = (-side * F if self.drive else 0.0) - c * b.velocity.x
                b.force = (fx, 0.0)
            self.carriage.velocity = (0.0, self.lift_speed)
            self.space.step(self.dt)
            self.time += self.dt

    def set_lift_speed(self, v: float) -> None:
        self.lift_speed = float(v)

    # --------------------------------------------------------------- state
    def state(self) -> dict:
        p = self.part
        return {"t": self.time, "pos": np.array(p.position), "angle": float(p.angle),
                "vel": np.array(p.velocity), "omega": float(p.angular_velocity),
                "jaw_x": {s: float(b.position.x) for s, b in self.jaws.items()},
                "jaw_v": {s: float(b.velocity.x) for s, b in self.jaws.items()},
                "lift": float(self.carriage.position.y)}

    def contact_forces(self) -> dict[str, np.ndarray]:
        """Force (g mm/s^2) on the part from each tip role and from the table, last step.

        Only for tests of the mechanics; outcomes never use engine contacts.
        """
        out: dict[str, np.ndarray] = {}

        def collect(arb):
            a, b = arb.shapes
            other = b if a is self.part_shape else a
            f = np.array(arb.total_impulse) / self.dt
            # total_impulse acts on the first shape of the arbiter
            if a is not self.part_shape:
                f = -f
            key = self.tip_shapes.get(other, "table")
            out[key] = out.get(key, 0.0) + f

        self.part.each_arbiter(collect)
        return out


def _no_gravity(body, gravity, damping, dt):
    import pymunk

    pymunk.Body.update_velocity(body, (0.0, 0.0), 1.0, dt)
