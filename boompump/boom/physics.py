"""The boom as a physics object: the generated MuJoCo model, its static equilibria and named read-outs.

`BoomPhysics` owns an MjModel/MjData pair built from a `Boom`. It adds what MuJoCo lacks:

* Rayleigh mass-proportional damping α M q̇ of eq. (5): each step writes
  ``qfrc_applied = −α M q̇`` (``mj_mulM``, no allocation). ``qfrc_applied`` is therefore owned by
  the structure; external loads (the pump's pipe forces) go through ``xfrc_applied``.
  The term is explicit; it is in every linear model that `boompump.boom.modal` builds.
* The locked oil-column stiffness of each cylinder, per chamber β(p) A²/V (`boompump.boom.chambers`, eq. 4): the
  pressures are those of the pose's static equilibrium (held in `chambers`, a `ChamberPressures`; the proportional
  valves of the co-simulation move them while they pass flow), the volumes those of the held stroke, refreshed
  every ``stiffness_update_steps`` steps.
* Static equilibrium under gravity at a configuration: the elastic hinge angles and the
  stroke commands that hold the main joints at the configured angles (Newton iterations).

Read-outs speak the domain's language: `joint_angles_rad`, `link_inclination_rad`,
`tip_acceleration_m_s2`, `cylinder_stroke_m`, `cylinder_force_n`, `chamber_pressures_pa`, `total_energy_j`.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from boompump.boom import cylinders, statics
from boompump.boom.boomfile import Boom
from boompump.boom.configurations import check_angles
from boompump.boom.chambers import ChamberPressures
from boompump.errors import InputError, SimulationDiverged
from boompump.boom.mjcf import build_model, cylinder_gains
from boompump.boom.sensors import in_plane_horizontal, in_plane_inclination_rad


class BoomPhysics:
    """A simulated boom.

    Parameters
    ----------
    boom : Boom
        Validated boom definition.
    config : str, optional
        Named configuration to start in (static equilibrium). Default: the boom's default configuration.
    angles_deg : sequence of float, optional
        Explicit joint angles (deg) instead of a named configuration.
    stiffness_update_steps : int
        Refresh the cylinders' stroke-dependent oil stiffness every this many steps (default 20: 50 Hz at 1 ms).
    damping_update_steps : int
        Rewrite the explicit α M q̇ force every this many steps (default 1). The co-simulation sets it to its
        coupling interval: the term only matters below ~1 Hz, where a hold of a few ms changes nothing.
    model : MjModel, optional
        Use this compiled model of the boom (e.g. loaded from its MJCF file) instead of generating one.
    data : MjData, optional
        Use this MjData of ``model`` instead of a new one (e.g. the one a dm_control ``Physics`` wraps, so the
        boom's stepping and read-outs act on that simulation; `boompump.envs`).
    gravity : bool
        False switches gravity off (the linear model then has no geometric stiffness: what `describe` reports).
    """

    def __init__(self, boom: Boom, config: str | None = None, angles_deg=None, stiffness_update_steps: int = 20,
                 damping_update_steps: int = 1,
                 gravity: bool = True, model: mujoco.MjModel | None = None, data: mujoco.MjData | None = None):
        self.boom = boom
        self.model = build_model(boom) if model is None else model
        self._gravity = self.model.opt.gravity.copy()  # the chamber pressures of a pose are always under gravity
        if not gravity:
            self.model.opt.gravity[:] = 0.0
        self.data = mujoco.MjData(self.model) if data is None else data
        m = self.model
        self.alpha_per_s = boom.damping.alpha_per_s
        self.beta_s = boom.damping.beta_s
        self.damping_update_steps = max(int(damping_update_steps), 1)
        # the stiffness refresh happens on damping-update steps: make its cadence a multiple of theirs
        every = self.damping_update_steps
        self.stiffness_update_steps = max(-(-int(stiffness_update_steps) // every), 1) * every
        self._step_count = 0
        self._mv = np.zeros(m.nv)
        self._qvel, self._qfrc = self.data.qvel, self.data.qfrc_applied

        self.cylinder_joints = [j for j, jt in enumerate(boom.joints) if jt.cylinder is not None]
        self.main_dofs = np.array(
            [m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, boom.joints[j].name)] for j in self.cylinder_joints],
            dtype=int,
        )
        self.flex_dofs = np.array(sorted(set(range(m.nv)) - set(self.main_dofs.tolist())), dtype=int)
        self.actuators = np.array(
            [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"cylinder{j}") for j in self.cylinder_joints], dtype=int
        )
        self.tendons = np.array(
            [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, f"cylinder{j}") for j in self.cylinder_joints], dtype=int
        )
        cyls = [boom.joints[j].cylinder for j in self.cylinder_joints]
        self._retracted = np.array([c.retracted_length_m for c in cyls])
        self._cyl = {
            "actadr": np.array([m.actuator_actadr[a] for a in self.actuators], dtype=int),
            "stroke": np.array([c.stroke_m for c in cyls]),
            "Ap": np.array([c.piston_area_m2 for c in cyls]),
            "Aa": np.array([c.annulus_area_m2 for c in cyls]),
            "Ap2": np.array([c.piston_area_m2**2 for c in cyls]),
            "Aa2": np.array([c.annulus_area_m2**2 for c in cyls]),
            "V0": np.array([c.dead_volume_m3 for c in cyls]),
            "Lret": self._retracted,
        }
        self._cyl_buf = {key: np.zeros(len(cyls)) for key in ("s", "vp", "va", "k")}
        #: the chambers' pressures: the reference (the pose's static equilibrium) sets each chamber's β(p)
        self.chambers = ChamberPressures(boom.hydraulics, cyls)
        #: the proportional valves driving the cylinders, when a co-simulation attaches them (`boompump.boom.valves`)
        self.valves = None
        self._stroke_max = np.array([boom.joints[j].cylinder.stroke_m for j in self.cylinder_joints])
        self._tip_sites = {
            i: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"{link.name}_tip") for i, link in enumerate(boom.links)
        }
        #: a spatial boom's slew drive (`boompump.boom.mjcf._add_slew_drive`): actuator and joint ids, -1 if none
        self.slew_actuator = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, "slew")
        slew_joint = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "slew")
        self.slew_dof = int(m.jnt_dofadr[slew_joint]) if slew_joint >= 0 else -1
        self.target_angles_rad = np.zeros(boom.n_links)
        if config is not None or angles_deg is not None or boom.configurations:
            self.set_configuration(config, angles_deg=angles_deg)

    # ------------------------------------------------------------------------------------
    # Set-up (allocates; not for the hot path)

    def sensor(self, name: str) -> np.ndarray:
        """The value of a named MuJoCo sensor (a view into sensordata)."""
        sid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SENSOR, name)
        if sid < 0:
            raise KeyError(name)
        adr, dim = self.model.sensor_adr[sid], self.model.sensor_dim[sid]
        return self.data.sensordata[adr : adr + dim]

    def set_cylinder_stiffness(self, k_n_per_m: np.ndarray) -> None:
        """Write oil-column stiffness (N/m, one per cylinder) into the actuators' gain and bias."""
        m = self.model
        for a, k, lret in zip(self.actuators, k_n_per_m, self._retracted):
            m.actuator_gainprm[a, 0] = k
            m.actuator_biasprm[a, 0] = k * lret
            m.actuator_biasprm[a, 1] = -k
            m.actuator_biasprm[a, 2] = -self.beta_s * k

    def refresh_cylinder_stiffness(self) -> None:
        """Oil-column stiffness at the strokes the valves hold: eq. (4) of `boompump.boom.chambers`, vectorised.

        k = β(p_p) A_p²/V_p + β(p_r) A_a²/V_r with the chambers' reference pressures (`chambers`: the static
        equilibrium of the pose) and the volumes of the held stroke. The trapped oil volumes are set by the valve
        state (the stroke set-point), not by the vibration: while the valves hold, the stiffness is constant and the
        oil columns are conservative springs; when the set-point moves, the stiffness follows the new chamber
        volumes. No allocation.
        """
        c, b, ch = self._cyl, self._cyl_buf, self.chambers
        np.take(self.data.act, c["actadr"], out=b["s"])
        np.clip(b["s"], 0.0, c["stroke"], out=b["s"])
        np.multiply(c["Ap"], b["s"], out=b["vp"])
        b["vp"] += c["V0"]
        np.subtract(c["stroke"], b["s"], out=b["va"])
        b["va"] *= c["Aa"]
        b["va"] += c["V0"]
        np.divide(c["Ap2"], b["vp"], out=b["vp"])
        b["vp"] *= ch.beta_piston_pa
        np.divide(c["Aa2"], b["va"], out=b["va"])
        b["va"] *= ch.beta_rod_pa
        ch.set_stiffness(b["vp"], b["va"])
        np.add(b["vp"], b["va"], out=b["k"])
        m = self.model
        gain, bias = m.actuator_gainprm, m.actuator_biasprm
        idx = self.actuators
        gain[idx, 0] = b["k"]
        np.multiply(b["k"], c["Lret"], out=b["vp"])
        bias[idx, 0] = b["vp"]
        np.negative(b["k"], out=b["va"])
        bias[idx, 1] = b["va"]
        b["va"] *= self.beta_s
        bias[idx, 2] = b["va"]

    def _residual(self) -> np.ndarray:
        d = self.data
        mujoco.mj_forward(self.model, d)
        return d.qfrc_passive + d.qfrc_actuator - d.qfrc_bias

    def set_configuration(self, config: str | None = None, angles_deg=None, angles_rad=None, tol_n: float = 1e-6,
                          pose_stiffness: bool = True) -> None:
        """Put the boom at rest in static equilibrium under gravity with its main joints at the configured angles
        (and a spatial boom's turret at the named configuration's slew angle, `Boom.slew_rad`; at 0 for angles given).

        Solves for the elastic hinge angles and the stroke commands (cylinders locked, valve state =
        command) with Newton's method on the generalised forces. Raises `InputError` if a cylinder
        would need a stroke outside its range or a force beyond its limit to hold the pose.
        ``pose_stiffness=False`` keeps the model's current cylinder stiffness instead of the pose's
        (used for the checked-in MJCF, whose gains are fixed at the default configuration).
        """
        boom = self.boom
        if angles_rad is not None:
            q_main = np.asarray(angles_rad, dtype=float)
            check_angles(boom, q_main, "angles")
        else:
            q_main = boom.angles(config, angles_deg)
        self.target_angles_rad = q_main.copy()
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        if pose_stiffness:
            self.chambers.reference(statics.cylinder_forces_n(boom, q_main)[self.cylinder_joints])
            self.set_cylinder_stiffness(cylinder_gains(boom, q_main)[self.cylinder_joints])
        d.qpos[self.main_dofs] = q_main[self.cylinder_joints]
        if self.slew_dof >= 0:  # a named configuration's slew angle (0 for angles given directly), held by the drive
            self._put_slew(boom.slew_rad(config) if angles_rad is None and angles_deg is None else 0.0)
        strokes = np.array([cylinders.stroke_m(boom.joints[j].cylinder, q_main[j]) for j in self.cylinder_joints])
        x = np.concatenate([np.zeros(len(self.flex_dofs)), strokes])
        nf = len(self.flex_dofs)
        if boom.hose is not None:  # start the hose hanging straight down: at zero it continues the bend
            from boompump.boom.hose import hanging_hinge_angles

            first = m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "hose_flex00")]
            at = np.searchsorted(self.flex_dofs, first + np.arange(boom.hose.n_links))
            x[at] = hanging_hinge_angles(boom, q_main)

        def apply(x):
            d.qpos[self.flex_dofs] = x[:nf]
            d.ctrl[self.actuators] = x[nf:]
            d.act[self.actuators] = x[nf:]

        # The chamber pressures are those of the loaded pose: without gravity (the linear model `describe` prints)
        # the cylinders keep them, so they are solved under gravity first.
        no_gravity = pose_stiffness and not m.opt.gravity.any() and self._gravity.any()
        if no_gravity:
            m.opt.gravity[:] = self._gravity
        x = self._newton(x, apply, tol_n)
        if pose_stiffness and len(self.actuators):
            # The stiffness follows the held stroke (the trimmed command, which the solve has just moved by F/k) and
            # the chamber pressures of the equilibrium's cylinder forces: fixed-point passes make stiffness, pressures
            # and equilibrium consistent (the change is ~1e-3 of k).
            for phase in ((True, False) if no_gravity else (True,)):
                if not phase:
                    m.opt.gravity[:] = 0.0
                    x = self._newton(x, apply, tol_n)
                for _ in range(20):
                    k_before = self.model.actuator_gainprm[self.actuators, 0].copy()
                    if phase:
                        apply(x)
                        mujoco.mj_forward(m, d)
                        self.chambers.reference(d.actuator_force[self.actuators])
                    self.refresh_cylinder_stiffness()
                    x = self._newton(x, apply, tol_n)
                    if np.max(np.abs(self.model.actuator_gainprm[self.actuators, 0] / k_before - 1)) < 1e-13:
                        break
        apply(x)
        mujoco.mj_forward(m, d)
        for idx, j in enumerate(self.cylinder_joints):
            cyl = boom.joints[j].cylinder
            u = x[nf + idx]
            force = d.actuator_force[self.actuators[idx]]
            if not -1e-9 <= u <= cyl.stroke_m + 1e-9:
                raise InputError(
                    f"angles: {boom.joints[j].name} needs a stroke command of {u:.3f} m to hold this pose, "
                    f"outside its range 0..{cyl.stroke_m:.3f} m"
                )
            if not -cyl.max_pull_n <= force <= cyl.max_force_n:
                raise InputError(
                    f"angles: cylinder{j} needs {force / 1e3:.0f} kN to hold this pose, beyond its limits "
                    f"[{-cyl.max_pull_n / 1e3:.0f}, {cyl.max_force_n / 1e3:.0f}] kN"
                )
        self._step_count = 0

    def _newton(self, x, apply, tol_n):
        nv = self.model.nv
        for _ in range(30):
            apply(x)
            r = self._residual().copy()
            if np.max(np.abs(r)) < tol_n:
                return x
            jac = np.empty((nv, x.size))
            for c in range(x.size):
                xp = x.copy()
                xp[c] += 1e-7
                apply(xp)
                jac[:, c] = (self._residual() - r) / 1e-7
            try:
                x = x - np.linalg.solve(jac, r)
            except np.linalg.LinAlgError:
                break
            if not np.isfinite(x).all():
                break
        raise InputError(f"angles: no static equilibrium found in this pose (residual {np.max(np.abs(r)):.3g} N after "
                         f"Newton steps): the boom is too soft or too heavy to hold it; check the links' EI_Nm2 and "
                         f"mass_per_length_kg_m and the cylinders, or start from a pose nearer a named configuration")

    # ------------------------------------------------------------------------------------
    # The hot path: no allocation, no I/O

    def step(self, n: int = 1, between=None) -> None:
        """Advance n time steps (Rayleigh α M term and cylinder stiffness refresh included).

        The α M q̇ force is rewritten every ``damping_update_steps`` steps (default 1: every step) and held
        in between (MuJoCo keeps ``qfrc_applied``); runs of steps between updates go to MuJoCo in one call.
        ``between``, if given, is called inside the first step, which is then taken as ``mj_step1``, the call,
        ``mj_step2`` (bit for bit ``mj_step``): there the position and velocity stages of the current state are
        computed, so the call can sample the state (after ``mj_forwardSkip`` from the velocity stage) and change the
        applied forces of the step without a full extra ``mj_forward``.
        """
        m, d = self.model, self.data
        every = self.damping_update_steps
        while n > 0:
            phase = self._step_count % every
            if phase == 0:
                if self._step_count % self.stiffness_update_steps == 0:
                    self.refresh_cylinder_stiffness()
                if self.alpha_per_s:
                    mujoco.mj_mulM(m, d, self._mv, self._qvel)
                    np.multiply(self._mv, -self.alpha_per_s, out=self._qfrc)
            chunk = min(n, every - phase)
            if between is not None:
                mujoco.mj_step1(m, d)
                between()
                mujoco.mj_step2(m, d)
                between = None
                self._step_count += 1
                n -= 1
                chunk -= 1
                if chunk == 0:
                    continue
            mujoco.mj_step(m, d, chunk)
            self._step_count += chunk
            n -= chunk
        if d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number or not math.isfinite(d.qvel[0] + d.qvel[-1] + d.qacc.sum()):
            raise SimulationDiverged(d.time, "non-finite accelerations or velocities (MuJoCo reset the state)")

    # ------------------------------------------------------------------------------------
    # Named read-outs

    @property
    def time_s(self) -> float:
        return float(self.data.time)

    def joint_angles_rad(self) -> np.ndarray:
        """Main joint angles (rad), one per cylinder-driven joint."""
        return self.data.qpos[self.main_dofs].copy()

    def _sensor_slew_rad(self) -> float | None:
        """The slew angle of the last sensor read-out (the sensor ``slew_angle``, rad; None: no slewing turret, the
        boom's plane is the world x-z plane). It turns the in-plane read-outs (`boompump.boom.sensors`)."""
        if self.boom.planar or self.slew_dof < 0:
            return None
        return float(self.sensor("slew_angle")[0])

    def link_inclination_rad(self, link: int) -> float:
        """Inclinometer of link (1-based): angle of the link's mid-span piece from horizontal in the boom's plane
        (the turret's vertical plane on a slewed boom: `boompump.boom.sensors.in_plane_inclination_rad`), rad."""
        x = self.sensor(f"{self.boom.links[link - 1].name}_inclinometer")
        return in_plane_inclination_rad(x, self._sensor_slew_rad())

    def tip_site(self, link: int) -> int:
        """MuJoCo site id of the tip of link (1-based)."""
        return self._tip_sites[link - 1]

    def tip_position_m(self, link: int) -> np.ndarray:
        """World (x, z) of the tip of link (1-based), m."""
        p = self.data.site_xpos[self._tip_sites[link - 1]]
        return np.array([p[0], p[2]])

    def tip_acceleration_m_s2(self, link: int) -> np.ndarray:
        """(x, z) acceleration of the tip of link (1-based; links 3 and 5 carry accelerometers) in the boom's plane
        (world x-z on a planar boom; x along the turret's heading on a slewed one, `boompump.boom.sensors`), m/s².

        MuJoCo's ``framelinacc`` reports the acceleration plus the gravity field (+9.81 m/s² up at rest); this
        read-out removes it, so a boom at rest reads zero. The proper acceleration an accelerometer measures is
        the sensor ``<link>_tip_accelerometer`` (site frame).
        """
        a = self.sensor(f"{self.boom.links[link - 1].name}_tip_linacc")
        g = self.model.opt.gravity
        return np.array([in_plane_horizontal(a + g, self._sensor_slew_rad()), a[2] + g[2]])

    def cylinder_stroke_m(self, j: int) -> float:
        """Stroke of joint j's cylinder (0-based joint index), m."""
        return float(self.sensor(f"cylinder{j}_length")[0]) - self.boom.joints[j].cylinder.retracted_length_m

    def cylinder_force_n(self, j: int) -> float:
        """Force of joint j's cylinder (positive pushing), N."""
        return float(self.sensor(f"cylinder{j}_force")[0])

    def chamber_pressures_pa(self) -> tuple[np.ndarray, np.ndarray]:
        """Absolute piston- and rod-chamber pressures (Pa, one per cylinder) at the current cylinder forces: eq. (5)
        of `boompump.boom.chambers` about the reference state (at rest, the static equilibrium's eq. 2). Copies."""
        mujoco.mj_forward(self.model, self.data)
        self.chambers.update(self.data.actuator_force[self.actuators])
        return self.chambers.piston_pa.copy(), self.chambers.rod_pa.copy()

    def cylinder_pressure_pa(self, j: int) -> float:
        """Load pressure of joint j's cylinder, force over the piston (push) or annulus (pull) area, Pa."""
        cyl = self.boom.joints[j].cylinder
        f = self.cylinder_force_n(j)
        return f / cyl.piston_area_m2 if f >= 0 else -f / cyl.annulus_area_m2

    def set_slew(self, slew_rad: float) -> None:
        """Turn a spatial boom at rest in its equilibrium to the slew angle ``slew_rad`` (rad): the turret's hinge and
        the slew drive's command both at it, so the drive holds it with no torque. Gravity is vertical, so the turned
        equilibrium is the unslewed one turned about the slew axis, exactly (the angle is validated at the edge: the
        boom file's [slew] range). A boom without a slew drive takes only 0."""
        if self.slew_dof < 0:
            if slew_rad == 0.0:
                return
            raise InputError(f"slew_deg: the boom {self.boom.name!r} has no slew drive (a spatial boom with a [slew] "
                             f"table)")
        self._put_slew(slew_rad)
        mujoco.mj_forward(self.model, self.data)

    def _put_slew(self, slew_rad: float) -> None:
        m = self.model
        self.data.qpos[m.jnt_qposadr[m.dof_jntid[self.slew_dof]]] = slew_rad
        self.data.ctrl[self.slew_actuator] = slew_rad

    def slew_angle_rad(self) -> float:
        """The turret's slew angle (rad, about the vertical axis; 0 along the boom file's x), 0 without a slew."""
        return float(self.data.qpos[self.model.jnt_qposadr[self.model.dof_jntid[self.slew_dof]]]) if self.slew_dof >= 0 else 0.0

    def slew_torque_nm(self) -> float:
        """The slew drive's torque on the turret (N m; the position servo's k (u − ψ) − c ψ̇), 0 without a slew."""
        return float(self.data.actuator_force[self.slew_actuator]) if self.slew_actuator >= 0 else 0.0

    def cylinder_spring_energy_j(self) -> float:
        m, d = self.model, self.data
        e = 0.0
        for a, t in zip(self.actuators, self.tendons):
            k = m.actuator_gainprm[a, 0]
            stretch = m.actuator_biasprm[a, 0] / k + d.act[m.actuator_actadr[a]] - d.ten_length[t]
            e += 0.5 * k * stretch * stretch
        return e

    def total_energy_j(self) -> float:
        """Kinetic + gravity + elastic hinge + locked oil column energy, J (valid while the valves hold)."""
        m, d = self.model, self.data
        mujoco.mj_forward(m, d)  # tendon lengths and positions of the current state (a step leaves them one step old)
        mujoco.mj_energyPos(m, d)
        mujoco.mj_energyVel(m, d)
        e = float(d.energy[0] + d.energy[1]) + self.cylinder_spring_energy_j()
        if self.slew_actuator >= 0:  # the slew drive's spring k (u − ψ)² / 2
            e += 0.5 * m.actuator_gainprm[self.slew_actuator, 0] * (d.ctrl[self.slew_actuator] - self.slew_angle_rad()) ** 2
        return e
