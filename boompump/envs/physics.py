"""The boom's dm_control `Physics`: boompump's own stepping on dm_control's MjModel/MjData, named read-outs.

`Physics` is a ``dm_control.mujoco.Physics`` of the generated boom model (``build_spec(boom).compile()``, wrapped as
it is: the very model the co-simulation steps, no XML round trip, which would round every number to six digits
and drop the spatial boom's turret inertia) whose stepping is boompump's own: it binds a
`boompump.boom.physics.BoomPhysics` to the MjModel/MjData it wraps (``physics.model.ptr`` / ``physics.data.ptr``),
so each step carries the Rayleigh α M q̇ term (``qfrc_applied``), the stroke-dependent oil-column stiffness
refresh and the divergence check, and every episode starts from BoomPhysics's static equilibrium (trimmed stroke
commands).

Read-outs are named and in SI units. In the boom's plane, (x, z): `tip_acceleration` (m/s², gravity removed),
`tip_velocity` (m/s), `tip_position` (m), `outlet_position`, `outlet_velocity`, and `inclinations` (rad, from
horizontal); x is the world x on a planar boom and, on a spatial boom, the horizontal heading of the turret (its
x axis turned by the slew angle ψ: (cos ψ, sin ψ, 0) on a rigid base), so a slewed boom reads as an unslewed one.
Per cylinder: `cylinder_strokes` (m), `cylinder_forces` (N, positive pushing), `stroke_commands` (m). Main
`joint_angles` (rad). A spatial boom's (issue 16): `slew_angle` (rad), `slew_torque` (N m), `slew_command` (rad,
the servo's set-point), `tip_lateral_acceleration` (m/s², along the turret's y axis, the normal to the boom's
plane, as `boompump.cosim.control_loop.LateralLoop` reads the lateral accelerometers) and
`tip_lateral_position` (m, normal to a given slew plane, as the co-simulation's ``tip5_lateral_position``).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.mujoco import wrapper
from dm_control.rl import control

from boompump.boom.boomfile import Boom
from boompump.boom.mjcf import build_spec
from boompump.boom.physics import BoomPhysics
from boompump.errors import SimulationDiverged


class Physics(dm_mujoco.Physics):
    """dm_control Physics of a boom, stepped by a `BoomPhysics` bound to the same MjModel/MjData.

    Build with `Physics.from_boom`. ``boom_physics`` is the bound `BoomPhysics` (``boom_physics.model is
    self.model.ptr``, ``boom_physics.data is self.data.ptr``); `copy` gives a copy with its own binding.
    """

    _boom_options = None

    @classmethod
    def from_boom(cls, boom: Boom, damping_update_steps: int = 1, stiffness_update_steps: int = 20) -> "Physics":
        """The physics of ``boom`` at rest in its default configuration's static equilibrium.

        ``damping_update_steps`` / ``stiffness_update_steps``: cadence of the α M q̇ force and the oil stiffness
        refresh (see `BoomPhysics`); the tasks use the control step, as the co-simulation uses its coupling step.
        """
        physics = cls.from_model(wrapper.MjModel(build_spec(boom).compile()))
        physics._boom_options = (boom, int(damping_update_steps), int(stiffness_update_steps))
        physics._bind(keep_state=False)
        return physics

    def _bind(self, keep_state: bool) -> None:
        boom, every, stiff = self._boom_options
        m, d = self.model.ptr, self.data.ptr
        if keep_state:  # BoomPhysics starts by solving an equilibrium: keep this physics' state and gains
            what = mujoco.mjtState.mjSTATE_INTEGRATION
            state = np.empty(mujoco.mj_stateSize(m, what))
            mujoco.mj_getState(m, d, state, what)
            gains, biases = m.actuator_gainprm.copy(), m.actuator_biasprm.copy()
        self.boom_physics = BoomPhysics(boom, model=m, data=d, damping_update_steps=every,
                                        stiffness_update_steps=stiff)
        self._turret = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "turret")
        if keep_state:
            m.actuator_gainprm[:], m.actuator_biasprm[:] = gains, biases
            mujoco.mj_setState(m, d, state, what)
            mujoco.mj_forward(m, d)

    def _reload_from_data(self, data) -> None:
        super()._reload_from_data(data)
        if self._boom_options is not None:
            self._bind(keep_state=True)

    def copy(self, share_model: bool = False) -> "Physics":
        new = super().copy(share_model)
        new._boom_options = self._boom_options
        if self._boom_options is not None:
            new._bind(keep_state=True)
        return new

    def after_reset(self) -> None:
        """Recompute the state after an episode's initialisation *with* actuation (dm_control's default disables it:
        the cylinders' oil columns are what holds the boom, and the trimmed commands are meaningful from t = 0)."""
        mujoco.mj_forward(self.model.ptr, self.data.ptr)

    # ------------------------------------------------------------------ stepping
    def step(self, nstep: int = 1) -> None:
        """Advance ``nstep`` physics steps with boompump's boom physics (α M q̇, oil stiffness), then recompute
        positions and sensors of the new state (as the co-simulation samples). Divergence: ``PhysicsError``."""
        with self.check_invalid_state():
            try:
                self.boom_physics.step(nstep)
            except SimulationDiverged as exc:
                raise control.PhysicsError(str(exc)) from exc
            mujoco.mj_forward(self.model.ptr, self.data.ptr)

    def set_configuration(self, config: str | None = None, angles_rad=None) -> None:
        """Static equilibrium at a named configuration or main joint angles (rad): trimmed stroke commands in ctrl."""
        self.boom_physics.set_configuration(config, angles_rad=angles_rad)
        mujoco.mj_forward(self.model.ptr, self.data.ptr)

    # ------------------------------------------------------------------ named read-outs
    @property
    def boom(self) -> Boom:
        return self.boom_physics.boom

    @property
    def n_cylinders(self) -> int:
        return len(self.boom_physics.actuators)

    @property
    def spatial(self) -> bool:
        """Whether the boom is spatial (``planar = false``): its in-plane read-outs follow the turret's heading."""
        return not self.boom.planar

    def heading(self) -> np.ndarray:
        """The boom plane's horizontal unit vector (x, y): the turret's x axis projected on the ground, (1, 0) on a
        planar boom."""
        if not self.spatial:
            return np.array([1.0, 0.0])
        ex = self.data.ptr.xmat[self._turret, [0, 3]]
        return ex / math.hypot(ex[0], ex[1])

    def _in_plane(self, v: np.ndarray) -> np.ndarray:
        """(x, z) of a world vector in the boom's plane (the module doc)."""
        if not self.spatial:
            return v[[0, 2]].copy()
        h = self.heading()
        return np.array([v[0] * h[0] + v[1] * h[1], v[2]])

    def _site_velocity(self, site: int) -> np.ndarray:
        v = np.zeros(6)
        mujoco.mj_objectVelocity(self.model.ptr, self.data.ptr, mujoco.mjtObj.mjOBJ_SITE, site, v, 0)
        return v[3:]

    def _tip_linacc(self, link: int) -> np.ndarray:
        """World acceleration of the tip of ``link`` with gravity removed (``<link>_tip_linacc`` + g), m/s²."""
        bp = self.boom_physics
        return bp.sensor(f"{self.boom.links[link - 1].name}_tip_linacc") + self.model.ptr.opt.gravity

    def tip_acceleration(self, link: int) -> np.ndarray:
        """(x, z) acceleration of the tip of ``link`` in the boom's plane (1-based; 3 and 5 have sensors), m/s²,
        gravity removed."""
        if not self.spatial:
            return self.boom_physics.tip_acceleration_m_s2(link)
        return self._in_plane(self._tip_linacc(link))

    def tip_velocity(self, link: int) -> np.ndarray:
        """(x, z) velocity of the tip of ``link`` (1-based) in the boom's plane, m/s (state, not a sensor)."""
        return self._in_plane(self._site_velocity(self.boom_physics.tip_site(link)))

    def tip_position(self, link: int) -> np.ndarray:
        """(x, z) of the tip of ``link`` (1-based) in the boom's plane (x from the slew axis), m."""
        if not self.spatial:
            return self.boom_physics.tip_position_m(link)
        return self._in_plane(self.data.ptr.site_xpos[self.boom_physics.tip_site(link)])

    def outlet_site(self) -> int:
        """Site id of the tip a placing task uses: the end hose's outlet (``hose_outlet``) if any, else the link-5 tip."""
        site = mujoco.mj_name2id(self.model.ptr, mujoco.mjtObj.mjOBJ_SITE, "hose_outlet")
        return site if site >= 0 else self.boom_physics.tip_site(self.boom.n_links)

    def outlet_position(self) -> np.ndarray:
        """(x, z) of the hose outlet (or the link-5 tip without a hose) in the boom's plane, m."""
        return self._in_plane(self.data.ptr.site_xpos[self.outlet_site()])

    def outlet_velocity(self) -> np.ndarray:
        """(x, z) velocity of the hose outlet (or the link-5 tip without a hose) in the boom's plane, m/s."""
        return self._in_plane(self._site_velocity(self.outlet_site()))

    def inclinations(self) -> np.ndarray:
        """Inclinometer of every link: mid-span angle from horizontal in the boom's plane, rad, shape (n_links,)."""
        bp = self.boom_physics
        if not self.spatial:
            return np.array([bp.link_inclination_rad(i + 1) for i in range(self.boom.n_links)])
        h = self.heading()
        axes = [bp.sensor(f"{link.name}_inclinometer") for link in self.boom.links]
        return np.array([math.atan2(x[2], x[0] * h[0] + x[1] * h[1]) for x in axes])

    def cylinder_strokes(self) -> np.ndarray:
        """Stroke of every cylinder (extension beyond retracted), m, shape (n_cylinders,)."""
        bp = self.boom_physics
        return np.array([bp.cylinder_stroke_m(j) for j in bp.cylinder_joints])

    def cylinder_forces(self) -> np.ndarray:
        """Force of every cylinder, N, positive pushing, shape (n_cylinders,)."""
        bp = self.boom_physics
        return np.array([bp.cylinder_force_n(j) for j in bp.cylinder_joints])

    def stroke_commands(self) -> np.ndarray:
        """Stroke commands in the cylinders' controls, m."""
        return self.data.ctrl[self.boom_physics.actuators].copy()

    def stroke_command_range(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper stroke command per cylinder, m."""
        r = self.model.actuator_ctrlrange[self.boom_physics.actuators]
        return r[:, 0].copy(), r[:, 1].copy()

    def joint_angles(self) -> np.ndarray:
        """Main joint angles, rad (state, not a sensor)."""
        return self.boom_physics.joint_angles_rad()

    # ------------------------------------------------------------------ a spatial boom's (issue 16)
    def slew_angle(self) -> float:
        """The turret's slew angle about the vertical, rad (0 without a slew drive)."""
        return self.boom_physics.slew_angle_rad()

    def slew_torque(self) -> float:
        """The slew drive's torque on the turret, N m (the servo's k (u − ψ) − c ψ̇; 0 without a slew drive)."""
        return self.boom_physics.slew_torque_nm()

    def slew_command(self) -> float:
        """The slew servo's set-point (its control), rad (0 without a slew drive)."""
        a = self.boom_physics.slew_actuator
        return float(self.data.ctrl[a]) if a >= 0 else 0.0

    def tip_lateral_acceleration(self, link: int) -> float:
        """Acceleration of the tip of ``link`` (1-based; 3 and 5 have sensors) along the turret's y axis (the normal
        to the boom's plane), m/s², gravity removed; 0 on a planar boom."""
        if not self.spatial:
            return 0.0
        return float(self._tip_linacc(link) @ self.data.ptr.xmat[self._turret, 1::3])

    def tip_lateral_position(self, link: int, plane_rad: float | None = None) -> float:
        """Position of the tip of ``link`` (1-based) normal to the vertical plane through the slew axis at slew angle
        ``plane_rad`` (default: the slew command), m, positive to the left of the boom: (−sin u, cos u, 0) · p."""
        u = self.slew_command() if plane_rad is None else float(plane_rad)
        p = self.data.ptr.site_xpos[self.boom_physics.tip_site(link)]
        return float(-math.sin(u) * p[0] + math.cos(u) * p[1])
