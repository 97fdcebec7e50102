"""Boom/pump co-simulation (paper section V, Fig. 10): the two models advanced together on a coupling step.

Coupling scheme (sequential, pump first; coupling step T_c = ``scenario.coupling_step_s``, a multiple of the
boom's time step). At each coupling instant t_k:

1. the operator's stroke commands for t_k are written into the cylinders' controls;
2. the boom's state at t_k gives the pipe path and the head h (highest pipe point above the pump outlet), and
   the sensors are sampled;
3. the pump advances from t_k to t_k + T_c with that head;
4. the pipe forces of the pump's new state are written into ``xfrc_applied`` (rewritten, never accumulated) and
   the boom advances T_c with them held (MuJoCo keeps xfrc_applied across its steps); the Rayleigh α M q̇ term
   is refreshed on the same cadence (it only matters below ~1 Hz).

The pump sees the boom one coupling step late, the boom sees the pump's forces at the end of the step: a
first-order scheme in T_c whose error is measured (halving T_c changes the steady tip-acceleration RMS by about
1 %, tested below 2 %). A parallel (Jacobi) variant, with the boom's ``mj_step`` in a worker thread beside the pump,
was measured: twice slower on this 2-core machine (thread wake-up latency per step) and with a larger coupling
error (2.2 %), so it was dropped. The concrete in the pipe is carried as mass by the boom (the boom file's pipeline).
"""

from __future__ import annotations

import math
import sys
import time

import mujoco
import numpy as np

from boompump.boom.boomfile import Boom, load_boom
from boompump.coupling.pipe_forces import PipeCoupling
from boompump.errors import InputError, SimulationDiverged
from boompump.boom.physics import BoomPhysics
from boompump.progress import ProgressBar
from boompump.cosim.results import Results
from boompump.cosim.scenario import Scenario

TIP_LINKS = (3, 5)


class _Scatter:
    """``target[index] = value`` behind a slice-assignment interface (for non-contiguous actuator indices)."""

    def __init__(self, target, index):
        self.target, self.index = target, index

    def __setitem__(self, key, value):
        self.target[self.index] = value


def minimum_jerk(u: float) -> float:
    """Minimum-jerk profile 0..1 (zero velocity and acceleration at both ends)."""
    if u <= 0.0:
        return 0.0
    if u >= 1.0:
        return 1.0
    return u * u * u * (10.0 + u * (-15.0 + 6.0 * u))


class CoSimulation:
    """The boom (MuJoCo) and the pump (Python) of a scenario, coupled through the pipe forces."""

    def __init__(self, scenario: Scenario, boom: Boom | None = None, controller=None, noise="default",
                 limits=None, controller_start: str = "bumpless"):
        """``controller``: a controller of `boompump.controllers` (it sees only the sensor vector of
        `boompump.boom.sensors`, at its own sample time, and returns stroke-command corrections added to the operator's);
        ``noise``: its `SensorNoise` ("default": the realistic defaults; None: noiseless); ``limits``: its
        `ActuatorLimits` (None: the defaults); ``controller_start``: "bumpless" or "rest" (`ControlLoop`)."""
        self.scenario = scenario
        boom = boom or load_boom(scenario.boom)
        if scenario.pipe_filled is not None:
            boom = boom.with_pipe(scenario.pipe_filled)
        self.boom = boom
        dt = boom.simulation.timestep_s
        ratio = scenario.coupling_step_s / dt
        self.steps_per_coupling = int(round(ratio))
        if self.steps_per_coupling < 1 or abs(ratio - self.steps_per_coupling) > 1e-6:
            raise InputError(f"coupling_step_s: must be a multiple of the boom's time step {dt:g} s, "
                             f"got {scenario.coupling_step_s:g}")
        sample_dt = 1.0 / scenario.sample_rate_hz
        r = sample_dt / scenario.coupling_step_s
        self.couplings_per_sample = max(int(round(r)), 1)
        if abs(r - self.couplings_per_sample) > 1e-6:
            raise InputError(f"sample_rate_hz: the sample interval must be a multiple of coupling_step_s "
                             f"({scenario.coupling_step_s:g} s), got 1/{scenario.sample_rate_hz:g} s")
        angles = list(scenario.angles_deg) if scenario.angles_deg is not None else None
        self.physics = BoomPhysics(boom, scenario.config, angles_deg=angles,
                                   damping_update_steps=self.steps_per_coupling,
                                   # the oil stiffness follows the valve set-point, which moves slowly: 10 Hz
                                   stiffness_update_steps=max(100, self.steps_per_coupling))
        self.start_angles_rad = self.physics.target_angles_rad.copy()
        self.start_commands = self.physics.data.ctrl.copy()
        self._plan_movements()
        from boompump.pump import config as pump_config
        from boompump.pump import oil_side
        from boompump.pump.model import Pump

        self.coupling = PipeCoupling(self.physics, pump_config.load_pump(scenario.pump_file))
        params = self.coupling.pump_params
        self.pump = None
        self._q_nominal = 0.0
        if scenario.pump is not None:
            sched = scenario.pump
            if sched.oil_flow_m3_s is not None:
                self._q_nominal = oil_side.check_oil_flow(params, sched.oil_flow_m3_s)
            else:
                f = sched.stroke_frequency_hz if sched.profile is None else sched.profile[0][1]
                self._q_nominal = oil_side.oil_flow_for_stroke_frequency(params, f)
            self._flow_for = lambda f: oil_side.oil_flow_for_stroke_frequency(params, f)
        self.pump = Pump(params, oil_flow_m3_s=0.0)
        if controller is None and scenario.controller is not None:
            from boompump.controllers import make_controller

            name, cparams = scenario.controller
            controller = make_controller(name, boom, scenario.config or boom.default_config, **dict(cparams))
        self.controller = controller
        self.control_loop = None
        if controller is not None:
            from boompump.cosim.control_loop import ActuatorLimits, ControlLoop, SensorNoise
            from boompump.boom.sensors import SensorBus

            period = controller.sample_time_s / dt
            p = int(round(period))
            K = self.steps_per_coupling
            if p < 1 or abs(period - p) > 1e-6 or (K % p and p % K):
                raise InputError(f"controller sample time: must be a multiple or a divisor of the coupling step "
                                 f"({scenario.coupling_step_s:g} s) in boom steps ({dt:g} s), got "
                                 f"{controller.sample_time_s:g} s")
            self.control_steps = p
            self.control_loop = ControlLoop(controller, SensorBus(self.physics), self.physics,
                                            SensorNoise() if noise == "default" else noise,
                                            limits if limits is not None else ActuatorLimits(), controller_start,
                                            stroke_counter=self.pump.stroke_count)

    # ------------------------------------------------------------------ movements
    def _plan_movements(self) -> None:
        """Trimmed stroke commands at the start and end of every movement (static equilibria, computed once)."""
        boom = self.boom
        scratch = BoomPhysics(boom, angles_deg=list(np.degrees(self.start_angles_rad)))
        plan = []
        q = self.start_angles_rad.copy()
        u_from = self.start_commands.copy()
        for k, mv in enumerate(self.scenario.movements):
            if mv.to_config is not None:
                q_to = boom.angles(mv.to_config)
            elif mv.angles_deg is not None:
                if len(mv.angles_deg) != boom.n_links:
                    raise InputError(f"movements[{k}].angles_deg: expected {boom.n_links} angles")
                q_to = np.radians(mv.angles_deg)
            else:
                if len(mv.delta_deg) != boom.n_links:
                    raise InputError(f"movements[{k}].delta_deg: expected {boom.n_links} angles")
                q_to = q + np.radians(mv.delta_deg)
            try:
                scratch.set_configuration(angles_rad=q_to)
            except InputError as exc:
                raise InputError(f"movements[{k}]: {exc}") from None
            u_to = scratch.data.ctrl.copy()
            plan.append((mv.start_s, mv.duration_s, u_from.copy(), u_to))
            q, u_from = q_to, u_to
        self._plan = plan
        self._u = self.start_commands.copy()

    def commands_at(self, t: float) -> np.ndarray:
        """Operator stroke commands at time t, m (written into a preallocated array)."""
        u = self._u
        u[:] = self.start_commands
        for start, dur, u0, u1 in self._plan:
            if t < start:
                break
            s = minimum_jerk((t - start) / dur)
            np.subtract(u1, u0, out=u)
            u *= s
            u += u0
        return u

    # ------------------------------------------------------------------ run
    def run(self, progress: bool | None = None, on_frame=None, frame_every_s: float | None = None) -> Results:
        """Run the scenario. ``on_frame(t)``, if given, is called at the coupling instant nearest each multiple of
        ``frame_every_s`` (the state is the boom's and the pump's at t; it must not change them): the clip hook of
        `boompump.render.clips`, which reads the state without slowing the physics. Without it the loop is unchanged."""
        sc = self.scenario
        physics, coupling, pump = self.physics, self.coupling, self.pump
        m, d = physics.model, physics.data
        boom = self.boom
        n_couple = int(round(sc.duration_s / sc.coupling_step_s))
        n_samples = n_couple // self.couplings_per_sample + 1
        cyl_idx = physics.cylinder_joints
        nj = len(cyl_idx)
        nl = boom.n_links
        rec = {
            "tip3_acceleration": np.zeros((n_samples, 2)),
            "tip5_acceleration": np.zeros((n_samples, 2)),
            "tip3_position": np.zeros((n_samples, 2)),
            "tip5_position": np.zeros((n_samples, 2)),
            "inclination": np.zeros((n_samples, nl)),
            "joint_angle": np.zeros((n_samples, nj)),
            "cylinder_stroke": np.zeros((n_samples, nj)),
            "cylinder_stroke_command": np.zeros((n_samples, nj)),
            "cylinder_force": np.zeros((n_samples, nj)),
            "cylinder_pressure": np.zeros((n_samples, nj)),
            "pump_inlet_pressure": np.zeros(n_samples),
            "pump_concrete_flow": np.zeros(n_samples),
            "pump_oil_flow": np.zeros(n_samples),
            "pump_chamber_pressure": np.zeros((n_samples, 4)),
            "pump_piston_position": np.zeros((n_samples, 2)),
            "pump_s_valve": np.zeros(n_samples),
            "head": np.zeros(n_samples),
            "pipe_force_on_link": np.zeros((n_samples, nl, 2)),
            "pipe_path": np.zeros((n_samples, coupling._points.shape[0], 2)),
            "control_correction": np.zeros((n_samples, nj)),
        }
        units = {
            "tip3_acceleration": "m s-2", "tip5_acceleration": "m s-2", "tip3_position": "m", "tip5_position": "m",
            "inclination": "rad", "joint_angle": "rad", "cylinder_stroke": "m", "cylinder_stroke_command": "m",
            "cylinder_force": "N", "cylinder_pressure": "Pa", "pump_inlet_pressure": "Pa",
            "pump_concrete_flow": "m3 s-1", "pump_oil_flow": "m3 s-1", "pump_chamber_pressure": "Pa",
            "pump_piston_position": "m", "pump_s_valve": "1", "head": "m", "pipe_force_on_link": "N",
            "pipe_path": "m", "control_correction": "m",
        }
        desc = {
            "tip3_acceleration": "world-frame (x, z) acceleration of the tip of link 3 (accelerometer site), gravity removed",
            "tip5_acceleration": "world-frame (x, z) acceleration of the tip of link 5 (accelerometer site), gravity removed",
            "tip3_position": "world (x, z) of the tip of link 3", "tip5_position": "world (x, z) of the tip of link 5",
            "inclination": "inclinometer of each link: mid-span angle from horizontal",
            "joint_angle": "main joint angles", "cylinder_stroke": "cylinder strokes (extension beyond retracted)",
            "cylinder_stroke_command": "stroke commands (operator profile plus any controller correction)",
            "cylinder_force": "cylinder forces, positive pushing",
            "cylinder_pressure": "cylinder load pressure: force over piston (push) or annulus (pull) area",
            "pump_inlet_pressure": "pipeline inlet pressure, gauge", "pump_concrete_flow": "concrete flow into the line",
            "pump_oil_flow": "main oil flow command", "pump_chamber_pressure": "oil chamber pressures C1..C4, gauge",
            "pump_piston_position": "concrete piston strokes", "pump_s_valve": "S-valve state (0/1 cylinder, 2 swinging)",
            "head": "static head: highest pipe point above the pump outlet",
            "pipe_force_on_link": "resultant pipe force (x, z) on each link",
            "pipe_path": "pipe points (x, z), pump outlet first",
            "control_correction": "the controller's stroke-command corrections as applied (zero without a controller)",
        }
        link_of_body = np.full(m.nbody, -1)
        for i, link in enumerate(boom.links):
            for b in range(m.nbody):
                name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) or ""
                if name.startswith(f"{link.name}_seg"):
                    link_of_body[b] = i
        force_link = link_of_body[coupling.force_body]
        link_scatter = np.zeros((nl, len(force_link)))  # constant 0/1 matrix: per-link resultants
        link_scatter[force_link[force_link >= 0], np.nonzero(force_link >= 0)[0]] = 1.0
        tip3 = physics._tip_sites[min(2, nl - 1)]
        tip5 = physics._tip_sites[nl - 1]
        lo = np.array([boom.joints[j].limits_rad[0] for j in cyl_idx]) - math.radians(3.0)
        hi = np.array([boom.joints[j].limits_rad[1] for j in cyl_idx]) + math.radians(3.0)
        sched = sc.pump
        show = sys.stderr.isatty() if progress is None else progress
        total = sc.duration_s
        bar = ProgressBar(total, show, lambda t, rate, eta: f"{100 * t / total:5.1f} %  t = {t:7.2f} / {total:.1f} s  "
                                                            f"{rate:6.1f}x real time  ETA {eta:5.1f} s")
        status = "complete"
        Tc = sc.coupling_step_s
        K = self.steps_per_coupling
        sample = 0
        wall0 = time.perf_counter()
        mujoco.mj_forward(m, d)

        raw_sensor = np.zeros((n_samples, m.nsensordata))
        raw_tips = np.zeros((n_samples, 2, 3))
        tips = np.array([tip3, tip5])
        main_dofs, actuators = physics.main_dofs, physics.actuators
        sensordata, site_xpos, qpos, ctrl = d.sensordata, d.site_xpos, d.qpos, d.ctrl
        f_pipe = coupling.forces.forces_n
        points = coupling._points

        def record_sensors() -> None:
            """The boom's sensors at t_k, with the pipe forces that acted up to t_k (those of the pump at t_k)."""
            i = sample
            np.copyto(raw_sensor[i], sensordata)
            np.take(site_xpos, tips, axis=0, out=raw_tips[i])

        vel_stage = mujoco.mjtStage.mjSTAGE_VEL

        def sample_then_load() -> None:
            """Inside the first step of a sampled coupling interval (`BoomPhysics.step`'s ``between``): the
            acceleration stage and sensors of the state at t_k with the previous interval's pipe forces (what a
            full ``mj_forward`` would give, without recomputing the position and velocity stages), then the new
            pipe forces for the step."""
            mujoco.mj_forwardSkip(m, d, vel_stage, 0)
            record_sensors()
            coupling.write_xfrc()

        def record(i: int) -> None:  # raw copies only; named signals are derived after the run
            np.take(qpos, main_dofs, out=rec["joint_angle"][i])
            np.take(ctrl, actuators, out=rec["cylinder_stroke_command"][i])
            rec["pump_inlet_pressure"][i] = pump.inlet_pressure_pa()
            rec["pump_concrete_flow"][i] = pump.concrete_flow_m3_s()
            rec["pump_oil_flow"][i] = pump.oil_flow_m3_s
            rec["pump_chamber_pressure"][i] = pump.chamber_pressures_pa()
            rec["pump_piston_position"][i] = pump.piston_positions_m()
            rec["pump_s_valve"][i] = pump.s_valve_state()
            rec["head"][i] = coupling.head_m()
            np.dot(link_scatter, f_pipe, out=rec["pipe_force_on_link"][i])
            np.copyto(rec["pipe_path"][i], points)
            if loop is not None:
                np.copyto(rec["control_correction"][i], loop.correction)

        from boompump.boom.sensors import SensorBus

        bus = SensorBus(physics)
        piston = np.array([boom.joints[j].cylinder.piston_area_m2 for j in cyl_idx])
        annulus = np.array([boom.joints[j].cylinder.annulus_area_m2 for j in cyl_idx])

        def derive(n: int) -> None:
            """Named boom signals from the raw sensor rows (the sensor read-out of `boompump.boom.sensors`)."""
            y = bus.from_sensordata(raw_sensor[:n])
            g = bus.groups
            for which, li in (("tip3", min(2, nl - 1)), ("tip5", nl - 1)):
                i = bus.index(f"{boom.links[li].name}_tip_acceleration_x_m_s2")
                rec[f"{which}_acceleration"][:n] = y[:, i : i + 2]
            rec["tip3_position"][:n] = raw_tips[:n, 0][:, [0, 2]]
            rec["tip5_position"][:n] = raw_tips[:n, 1][:, [0, 2]]
            rec["inclination"][:n] = y[:, g["inclination"]]
            rec["cylinder_stroke"][:n] = y[:, g["cylinder_stroke"]]
            f = y[:, g["cylinder_force"]]
            rec["cylinder_force"][:n] = f
            rec["cylinder_pressure"][:n] = np.where(f >= 0, f / piston, -f / annulus)

        # Initial state: pump stopped, line full and settled at the static head (a 2 s pre-roll of the pump alone,
        # so that the pump's start-up from zero pressure does not knock the boom at t = 0).
        coupling.update_path()
        for _ in range(int(round(2.0 / Tc))):
            pump.advance(Tc, coupling.head_m())
        coupling.compute(pump)
        coupling.write_xfrc()
        try:
            u_lo = m.actuator_ctrlrange[physics.actuators, 0].copy()
            u_hi = m.actuator_ctrlrange[physics.actuators, 1].copy()
            q_main = np.zeros(len(physics.main_dofs))
            qvel = d.qvel
            q_flow = -1.0
            frame_i, frame_k = 0, 0 if on_frame is not None else -1
            loop = self.control_loop
            P = self.control_steps if loop is not None else K
            sub = K // P if P < K else 1  # controller samples per coupling step
            u_cmd = np.zeros(len(actuators))
            # the cylinders' controls as a view when they are contiguous (they are in generated models)
            a0 = int(actuators[0])
            contiguous = np.array_equal(actuators, np.arange(a0, a0 + len(actuators)))
            ctrl_act = d.ctrl[a0 : a0 + len(actuators)] if contiguous else _Scatter(d.ctrl, actuators)
            check_every = max(1, int(round(0.1 / Tc)))  # divergence checks every 0.1 s of simulated time
            for k in range(n_couple + 1):
                t = k * Tc
                u = self.commands_at(t)
                if loop is not None and (k * K) % P == 0:
                    loop.update(u)  # sensors as of the last physics step (1 ms acquisition latency)
                if loop is not None:
                    np.add(u, loop.correction, out=u_cmd)
                    u = u_cmd
                np.maximum(u, u_lo, out=u)  # (np.clip's wrapper costs several µs per call)
                np.minimum(u, u_hi, out=u)
                ctrl_act[:] = u
                coupling.update_path()
                head = coupling.head_m()
                sampling = k % self.couplings_per_sample == 0 and sample < n_samples
                if sampling:
                    record(sample)  # the boom's sensors follow inside the next step (sample_then_load)
                if k == frame_k:
                    mujoco.mj_forward(m, d)  # the clip's frame sees the kinematics of t exactly
                while k == frame_k:  # several frames per coupling step repeat the state
                    on_frame(t)
                    frame_i += 1
                    frame_k = int(round(frame_i * frame_every_s / Tc))
                if k == n_couple:
                    if sampling:  # no step follows: the last sample's sensors from a forward pass
                        mujoco.mj_forward(m, d)
                        record_sensors()
                        sample += 1
                    break
                if sched is not None:
                    q = (self._q_nominal if sched.profile is None else self._flow_for(sched.frequency_at(t, 0.0))) \
                        * sched.ramp(t)
                    if q != q_flow:  # validated once per change, not every step
                        pump.set_oil_flow(q)
                        q_flow = q
                pump.advance(Tc, head)  # the pump first, with the boom's head at t_k ...
                coupling.compute(pump)  # ... then the boom, with the pump's forces at t_k + T_c
                if sampling:
                    after = sample_then_load  # samples t_k, then writes the new forces, inside the first step
                else:
                    after = None
                    coupling.write_xfrc()
                if sub > 1:
                    u_op = self._u  # the operator's command (commands_at's buffer) holds over the coupling step
                    physics.step(P, after)
                    for _ in range(sub - 1):
                        loop.update(u_op)
                        np.add(u_op, loop.correction, out=u_cmd)
                        np.maximum(u_cmd, u_lo, out=u_cmd)
                        np.minimum(u_cmd, u_hi, out=u_cmd)
                        ctrl_act[:] = u_cmd
                        physics.step(P)
                else:
                    physics.step(K, after)
                if sampling:
                    sample += 1
                if k % check_every:
                    bar.update((k + 1) * Tc)
                    continue
                np.take(d.qpos, main_dofs, out=q_main)
                if not math.isfinite(qvel.sum()) or (q_main < lo).any() or (q_main > hi).any():
                    bad = "non-finite state" if not math.isfinite(qvel.sum()) else "a main joint went past its limit"
                    raise SimulationDiverged(d.time, bad)
                bar.update((k + 1) * Tc)
        except SimulationDiverged as exc:
            status = f"diverged: {exc}"
        except KeyboardInterrupt:
            status = "interrupted"
        finally:
            bar.close()
        wall = time.perf_counter() - wall0
        n = sample
        derive(n)
        time_s = np.arange(n) * Tc * self.couplings_per_sample
        from boompump.boom.modal import modes

        try:
            f_n = modes(BoomPhysics(boom, angles_deg=list(np.degrees(self._final_angles()))), 5).frequencies_hz.tolist()
        except Exception:  # noqa: BLE001 - natural frequencies are an annotation, never a reason to lose results
            f_n = []
        return Results(boom, sc, time_s, {k: v[:n] for k, v in rec.items()}, units, desc, status, wall, f_n,
                       n_couple * K)

    def _final_angles(self) -> np.ndarray:
        """Joint angles the scenario ends in (the last movement's target, or the start)."""
        q = self.start_angles_rad.copy()
        for mv in self.scenario.movements:
            if mv.to_config is not None:
                q = self.boom.angles(mv.to_config)
            elif mv.angles_deg is not None:
                q = np.radians(mv.angles_deg)
            else:
                q = q + np.radians(mv.delta_deg)
        return q


def run_scenario(scenario: Scenario, progress: bool | None = None, boom: Boom | None = None) -> Results:
    return CoSimulation(scenario, boom=boom).run(progress)
