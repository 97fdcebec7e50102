"""Boom/pump co-simulation (paper section V, Fig. 10): the two models advanced together on a coupling step.

Coupling scheme (sequential, pump first; coupling step T_c = ``scenario.coupling_step_s``, a multiple of the
boom's time step). At each coupling instant t_k:

1. the operator's stroke commands for t_k are written into the cylinders' controls;
2. the boom's state at t_k gives the pipe path and the head h (highest pipe point above the pump outlet), and
   the sensors are sampled;
3. the pump advances from t_k to t_k + T_c with that head;
4. the pipe forces of the pump's new state are written into ``xfrc_applied`` (rewritten, never accumulated) and
   the boom advances T_c with them held (MuJoCo keeps xfrc_applied across its steps), in blocks of
   ``scenario.force_step_s`` (5 ms): the compressible line's mean forces over each block (the boom gets the step's
   impulse at 5 ms resolution, `boompump.coupling.line_forces`), the rigid column's at each block's end; the Rayleigh α M q̇
   term is refreshed on the coupling cadence (it only matters below ~1 Hz).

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
from boompump.boom.physics import BoomPhysics
from boompump.boom.valves import ProportionalValves
from boompump.cosim.recorder import SIGNALS, Recorder
from boompump.cosim.results import Results
from boompump.cosim.scenario import Scenario
from boompump.cosim.control_loop import Commands
from boompump.cosim.slew import plan_slews
from boompump.coupling.line_forces import make_coupling, make_pump
from boompump.errors import InputError, SimulationDiverged
from boompump.progress import ProgressBar
from boompump.pump import config as pump_config
from boompump.pump import oil_side
from boompump.pump.model import Pump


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

    #: whether this class carries out a scenario's ``[[tip_moves]]`` / ``tip_velocity`` (planned into stroke commands
    #: by `boompump.motion.simulate.TrajectorySimulation`); this one refuses them rather than ignore them
    follows_tip_moves = False

    def __init__(self, scenario: Scenario, boom: Boom | None = None, controller=None, noise="default",
                 limits=None, controller_start: str = "bumpless"):
        """``controller``: a controller of `boompump.controllers` (it sees only the sensor vector of
        `boompump.boom.sensors`, at its own sample time, and returns stroke-command corrections added to the operator's);
        ``noise``: its `SensorNoise` ("default": the realistic defaults; None: noiseless); ``limits``: its
        `ActuatorLimits` (None: the defaults); ``controller_start``: "bumpless" or "rest" (`ControlLoop`). On a spatial
        boom ``controller`` may be a pair (a cylinder controller, a lateral one through the slew drive, e.g.
        ``(make_controller("lqg", boom), make_controller("lqg-lateral", boom))``, at the same sample time): both run,
        `control_loop` the cylinders' and `lateral_loop` the slew drive's."""
        if (scenario.tip_moves or scenario.tip_velocity) and not self.follows_tip_moves:
            raise InputError("tip_moves: a scenario with tip moves runs through boompump.motion (`boompump simulate` "
                             "plans them; in Python boompump.motion.simulate.run_tip_scenario)")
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
        self.slews = plan_slews(scenario.slews, self.physics)  # the slew control's schedule ([[slews]]; None without)
        self.coupling = make_coupling(self.physics, pump_config.load_pump(scenario.pump_file))
        # the pipe forces held in blocks of force_step_s (at most the coupling step) within each coupling step
        # (a boom step longer than the force step: one block per boom step at most)
        force_steps = max(min(scenario.force_step_s, scenario.coupling_step_s) / dt, 1.0)
        blocks = self.steps_per_coupling / round(force_steps)
        if abs(force_steps - round(force_steps)) > 1e-6 or abs(blocks - round(blocks)) > 1e-6:
            raise InputError(f"force_step_s: must be a multiple of the boom's time step {dt:g} s and divide "
                             f"coupling_step_s ({scenario.coupling_step_s:g} s), got {scenario.force_step_s:g}")
        self.coupling.force_blocks = int(round(blocks))
        params = self.coupling.pump_params
        self.nominal_oil_flow_m3_s = 0.0  # the schedule's steady oil flow (at the profile's first frequency)
        if scenario.pump is not None:
            sched = scenario.pump
            if sched.oil_flow_m3_s is not None:
                self.nominal_oil_flow_m3_s = oil_side.check_oil_flow(params, sched.oil_flow_m3_s)
            else:
                f = sched.stroke_frequency_hz if sched.profile is None else sched.profile[0][1]
                self.nominal_oil_flow_m3_s = oil_side.oil_flow_for_stroke_frequency(params, f)
        self.pump = make_pump(self.coupling, oil_flow_m3_s=0.0)
        if controller is None and scenario.controller is not None:
            from boompump.controllers import make_controller

            name, cparams = scenario.controller
            controller = make_controller(name, boom, scenario.config or boom.default_config, **dict(cparams))
        lateral = None  # the lateral controller of a pair (cylinders, slew drive)
        if isinstance(controller, tuple):
            if len(controller) != 2 or self.lateral_control(controller[0]) or not self.lateral_control(controller[1]):
                raise InputError("controller: a pair is (a cylinder controller, a lateral controller through the "
                                 "slew drive)")
            if controller[0].sample_time_s != controller[1].sample_time_s:
                raise InputError(f"controller: the pair's sample times differ ({controller[0].sample_time_s:g} s, "
                                 f"{controller[1].sample_time_s:g} s)")
            controller, lateral = controller
        self.controller = controller
        self.control_loop = None
        self.lateral_loop = None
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
            if self.lateral_control(controller) or lateral is not None:  # through the slew drive: `Commands` adds
                from boompump.cosim.control_loop import LateralLoop  # its slew correction

                if self.boom.planar or self.physics.slew_actuator < 0:
                    raise InputError(f"controller: {(lateral or controller).name!r} acts through the slew drive; the "
                                     f"boom {self.boom.name!r} has none (a spatial boom with a [slew] table)")
            if lateral is not None:
                self.lateral_loop = LateralLoop(lateral, SensorBus(self.physics), self.physics,
                                                SensorNoise() if noise == "default" else noise, controller_start,
                                                stroke_counter=self.pump.stroke_count)
            if self.lateral_control(controller):
                self.control_loop = LateralLoop(controller, SensorBus(self.physics), self.physics,
                                                SensorNoise() if noise == "default" else noise, controller_start,
                                                stroke_counter=self.pump.stroke_count)
            else:
                self.control_loop = ControlLoop(controller, SensorBus(self.physics), self.physics,
                                                SensorNoise() if noise == "default" else noise,
                                                limits if limits is not None else ActuatorLimits(), controller_start,
                                                stroke_counter=self.pump.stroke_count)
        # the cylinders' proportional valves (`boompump.boom.valves`), commissioned at the starting equilibrium: from
        # here on the stroke commands reach the cylinders through them (`control_loop.Commands`)
        self.valves = ProportionalValves(self.physics)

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

    def oil_flow_for(self, stroke_frequency_hz: float) -> float:
        """The pump's main oil flow for a stroke frequency (Hz), m³/s."""
        return oil_side.oil_flow_for_stroke_frequency(self.coupling.pump_params, stroke_frequency_hz)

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
    def run(self, progress: bool | None = None, on_frame=None, frame_every_s: float | None = None,
            steady=None, periodic: bool = False) -> Results:
        """Run the scenario and return its `Results` (status "complete", "interrupted" on Ctrl-C, or "diverged: ..."
        with the signals up to then).

        ``progress``: a progress bar on stderr (default: when stderr is a terminal). ``on_frame(t)``, if given, is
        called at the coupling instant nearest each multiple of ``frame_every_s`` (s; the state is the boom's and
        the pump's at t and must not be changed): the clip hook of `boompump.render.clips`. Without it the loop is
        unchanged. ``periodic``: start on the predicted periodic steady state (`boompump.cosim.steady.periodic_start`,
        steady pumping only) instead of at rest; ``steady``: a `boompump.cosim.steady.SteadyStop`, stop when the
        per-stroke statistics have converged (at the latest at its ``max_duration_s``, which then replaces the
        scenario's duration); the results then carry ``steady`` (`StrokeMonitor.summary`: strokes simulated,
        converged, the window's start in s) and ``periodic_start`` (what the start did).
        """
        start_info = None
        if periodic:
            from boompump.cosim.steady import periodic_start

            start_info = periodic_start(self)
        sc = self.scenario
        duration_s = sc.duration_s if steady is None else steady.max_duration_s
        n_couple = int(round(duration_s / sc.coupling_step_s))
        recorder = Recorder(self.physics, self.coupling, self.pump, n_couple // self.couplings_per_sample + 1,
                            self.control_loop)
        monitor = None
        if steady is not None:
            from boompump.cosim.steady import StrokeMonitor

            monitor = StrokeMonitor(steady, recorder, self.physics, max_strokes=int(duration_s * 2.0) + 8)
        show = sys.stderr.isatty() if progress is None else progress
        total = duration_s
        bar = ProgressBar(total, show, lambda t, rate, eta: f"{100 * t / total:5.1f} %  t = {t:7.2f} / {total:.1f} s  "
                                                            f"{rate:6.1f}x real time  ETA {eta:5.1f} s")
        status = "complete"
        wall0 = time.perf_counter()
        if start_info is None:
            mujoco.mj_forward(self.physics.model, self.physics.data)
            self._preroll()
        n_done = n_couple
        try:
            n_done = self._loop(n_couple, recorder, bar, _FrameClock(on_frame, frame_every_s, sc.coupling_step_s),
                                monitor)
        except SimulationDiverged as exc:
            status = f"diverged: {exc}"
        except KeyboardInterrupt:
            status = "interrupted"
        finally:
            bar.close()
        wall = time.perf_counter() - wall0
        time_s = np.arange(recorder.row) * sc.coupling_step_s * self.couplings_per_sample
        try:
            f_n = self._final_frequencies_hz()
        except KeyboardInterrupt:  # a Ctrl-C after the loop: the results are kept, marked
            status, f_n = "interrupted", []
        res = Results(self.boom, sc, time_s, recorder.signals(), {k: u for k, (u, _) in SIGNALS.items()},
                      {k: d for k, (_, d) in SIGNALS.items()}, status, wall, f_n, n_done * self.steps_per_coupling)
        if monitor is not None:
            res.steady = monitor.summary(sc.coupling_step_s * self.couplings_per_sample)
        if start_info is not None:
            res.periodic_start = start_info
        return res

    def _preroll(self) -> None:
        """Initial state: pump stopped, line full and settled at the static head (a 2 s pre-roll of the pump alone,
        so that the pump's start-up from zero pressure does not knock the boom at t = 0)."""
        coupling, pump, Tc = self.coupling, self.pump, self.scenario.coupling_step_s
        coupling.update_path()
        coupling.start(pump)
        for _ in range(int(round(2.0 / Tc))):
            coupling.advance_pump(pump, Tc, coupling.head_m())
        coupling.compute(pump)
        coupling.write_xfrc()

    @staticmethod
    def lateral_control(controller) -> bool:
        """Whether ``controller`` acts through the slew drive (`boompump.controllers.lateral`: its sensors end with
        the lateral accelerometers) rather than the cylinders."""
        from boompump.coupling.linear_model import lateral_output_name

        return bool(controller.sensor_names) and controller.sensor_names[-1] == lateral_output_name("link5")

    def _loop(self, n_couple: int, recorder: Recorder, bar: ProgressBar, frames: "_FrameClock", monitor=None) -> int:
        """The stepping loop (module doc, steps 1-4), from t = 0 to n_couple coupling steps; allocates nothing
        (``monitor``, a `boompump.cosim.steady.StrokeMonitor`, reads each finished stroke: it may stop the loop).
        Returns the coupling steps done."""
        sc = self.scenario
        physics, coupling, pump = self.physics, self.coupling, self.pump
        Tc, K = sc.coupling_step_s, self.steps_per_coupling
        per_sample, n_samples = self.couplings_per_sample, recorder.n_samples
        commands = Commands(self)
        guard = _DivergenceGuard(physics, self.boom)
        check_every = max(1, int(round(0.1 / Tc)))  # divergence checks every 0.1 s of simulated time
        flow = _FlowSchedule(self)
        slews = None if commands.writes_slew else self.slews  # a lateral loop writes the slew command itself
        strokes = pump.stroke_count()
        for k in range(n_couple + 1):
            t = k * Tc
            commands.apply(k, t)
            if slews is not None:
                slews.apply(t)
            head = coupling.update_path_head()
            sampling = k % per_sample == 0 and recorder.row < n_samples
            if sampling:
                recorder.record()  # the boom's sensors follow inside the next step (sensors_then_load)
            if k == frames.next_k:
                frames.emit(k, t, physics)
            if k == n_couple:
                if sampling:  # no step follows: the last sample's sensors from a forward pass
                    mujoco.mj_forward(physics.model, physics.data)
                    recorder.record_sensors()
                    recorder.next_row()
                break
            flow.apply(t)
            coupling.advance_pump(pump, Tc, head)  # the pump first, with the boom's path and head at t_k ...
            coupling.compute(pump)  # ... then the boom, with the pump's forces at t_k + T_c
            if sampling:
                commands.step_boom(recorder.sensors_then_load)  # samples t_k, then loads the new forces
                recorder.next_row()
            else:
                coupling.write_xfrc()
                commands.step_boom(None)
            if k % check_every == 0:
                guard.check()
            bar.update((k + 1) * Tc)
            if monitor is not None and pump.stroke_count() != strokes:
                strokes = pump.stroke_count()
                if monitor.stroke(recorder.row):  # converged: the samples so far are the run
                    return k + 1
        return n_couple

    def _final_frequencies_hz(self) -> list[float]:
        """The first five natural frequencies of the pose the scenario ends in (an annotation of the results)."""
        from boompump.boom.modal import modes

        try:
            return modes(BoomPhysics(self.boom, angles_deg=list(np.degrees(self._final_angles()))), 5
                         ).frequencies_hz.tolist()
        except Exception:  # noqa: BLE001 - natural frequencies are an annotation, never a reason to lose results
            return []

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


class _FlowSchedule:
    """The pump's oil-flow schedule (ramp, stroke-frequency profile), validated once per change, not every step."""

    def __init__(self, sim: CoSimulation):
        self._sched = sim.scenario.pump
        self._sim = sim
        self._q = -1.0
        # without a frequency profile the flow is constant once the ramp is over (ramp() is 1 from there on)
        sched = self._sched
        self._steady_s = math.inf if sched is None or sched.profile else \
            (sched.start_s if sched.ramp_s <= 0.0 else sched.start_s + sched.ramp_s)
        self._steady = sched is None

    def apply(self, t: float) -> None:
        if self._steady:
            return
        sched, sim = self._sched, self._sim
        q = (sim.nominal_oil_flow_m3_s if sched.profile is None else sim.oil_flow_for(sched.frequency_at(t, 0.0))) \
            * sched.ramp(t)
        if q != self._q:
            sim.pump.set_oil_flow(q)
            self._q = q
        self._steady = t >= self._steady_s  # q is now the steady flow: nothing changes any more


class _DivergenceGuard:
    """Stops a run that left physical sense: a non-finite state, or a main joint 3° past its limit."""

    def __init__(self, physics: BoomPhysics, boom: Boom):
        cyl_idx = physics.cylinder_joints
        self._lo = np.array([boom.joints[j].limits_rad[0] for j in cyl_idx]) - math.radians(3.0)
        self._hi = np.array([boom.joints[j].limits_rad[1] for j in cyl_idx]) + math.radians(3.0)
        self._q = np.zeros(len(physics.main_dofs))
        self._dofs = physics.main_dofs
        self._d = physics.data

    def check(self) -> None:
        d, q = self._d, self._q
        d.qpos.take(self._dofs, out=q)
        finite = math.isfinite(d.qvel.sum())
        if not finite or (q < self._lo).any() or (q > self._hi).any():
            raise SimulationDiverged(d.time, "non-finite state" if not finite else "a main joint went past its limit")


class _FrameClock:
    """The clip hook: calls ``on_frame(t)`` at the coupling instant nearest each multiple of ``every_s``."""

    def __init__(self, on_frame, every_s: float | None, coupling_step_s: float):
        self._on_frame, self._every, self._Tc = on_frame, every_s, coupling_step_s
        self._i = 0
        self.next_k = 0 if on_frame is not None else -1

    def emit(self, k: int, t: float, physics: BoomPhysics) -> None:
        mujoco.mj_forward(physics.model, physics.data)  # the clip's frame sees the kinematics of t exactly
        while k == self.next_k:  # several frames per coupling step repeat the state
            self._on_frame(t)
            self._i += 1
            self.next_k = int(round(self._i * self._every / self._Tc))


def run_scenario(scenario: Scenario, progress: bool | None = None, boom: Boom | None = None) -> Results:
    return CoSimulation(scenario, boom=boom).run(progress)
