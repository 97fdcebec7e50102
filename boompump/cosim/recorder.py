"""What a co-simulation records: the named signals, their units and meanings, and the allocation-free recording.

At each sampled coupling instant t_k the loop calls `Recorder.record` (joint angles, commands, the pump's state,
the head, the pipe forces per link and the pipe path: raw copies into preallocated rows) and, inside the first
boom step after it, `Recorder.sensors_then_load` (the acceleration stage and sensor data of the state at t_k with
the forces that acted up to t_k, then the new pipe forces). After the run `Recorder.signals` derives the named
boom signals from the raw sensor rows through the sensor read-out of `boompump.boom.sensors` (the one the
controllers and the linear models use), so the recorded signals and a controller's view are the same numbers.
"""

from __future__ import annotations

import mujoco
import numpy as np

from boompump.boom.loads import SectionLoads
from boompump.boom.sensors import SensorBus

# name -> (unit, description); the results files carry both
SIGNALS = {
    "tip3_acceleration": ("m s-2", "world-frame (x, z) acceleration of the tip of link 3 (accelerometer site), gravity removed"),
    "tip5_acceleration": ("m s-2", "world-frame (x, z) acceleration of the tip of link 5 (accelerometer site), gravity removed"),
    "tip3_position": ("m", "world (x, z) of the tip of link 3 (a spatial boom: x along the boom plane of the slew "
                           "command)"),
    "tip5_position": ("m", "world (x, z) of the tip of link 5 (a spatial boom: x along the boom plane of the slew "
                           "command)"),
    "inclination": ("rad", "inclinometer of each link: mid-span angle from horizontal"),
    "joint_angle": ("rad", "main joint angles"),
    "cylinder_stroke": ("m", "cylinder strokes (extension beyond retracted)"),
    "cylinder_stroke_command": ("m", "stroke commands (operator profile plus any controller correction)"),
    "cylinder_force": ("N", "cylinder forces, positive pushing"),
    "cylinder_pressure": ("Pa", "cylinder load pressure: force over piston (push) or annulus (pull) area"),
    "cylinder_piston_pressure": ("Pa", "absolute pressure of each cylinder's piston chamber (boompump.boom.chambers, "
                                       "eq. 5: about the static equilibrium, the rod side held at its back pressure)"),
    "cylinder_rod_pressure": ("Pa", "absolute pressure of each cylinder's rod chamber (boompump.boom.chambers, eq. 5)"),
    "cylinder_valve_opening": ("1", "metering opening of each cylinder's proportional valve over the coming interval "
                                    "(-1..1, positive extending; boompump.boom.valves)"),
    "pump_inlet_pressure": ("Pa", "pipeline inlet pressure, gauge"),
    "pump_concrete_flow": ("m3 s-1", "concrete flow into the line"),
    "pump_oil_flow": ("m3 s-1", "main oil flow command"),
    "pump_chamber_pressure": ("Pa", "oil chamber pressures C1..C4, gauge"),
    "pump_piston_position": ("m", "concrete piston strokes"),
    "pump_s_valve": ("1", "S-valve state (0/1 cylinder, 2 swinging)"),
    "head": ("m", "static head: highest pipe point above the pump outlet"),
    "pipe_force_on_link": ("N", "resultant pipe force (x, z) on each link"),
    "pipe_path": ("m", "pipe points (x, z), pump outlet first"),
    "control_correction": ("m", "the controller's stroke-command corrections as applied (zero without a controller)"),
    # the monitored sections (boom file [[hot_spots]]; absent when it has none): boompump.boom.loads
    "section_stress_top": ("MPa", "normal stress of each monitored section's top fibre (the pipe's side; the turret: "
                                  "the boom's side), N/A + M/W_top"),
    "section_stress_bottom": ("MPa", "normal stress of each monitored section's bottom fibre, N/A - M/W_bottom"),
    "section_bending_moment": ("N m", "bending moment at each monitored section, positive with the top fibre in "
                                      "tension (hogging)"),
    "section_axial_force": ("N", "axial force at each monitored section, tension positive"),
    "section_shear_force": ("N", "shear force at each monitored section: the inboard part's push on the outboard "
                                 "part along the section's upward normal"),
}
SECTION_SIGNALS = ("section_stress_top", "section_stress_bottom", "section_bending_moment", "section_axial_force",
                   "section_shear_force")
# a spatial boom's (absent when planar): the lateral response, and the slew drive's (absent without [slew])
SIGNALS.update({
    "tip5_lateral_position": ("m", "link-5 tip's position normal to the boom plane of the slew command (world y "
                                   "turned by the command; world y at 0)"),
    "tip5_lateral_acceleration": ("m s-2", "link-5 tip's world-frame acceleration normal to the boom plane of the "
                                           "slew command (accelerometer site)"),
    "slew_angle": ("rad", "turret slew angle about the vertical axis"),
    "slew_angle_command": ("rad", "slew angle command (the slew drive's servo set-point, [[slews]])"),
    "slew_torque": ("N m", "slew drive torque on the turret, k (u - psi) - c psi'"),
})
LATERAL_SIGNALS = ("tip5_lateral_position", "tip5_lateral_acceleration")
SLEW_SIGNALS = ("slew_angle", "slew_angle_command", "slew_torque")


class Recorder:
    """The preallocated record of one run: ``n_samples`` rows of every signal of `SIGNALS`.

    ``row`` is the sample being written; the loop calls `record` at the sampled instant, lets `sensors_then_load`
    run inside the next boom step (or calls `record_sensors` after a forward pass when no step follows), then
    `next_row`.
    """

    def __init__(self, physics, coupling, pump, n_samples: int, control_loop=None):
        m, d = physics.model, physics.data
        boom = physics.boom
        nl, nj = boom.n_links, len(physics.cylinder_joints)
        self.n_samples = n_samples
        self.row = 0
        shapes = {"tip3_acceleration": (2,), "tip5_acceleration": (2,), "tip3_position": (2,), "tip5_position": (2,),
                  "inclination": (nl,), "joint_angle": (nj,), "cylinder_stroke": (nj,),
                  "cylinder_stroke_command": (nj,), "cylinder_force": (nj,), "cylinder_pressure": (nj,),
                  "cylinder_piston_pressure": (nj,), "cylinder_rod_pressure": (nj,), "cylinder_valve_opening": (nj,),
                  "pump_inlet_pressure": (), "pump_concrete_flow": (), "pump_oil_flow": (),
                  "pump_chamber_pressure": (4,), "pump_piston_position": (2,), "pump_s_valve": (), "head": (),
                  "pipe_force_on_link": (nl, 2), "pipe_path": (coupling.path_points_m.shape[0], 2),
                  "control_correction": (nj,)}
        spots = boom.sections.hot_spots
        #: the monitored sections' forces, sampled with the sensors (None when the boom file has no hot spots)
        self.loads = SectionLoads(physics, n_samples=n_samples) if spots else None
        if self.loads is not None and boom.planar:  # the pipe forces split at the sections by where they act
            self.loads.attach_pipe(coupling.pipe_layout(), coupling.applied_forces_n, coupling.applied_path_m)
        shapes.update({name: (len(spots),) for name in SECTION_SIGNALS})
        shapes.update({name: () for name in LATERAL_SIGNALS + SLEW_SIGNALS})
        self._slew = physics.slew_actuator  # -1 without a slew drive
        absent = (() if spots else SECTION_SIGNALS) + (LATERAL_SIGNALS if boom.planar else ()) + \
            (SLEW_SIGNALS if self._slew < 0 else ())
        self.rec = {name: np.zeros((n_samples, *shapes[name])) for name in SIGNALS if name not in absent}
        self._raw_sensor = np.zeros((n_samples, m.nsensordata))
        self._raw_tips = np.zeros((n_samples, 2, 3))
        self._tips = np.array([physics.tip_site(min(3, nl)), physics.tip_site(nl)])
        # constant 0/1 matrix: the pipe forces' per-link resultants
        link_of_body = np.full(m.nbody, -1)
        for i, link in enumerate(boom.links):
            for b in range(m.nbody):
                if (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) or "").startswith(f"{link.name}_seg"):
                    link_of_body[b] = i
        force_link = link_of_body[coupling.force_body]
        self._link_scatter = np.zeros((nl, len(force_link)))
        self._link_scatter[force_link[force_link >= 0], np.nonzero(force_link >= 0)[0]] = 1.0
        self._physics, self._coupling, self._pump, self._loop = physics, coupling, pump, control_loop
        self._m, self._d = m, d
        self._main_dofs, self._actuators = physics.main_dofs, physics.actuators
        self._f_pipe = coupling.applied_forces_n  # what the boom was given
        self._bus = SensorBus(physics)
        cyl = [boom.joints[j].cylinder for j in physics.cylinder_joints]
        self._piston = np.array([c.piston_area_m2 for c in cyl])
        self._annulus = np.array([c.annulus_area_m2 for c in cyl])
        self._vel_stage = mujoco.mjtStage.mjSTAGE_VEL
        self._force = np.zeros(nj)

    # ------------------------------------------------------------------ in the loop (no allocation)
    def record(self) -> None:
        """Raw copies of the signals at the sampled instant (the boom's sensors follow in the next step)."""
        i, rec, d, pump = self.row, self.rec, self._d, self._pump
        d.qpos.take(self._main_dofs, out=rec["joint_angle"][i])  # (the method: np.take's wrapper costs ~1 µs)
        valves = self._physics.valves
        if valves is not None:  # the controls carry the valves' set-point rates; the commands are the valves'
            np.copyto(rec["cylinder_stroke_command"][i], valves.command_m)
            np.copyto(rec["cylinder_valve_opening"][i], valves.opening)
        else:
            d.ctrl.take(self._actuators, out=rec["cylinder_stroke_command"][i])
        rec["pump_inlet_pressure"][i] = pump.inlet_pressure_pa()
        rec["pump_concrete_flow"][i] = pump.concrete_flow_m3_s()
        rec["pump_oil_flow"][i] = pump.oil_flow_m3_s
        rec["pump_chamber_pressure"][i] = pump.chamber_pressures_pa()
        rec["pump_piston_position"][i] = pump.piston_positions_m()
        rec["pump_s_valve"][i] = pump.s_valve_state()
        rec["head"][i] = self._coupling.head_m()
        np.dot(self._link_scatter, self._f_pipe, out=rec["pipe_force_on_link"][i])
        np.copyto(rec["pipe_path"][i], self._coupling.path_points_m)
        if self._loop is not None:
            np.copyto(rec["control_correction"][i], self._loop.correction)
        if self._slew >= 0:
            rec["slew_angle_command"][i] = d.ctrl[self._slew]

    def record_sensors(self) -> None:
        """The boom's sensor data and tip positions at the sampled instant."""
        i = self.row
        np.copyto(self._raw_sensor[i], self._d.sensordata)
        self._d.site_xpos.take(self._tips, 0, self._raw_tips[i])
        chambers = self._physics.chambers  # the chamber pressures at this instant's cylinder forces
        self._d.actuator_force.take(self._actuators, out=self._force)
        chambers.update(self._force)
        np.copyto(self.rec["cylinder_piston_pressure"][i], chambers.piston_pa)
        np.copyto(self.rec["cylinder_rod_pressure"][i], chambers.rod_pa)
        if self.loads is not None:
            self.loads.sample(i)

    def sensors_then_load(self) -> None:
        """Inside the first step of a sampled coupling interval (`BoomPhysics.step`'s ``between``): the
        acceleration stage and sensors of the state at t_k with the previous interval's pipe forces (what a full
        ``mj_forward`` would give, without recomputing the position and velocity stages), then the new pipe
        forces for the step."""
        mujoco.mj_forwardSkip(self._m, self._d, self._vel_stage, 0)
        self.record_sensors()
        self._coupling.write_xfrc()

    def next_row(self) -> None:
        self.row += 1

    # ------------------------------------------------------------------ after the run
    def signals(self) -> dict[str, np.ndarray]:
        """The recorded rows by signal name, with the boom's named signals derived from the raw sensor rows."""
        n, rec, bus = self.row, self.rec, self._bus
        boom = self._physics.boom
        nl = boom.n_links
        y = bus.from_sensordata(self._raw_sensor[:n])
        g = bus.groups
        for which, li in (("tip3", min(2, nl - 1)), ("tip5", nl - 1)):
            i = bus.index(f"{boom.links[li].name}_tip_acceleration_x_m_s2")
            rec[f"{which}_acceleration"][:n] = y[:, i : i + 2]
        rec["tip3_position"][:n] = self._raw_tips[:n, 0][:, [0, 2]]
        rec["tip5_position"][:n] = self._raw_tips[:n, 1][:, [0, 2]]
        rec["inclination"][:n] = y[:, g["inclination"]]
        rec["cylinder_stroke"][:n] = y[:, g["cylinder_stroke"]]
        f = y[:, g["cylinder_force"]]
        rec["cylinder_force"][:n] = f
        rec["cylinder_pressure"][:n] = np.where(f >= 0, f / self._piston, -f / self._annulus)
        if not boom.planar:
            self._lateral(rec, n)
        if self.loads is not None:
            self.loads.row = n
            sf = self.loads.resultants()
            rec["section_stress_top"][:n] = sf.stress_top_pa / 1e6
            rec["section_stress_bottom"][:n] = sf.stress_bottom_pa / 1e6
            rec["section_bending_moment"][:n] = sf.bending_moment_nm
            rec["section_axial_force"][:n] = sf.axial_force_n
            rec["section_shear_force"][:n] = sf.shear_force_n
        return {k: v[:n] for k, v in rec.items()}

    def _lateral(self, rec, n: int) -> None:
        """The spatial boom's signals from the raw rows: the slew sensors, and the tip's world position and
        acceleration (FRAMELINACC, world frame; gravity has no y part) projected on the normal of the commanded
        boom plane (-sin u, cos u, 0) about the slew axis (world z through the origin); the tips' horizontal
        positions along that plane (cos u, sin u, 0)."""
        m, raw = self._m, self._raw_sensor[:n]
        adr = lambda name: int(m.sensor_adr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, name)])  # noqa: E731
        u = rec["slew_angle_command"][:n] if self._slew >= 0 else np.zeros(n)
        s, c = np.sin(u), np.cos(u)
        tip = self._raw_tips[:n, 1]
        rec["tip5_lateral_position"][:n] = -s * tip[:, 0] + c * tip[:, 1]
        # the tips' horizontal positions along that plane (c, s, 0): a slew turns the boom, not its read-outs
        rec["tip5_position"][:n, 0] = c * tip[:, 0] + s * tip[:, 1]
        rec["tip3_position"][:n, 0] = c * self._raw_tips[:n, 0, 0] + s * self._raw_tips[:n, 0, 1]
        a = adr(f"{self._physics.boom.links[-1].name}_tip_linacc")
        rec["tip5_lateral_acceleration"][:n] = -s * raw[:, a] + c * raw[:, a + 1]
        if self._slew >= 0:
            rec["slew_angle"][:n] = raw[:, adr("slew_angle")]
            rec["slew_torque"][:n] = raw[:, adr("slew_torque")]
