"""MuJoCo in 3D for the paper's Experiment 2 (Figs. 17-18): gripper yaw error.

The part is the extruded polygon (thickness ``thickness`` mm along y) on a free joint; the
tips are pins (capsules along the gripper's y axis, longer than the part is thick); the
gripper -- carriage, synchronized force-driven jaws, lift -- is the 2D model's, turned by
``yaw_deg`` about the vertical through the gripper centre, so the jaws close along a line
at ``yaw_deg`` to the part's plane.  Outcomes come from the part pose (its in-plane angle
theta, from the rotation matrix) and from pin-to-prism distances, as in 2D.
"""

from __future__ import annotations

import math

import numpy as np

from ._scene import G_MM_S2, Scene, point_polygon_distance


def _inertia(scene: Scene, thickness: float) -> tuple[float, float, float, float, float, float]:
    """Full inertia (g mm^2) about the COM of the prism: ixx iyy izz ixy ixz iyz."""
    V = scene.vertices - scene.com
    x, z = V[:, 0], V[:, 1]
    xn, zn = np.roll(x, -1), np.roll(z, -1)
    cr = x * zn - xn * z
    A = cr.sum() / 2
    sxx = ((x * x + x * xn + xn * xn) * cr).sum() / 12 / A     # <x^2> about the COM
    szz = ((z * z + z * zn + zn * zn) * cr).sum() / 12 / A
    sxz = ((x * zn + 2 * x * z + 2 * xn * zn + xn * z) * cr).sum() / 24 / A
    m, t2 = scene.mass, thickness ** 2 / 12
    return (m * (t2 + szz), scene.moment, m * (t2 + sxx), 0.0, -m * sxz, 0.0)


class Mujoco3DWorld:
    """3D world with the gripper turned by ``yaw_deg``; the 2D worlds' interface."""

    engine = "mujoco3d"

    def __init__(self, scene: Scene, *, yaw_deg: float = 0.0, dt: float = 2e-4,
                 thickness: float = 10.0, solref: float = 2e-3, impratio: float = 10.0,
                 n_samples: int = 41):
        import mujoco

        self._mj = mujoco
        self.scene, self.dt, self.thickness = scene, dt, thickness
        self.yaw = math.radians(yaw_deg)
        V = scene.vertices - scene.com
        h = thickness / 2
        verts = " ".join(f"{x:.9g} {y:.9g} {z:.9g}" for x, z in V for y in (-h, h))
        c = scene.force / scene.speed
        m_jaw = 0.01 * c
        sr = f'solref="{solref:g} 1" solimp="0.99 0.999 0.0005 0.5 2"'
        xc = 0.5 * (scene.jaws[0].x0 + scene.jaws[1].x0)
        self.xc = xc
        L = 1.5 * thickness
        bodies, pairs = [], []
        for jaw in scene.jaws:
            name = "R" if jaw.side > 0 else "L"
            geoms = []
            for role, (dx, z) in zip(jaw.roles, jaw.offsets):
                geoms.append(f'<geom name="tip_{role}" type="capsule" size="{scene.tip_radius:g}" '
                             f'fromto="{dx:.9g} {-L:g} {z:.9g} {dx:.9g} {L:g} {z:.9g}" '
                             f'contype="0" conaffinity="0"/>')
                pairs.append(f'<pair geom1="part" geom2="tip_{role}" condim="3" {sr} '
                             f'friction="{scene.mu_t:.9g} {scene.mu_t:.9g} 0 0 0"/>')
            bodies.append(f"""
        <body name="jaw{name}" pos="{jaw.x0 - xc:.9g} 0 0" gravcomp="1">
          <inertial pos="0 0 0" mass="{m_jaw:.9g}" diaginertia="1 1 1"/>
          <joint name="jaw{name}" type="slide" axis="1 0 0" damping="{c:.9g}"/>
          {' '.join(geoms)}
        </body>""")
        I = _inertia(scene, thickness)
        xml = f"""
<mujoco model="gripalign3d">
  <compiler inertiafromgeom="false" angle="radian"/>
  <option timestep="{dt:g}" gravity="0 0 {-G_MM_S2:g}" cone="elliptic" impratio="{impratio:g}"
          integrator="implicitfast" iterations="100" tolerance="1e-12"/>
  <asset><mesh name="part" vertex="{verts}"/></asset>
  <worldbody>
    <geom name="table" type="plane" size="5000 5000 1" contype="0" conaffinity="0"/>
    <body name="part" pos="{scene.com[0]:.9g} 0 {scene.com[1]:.9g}">
      <inertial pos="0 0 0" mass="{scene.mass:.9g}" fullinertia="{' '.join(f'{v:.9g}' for v in I)}"/>
      <freejoint name="part"/>
      <geom name="part" type="mesh" mesh="part" contype="0" conaffinity="0"/>
    </body>
    <body name="carriage" pos="{xc:.9g} 0 0" euler="0 0 {self.yaw:.9g}" gravcomp="1">
      <inertial pos="0 0 0" mass="{1e3 * m_jaw:.9g}" diaginertia="1 1 1"/>
      <joint name="lift" type="slide" axis="0 0 1"/>
      {''.join(bodies)}
    </body>
  </worldbody>
  <contact>
    <pair geom1="part" geom2="table" condim="3" {sr}
          friction="{scene.mu_s:.9g} {scene.mu_s:.9g} 0 0 0"/>
    {' '.join(pairs)}
  </contact>
  <equality><joint joint1="jawR" joint2="jawL" polycoef="0 -1 0 0 0" solref="{solref:g} 1"/></equality>
  <actuator>
    <motor name="driveR" joint="jawR" gear="1" ctrllimited="false"/>
    <motor name="driveL" joint="jawL" gear="1" ctrllimited="false"/>
  </actuator>
</mujoco>"""
        self.xml = xml
        m = self.model = mujoco.MjModel.from_xml_string(xml)
        d = self.data = mujoco.MjData(m)
        jid = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)  # noqa: E731
        self._pq, self._pv = m.jnt_qposadr[jid("part")], m.jnt_dofadr[jid("part")]
        self._lq, self._lv = m.jnt_qposadr[jid("lift")], m.jnt_dofadr[jid("lift")]
        self._jaw = {}
        for jaw in scene.jaws:
            n = "jawR" if jaw.side > 0 else "jawL"
            self._jaw[jaw.side] = (m.jnt_qposadr[jid(n)], m.jnt_dofadr[jid(n)], jaw.x0)
        d.ctrl[0] = -scene.force
        d.ctrl[1] = scene.force
        self._lift_speed = 0.0
        self._n = n_samples
        mujoco.mj_forward(m, d)

    @property
    def time(self) -> float:
        return float(self.data.time)

    def step(self, n: int = 1) -> None:
        d = self.data
        for _ in range(int(n)):
            d.qvel[self._lv] = self._lift_speed
            self._mj.mj_step(self.model, d)

    def set_lift_speed(self, v: float) -> None:
        self._lift_speed = float(v)

    def _pose(self):
        q = self.data.qpos[self._pq:self._pq + 7]
        R = np.zeros(9)
        self._mj.mju_quat2Mat(R, q[3:7])
        return q[:3].copy(), R.reshape(3, 3)

    def state(self) -> dict:
        p, R = self._pose()
        v = self.data.qvel[self._pv:self._pv + 6]
        # in-plane angle: the part's x axis turned toward z; omega about -y
        return {"t": self.time, "pos": np.array([p[0], p[2]]),
                "angle": math.atan2(R[2, 0], R[0, 0]),
                "yaw": math.atan2(R[1, 0], R[0, 0]),
                "vel": np.array([v[0], v[2]]), "omega": float(-v[4]),
                "jaw_x": {s: float(x0 + self.data.qpos[qa]) for s, (qa, _, x0) in self._jaw.items()},
                "jaw_v": {s: float(self.data.qvel[da]) for s, (_, da, _) in self._jaw.items()},
                "lift": float(self.data.qpos[self._lq])}

    def tip_gaps(self, s: dict) -> dict[str, float]:
        """Pin-to-prism gaps (mm): sampled points along each pin axis, exact prism distance."""
        p, R = self._pose()
        sc = self.scene
        V = sc.vertices - sc.com
        h = self.thickness / 2
        cy, sy = math.cos(self.yaw), math.sin(self.yaw)
        L = 1.5 * self.thickness
        ys = np.linspace(-L, L, self._n)
        out = {}
        for jaw in sc.jaws:
            xj = s["jaw_x"][jaw.side] - self.xc
            for role, (dx, z) in zip(jaw.roles, jaw.offsets):
                best = math.inf
                for yl in ys:
                    # pin point in the carriage frame -> world -> part frame
                    lx, ly = xj + dx, yl
                    w = np.array([self.xc + cy * lx - sy * ly, sy * lx + cy * ly, z + s["lift"]])
                    u = R.T @ (w - p)
                    d2 = point_polygon_distance(np.array([u[0], u[2]]), V)
                    dy = abs(u[1]) - h
                    if d2 <= 0 and dy <= 0:
                        dist = max(d2, dy)
                    else:
                        dist = math.hypot(max(d2, 0.0), max(dy, 0.0))
                    best = min(best, dist)
                out[role] = best - sc.tip_radius
        return out
