"""MuJoCo backend: the same planar scene, mm / g / s, behind the pymunk interface.

The part is an extruded prism (thickness ``thickness`` mm) on slide-x, slide-z and a hinge
about -y (so that a positive angle turns x toward z, as in the canonical frame); the tips are
pins (capsules along y) on two jaws that slide along x on a carriage, which slides along z to
lift.  The jaws are dynamic: a motor pushes each with the drive force and joint damping sets
the free speed (MuJoCo integrates joint damping implicitly); an equality constraint couples
them like a parallel gripper's mechanism (equal and opposite travel).  Friction is per pair:
all geoms have contype = conaffinity = 0 and every contact is an explicit ``<pair>``.

Why these settings: MuJoCo contacts are soft; the default time constant (20 ms) lets a
10-weight squeeze sink the tips by millimetres.  ``solref`` 2 ms with a 0.2 ms step and
``solimp`` close to 1 keep the penetration to micrometres (1 ms / 0.1 ms gives the same
Fig. 12 angles to 0.01 deg at twice the cost); elliptic cones with a high
``impratio`` keep a held part from creeping down under sustained friction.
"""

from __future__ import annotations

import numpy as np

from ._scene import G_MM_S2, Scene


def _xml(scene: Scene, *, dt: float, thickness: float, solref: float, impratio: float,
         multiccd: bool = True) -> str:
    V = scene.vertices - scene.com
    h = thickness / 2
    verts = " ".join(f"{x:.9g} {y:.9g} {z:.9g}" for x, z in V for y in (-h, h))
    c = scene.force / scene.speed
    m_jaw = 0.01 * c
    big = 1e4
    sr = f'solref="{solref:g} 1" solimp="0.99 0.999 0.0005 0.5 2"'
    tips, pairs = [], []
    for jaw in scene.jaws:
        name = "R" if jaw.side > 0 else "L"
        geoms = []
        for role, (dx, z) in zip(jaw.roles, jaw.offsets):
            L = thickness
            geoms.append(f'<geom name="tip_{role}" type="capsule" size="{scene.tip_radius:g}" '
                         f'fromto="{dx:.9g} {-L:g} {z:.9g} {dx:.9g} {L:g} {z:.9g}" '
                         f'contype="0" conaffinity="0"/>')
            pairs.append(f'<pair geom1="part" geom2="tip_{role}" condim="3" {sr} '
                         f'friction="{scene.mu_t:.9g} {scene.mu_t:.9g} 0 0 0"/>')
        tips.append(f"""
      <body name="jaw{name}" pos="{jaw.x0:.9g} 0 0" gravcomp="1">
        <inertial pos="0 0 0" mass="{m_jaw:.9g}" diaginertia="1 1 1"/>
        <joint name="jaw{name}" type="slide" axis="1 0 0" damping="{c:.9g}" range="-{big} {big}"/>
        {' '.join(geoms)}
      </body>""")
    eq = ""
    motors = "".join(f'<motor name="drive{("R" if j.side > 0 else "L")}" '
                     f'joint="jaw{("R" if j.side > 0 else "L")}" gear="1" ctrllimited="false"/>'
                     for j in scene.jaws)
    if len(scene.jaws) == 2:
        eq = (f'<equality><joint joint1="jawR" joint2="jawL" polycoef="0 -1 0 0 0" '
              f'solref="{solref:g} 1"/></equality>')
    Iy = scene.moment
    return f"""
<mujoco model="gripalign">
  <compiler inertiafromgeom="false" angle="radian"/>
  <option timestep="{dt:g}" gravity="0 0 {-G_MM_S2:g}" cone="elliptic" impratio="{impratio:g}"
          integrator="implicitfast" iterations="100" tolerance="1e-12" noslip_iterations="0">
    {'' if multiccd else '<flag multiccd="disable"/>'}
  </option>
  <asset><mesh name="part" vertex="{verts}"/></asset>
  <worldbody>
    <geom name="table" type="plane" size="5000 5000 1" contype="0" conaffinity="0"/>
    <body name="part" pos="{scene.com[0]:.9g} 0 {scene.com[1]:.9g}">
      <inertial pos="0 0 0" mass="{scene.mass:.9g}" diaginertia="{Iy:.9g} {Iy:.9g} {Iy:.9g}"/>
      <joint name="px" type="slide" axis="1 0 0"/>
      <joint name="pz" type="slide" axis="0 0 1"/>
      <joint name="pa" type="hinge" axis="0 -1 0"/>
      <geom name="part" type="mesh" mesh="part" contype="0" conaffinity="0"/>
    </body>
    <body name="carriage" pos="0 0 0" gravcomp="1">
      <inertial pos="0 0 0" mass="{1e3 * m_jaw:.9g}" diaginertia="1 1 1"/>
      <joint name="lift" type="slide" axis="0 0 1"/>
      {''.join(tips)}
    </body>
  </worldbody>
  <contact>
    <pair geom1="part" geom2="table" condim="3" {sr}
          friction="{scene.mu_s:.9g} {scene.mu_s:.9g} 0 0 0"/>
    {' '.join(pairs)}
  </contact>
  {eq}
  <actuator>
    {motors}
  </actuator>
</mujoco>"""


class MujocoWorld:
    """One trial's MuJoCo world; the same interface as :class:`PymunkWorld`."""

    engine = "mujoco"

    def __init__(self, scene: Scene, *, dt: float = 2e-4, thickness: float = 10.0,
                 solref: float = 2e-3, impratio: float = 10.0, jaw_drive: bool = True,
                 synchronized: bool = True, multiccd: bool = True):
        import mujoco

        self._mj = mujoco
        self.scene = scene
        self.dt = dt
        xml = _xml(scene, dt=dt, thickness=thickness, solref=solref, impratio=impratio,
                   multiccd=multiccd)
        if not synchronized:
            xml = xml.split("<equality>")[0] + xml.split("</equality>")[1]
        self.xml = xml
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        m = self.model
        jid = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)  # noqa: E731
        self._q = {n: m.jnt_qposadr[jid(n)] for n in ("px", "pz", "pa", "lift")}
        self._v = {n: m.jnt_dofadr[jid(n)] for n in ("px", "pz", "pa", "lift")}
        self._jaw = {}
        for jaw in scene.jaws:
            n = "jawR" if jaw.side > 0 else "jawL"
            self._jaw[jaw.side] = (m.jnt_qposadr[jid(n)], m.jnt_dofadr[jid(n)], jaw.x0)
        aid = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, n)  # noqa: E731
        for jaw in scene.jaws:
            a = aid("driveR" if jaw.side > 0 else "driveL")
            self.data.ctrl[a] = -jaw.side * scene.force if jaw_drive else 0.0
        self._lift_speed = 0.0
        gid = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n)  # noqa: E731
        self._part_geom = gid("part")
        self._geom_role = {gid("table"): "table"}
        for jaw in scene.jaws:
            for role in jaw.roles:
                self._geom_role[gid(f"tip_{role}")] = role
        mujoco.mj_forward(m, self.data)

    @property
    def time(self) -> float:
        return float(self.data.time)

    def step(self, n: int = 1) -> None:
        # the carriage is heavy and its speed prescribed every step: contact forces cannot
        # slow the lift, but the jaws and tips are dynamic (a mocap body would have zero
        # velocity for friction and could not lift the part)
        d, iv = self.data, self._v["lift"]
        for _ in range(int(n)):
            d.qvel[iv] = self._lift_speed
            self._mj.mj_step(self.model, d)

    def set_lift_speed(self, v: float) -> None:
        self._lift_speed = float(v)

    def state(self) -> dict:
        q, v = self.data.qpos, self.data.qvel
        s = self.scene
        return {"t": self.time,
                "pos": np.array([s.com[0] + q[self._q["px"]], s.com[1] + q[self._q["pz"]]]),
                "angle": float(q[self._q["pa"]]),
                "vel": np.array([v[self._v["px"]], v[self._v["pz"]]]),
                "omega": float(v[self._v["pa"]]),
                "jaw_x": {side: float(x0 + q[qa]) for side, (qa, _, x0) in self._jaw.items()},
                "jaw_v": {side: float(v[da]) for side, (_, da, _) in self._jaw.items()},
                "lift": float(q[self._q["lift"]])}

    def contact_forces(self) -> dict[str, np.ndarray]:
        """Force (g mm/s^2, x-z) on the part from each tip role and the table (tests only)."""
        mj = self._mj
        out: dict[str, np.ndarray] = {}
        f6 = np.zeros(6)
        for i in range(self.data.ncon):
            c = self.data.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            if self._part_geom not in (g1, g2):
                continue
            other = g2 if g1 == self._part_geom else g1
            mj.mj_contactForce(self.model, self.data, i, f6)
            frame = np.asarray(c.frame).reshape(3, 3)
            fw = frame.T @ f6[:3]          # force on geom2, world frame
            if g2 != self._part_geom:
                fw = -fw
            key = self._geom_role.get(other, "table")
            out[key] = out.get(key, 0.0) + fw[[0, 2]]
        return out


def multiccd_abort(exc: BaseException) -> bool:
    """Whether ``exc`` is MuJoCo's multi-contact collision aborting a step (MuJoCo 4.0.1,
    where multiccd is on by default: "collision function returned 4 contacts, expected at
    most 2 from pairMaxContact", on a capsule tip against the part's mesh)."""
    return type(exc).__name__ == "FatalError" and "pairMaxContact" in str(exc)
