"""A controller in the co-simulation's loop: noisy sensors in, limited and held stroke corrections out.

The controller (any design of `boompump.controllers`: ``sample_time_s``, ``sensor_names``, ``reset``, ``output``,
``advance``) sees only the realistic sensor vector of `boompump.boom.sensors`, with the white, seeded noise of
`SensorNoise` added; its correction (m) is limited by `ActuatorLimits` (magnitude, rate from the valve's rated flow,
and the cylinder's stroke range together with the operator's command) and held until the next sample.
`LateralLoop` is the same for a lateral controller through a spatial boom's slew drive (its correction in rad, on
the slew command), and `Commands` is the co-simulation's step 1: the operator's commands plus either correction
(or both, when the simulation has a ``lateral_loop`` beside a cylinder loop), through the cylinders' valves (and the
slew servo), with the controller sampled inside a coupling step. On a spatial boom a cylinder controller's sensors
are the bus's (`boompump.coupling.linear_model.vertical_submodel`), its corrections the five strokes'.
"""

from __future__ import annotations

import math

import numpy as np

from boompump.boom.cylinders import ActuatorLimits
from boompump.boom.sensors import SensorNoise, force_noise_areas
from boompump.pump._jit import njit


@njit
def _maximum(a, b):
    """np.maximum of two floats (a NaN wins)."""
    if a != a or b != b:
        return a + b
    return a if a >= b else b


@njit
def _minimum(a, b):
    """np.minimum of two floats (a NaN wins)."""
    if a != a or b != b:
        return a + b
    return a if a <= b else b


@njit
def limit_kernel(u, u_operator, u_lo, u_hi, lim, max_step, correction):
    """`ControlLoop.update`'s limits, element by element as its former numpy calls: the stroke range with the
    operator's command, the magnitude ``lim``, the rate ``max_step`` from the last ``correction``; ``u`` clipped into
    ``correction`` (in place). Returns whether any element was limited."""
    sat = False
    for i in range(u.shape[0]):
        c = correction[i]
        lo = _maximum(_maximum(u_lo[i] - u_operator[i], -lim), c - max_step[i])
        hi = _minimum(_minimum(u_hi[i] - u_operator[i], lim), c + max_step[i])
        x = u[i]
        if x < lo or x > hi:
            sat = True
        correction[i] = _minimum(_maximum(x, lo), hi)
    return sat


class ControlLoop:
    """A controller in the loop: noisy sensors in, limited and held corrections out (see the module doc)."""

    def __init__(self, controller, bus, physics, noise: SensorNoise | None = SensorNoise(),
                 limits: ActuatorLimits = ActuatorLimits(), start: str = "bumpless", stroke_counter=None):
        """``start``: "bumpless" (the controller starts in the steady state that holding its first measurement
        would give, so it applies no correction at the first sample, whatever the pose) or "rest" (its state is
        zero: it takes the design equilibrium as the reference, e.g. to judge a release from a deflected pose).
        ``stroke_counter``: a callable returning the pump's changeover count (its end-of-stroke sensor trips), fed
        with the simulated time to a controller that has a ``stroke_clock`` (`boompump.controllers.harmonic`)."""
        if start not in ("bumpless", "rest"):
            raise ValueError(f"ControlLoop start: 'bumpless' or 'rest', got {start!r}")
        self.start = start
        self.controller = controller
        self.bus = bus
        self.sample_time_s = controller.sample_time_s
        if tuple(controller.sensor_names) != tuple(bus.names):
            extra = [n for n in controller.sensor_names if n not in bus.names]
            raise ValueError("controller: its sensors do not match the boom's sensor vector"
                             + (f" (not on the bus: {', '.join(extra)}; a spatial boom's cylinder controller is "
                                f"designed on linear_model.vertical_submodel)" if extra else ""))
        cyl = [physics.boom.joints[j].cylinder for j in physics.cylinder_joints]
        n_commands = getattr(controller, "n_commands", len(cyl))
        if n_commands != len(cyl):
            raise ValueError(f"controller: {n_commands} commands for the boom's {len(cyl)} cylinders")
        areas = np.array([c.piston_area_m2 for c in cyl])
        self.noise_std = (noise.std_for(bus.names, force_noise_areas(physics.boom, physics.cylinder_joints))
                          if noise is not None else np.zeros(bus.n))
        self._rng = np.random.default_rng(noise.seed if noise is not None else 0)
        self._noise = np.zeros(bus.n)
        self._y = np.zeros(bus.n)
        self.limits = limits
        self._max_step = limits.valve_flow_m3_s / areas * self.sample_time_s
        self.correction = np.zeros(len(cyl))
        m = physics.model
        self._u_lo = m.actuator_ctrlrange[physics.actuators, 0].copy()
        self._u_hi = m.actuator_ctrlrange[physics.actuators, 1].copy()
        self.saturated_samples = 0
        self.samples = 0
        self._started = False
        self._clock = getattr(controller, "stroke_clock", None) if stroke_counter is not None else None
        self._stroke_counter = stroke_counter
        self._data = physics.data

    def measure(self) -> np.ndarray:
        """The sensor vector with noise (the controller's view)."""
        self.bus.read(self._y)
        if self.noise_std.any():
            self._rng.standard_normal(out=self._noise)
            self._noise *= self.noise_std
            self._y += self._noise
        return self._y

    def update(self, u_operator: np.ndarray) -> np.ndarray:
        """One controller sample: measure, compute, limit; returns the correction to hold until the next sample."""
        y = self.measure()
        c = self.controller
        if self._clock is not None:
            self._clock.observe(self._stroke_counter(), self._data.time)
        if not self._started:
            c.reset(y if self.start == "bumpless" else None)
            self._started = True
        u = c.output(y)
        # stroke range with the operator's command, magnitude, rate (valve flow); one compiled call
        sat = limit_kernel(np.asarray(u, dtype=float), u_operator, self._u_lo, self._u_hi,
                           float(self.limits.max_correction_m), self._max_step, self.correction)
        c.advance(self.correction)
        self.samples += 1
        self.saturated_samples += sat
        return self.correction


class LateralLoop:
    """A lateral controller through the slew drive in the loop (`boompump.controllers.lateral`, issue 16).

    Its sensor vector is the boom's (`boompump.boom.sensors`) followed by the lateral accelerometers at the tips that
    carry accelerometers: each tip's world acceleration (its ``<link>_tip_linacc`` sensor) along the turret's current
    y axis, the normal to the boom's plane, as `boompump.coupling.linear_model` reads them, with the same seeded
    noise as `ControlLoop`. Its one output, the slew angle correction (rad), is held until the next sample and
    limited: its rate by the drive's maximum slew rate ([slew] max_rate_deg_s: |Δc| ≤ ω_max T per sample), its
    acceleration by the drive's maximum acceleration (max_acceleration_deg_s2: |Δc_k − Δc_(k−1)| ≤ α_max T²), and
    the corrected command by the slew's angle range (which wins where they conflict). Each step is the approach to
    the controller's correction from which the loop can still brake to it at the acceleration limit,
    sqrt(2 α_max T² |lag|): it never overshoots, and a correction moving at ω lags by ω²/(2 α_max) (0.3° at
    1.75°/s). Measured (boom40-crossover pumping in long-span at 0.47 Hz, where the lateral LQG's unlimited
    correction reaches 13°/s², from the 4-10 Hz response, against the drive's 5; the built-in slew stop; the
    `damp_slew` task's one-pose design at 50 Hz): a plain clip of the acceleration let the correction coast past the
    controller's, and the LQG on the crossover ran into a limit cycle (lateral tip 5.2 m std); feeding the
    controller's own step forward (its lag braked) put the LQG with the harmonic cancellation into a limit cycle
    (9.2 m/s² RMS; the step low-passed over 0.1 s) or broke `damp_slew` (+12.8 dB; over 0.5 s). As it is: the slew
    stop cut by 17.8 dB (43 % of the samples limited; 19.1 without an acceleration limit; tests/test_lateral_loop.py),
    the pumping runs' figures kept (tests/test_lateral_harmonic.py), `damp_slew` −5.2 dB in the turret's plane
    (tests/test_envs_spatial.py).

    The lateral accelerometers cannot see where the turret points, so the controller's correction is free to settle
    anywhere: in the built-in slew, long-span, it stayed 1.35° off the operator's 30° on average over the last 10 s
    (0.9 m at the tip). ``washout_s`` (default 3 s, 0: none) takes the correction's slow part out: the applied
    correction is the controller's less its first-order low-pass of time constant ``washout_s``, so at rest it
    returns to the operator's command, while the lateral modes (0.28-1.2 Hz) are still damped. Measured on that run
    when the washout was chosen (the one-pose design, no acceleration limit): the residual cut −20.2 dB without it,
    −18.9 dB with 3 s (−18.1 with 2 s), the command then 0.04° off on average; with today's scheduled design and the
    acceleration limit −17.8 dB with 3 s (tests/test_lateral_loop.py). The controller is told the correction applied
    (its estimator's input), as with every limit here.

    A controller with a ``stroke_clock`` (the harmonic cancellation through the slew drive,
    `boompump.controllers.lateral_harmonic`) gets the pump's changeover count from ``stroke_counter`` each sample,
    as in `ControlLoop`; its harmonics pass the washout, whose high-pass turns a harmonic at f by
    atan(1 / (2π f τ)) (6.7° at 0.45 Hz for 3 s; not in the canceller's secondary path, well inside its 90°).
    """

    def __init__(self, controller, bus, physics, noise: SensorNoise | None = SensorNoise(), start: str = "bumpless",
                 washout_s: float = 3.0, stroke_counter=None):
        import mujoco

        from boompump.coupling.linear_model import lateral_output_name

        if start not in ("bumpless", "rest"):
            raise ValueError(f"LateralLoop start: 'bumpless' or 'rest', got {start!r}")
        slew = physics.boom.spatial.slew if not physics.boom.planar else None
        if slew is None or physics.slew_actuator < 0:
            raise ValueError("a lateral controller needs a spatial boom with a slew drive")
        m = physics.model
        links = [n[: -len("_tip_acceleration_x_m_s2")] for n in bus.names if n.endswith("_tip_acceleration_x_m_s2")]
        names = tuple(bus.names) + tuple(lateral_output_name(link) for link in links)
        if tuple(controller.sensor_names) != names:
            raise ValueError("controller: its sensors do not match the boom's sensor vector with the lateral "
                             "accelerometers")
        self.controller, self.bus, self.start = controller, bus, start
        self.sample_time_s = controller.sample_time_s
        adr = [int(m.sensor_adr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, f"{link}_tip_linacc")])
               for link in links]
        self._acc = np.array([[a, a + 1, a + 2] for a in adr], dtype=int)  # (n_tips, 3) sensordata rows
        self._turret = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "turret")
        self._nb = bus.n
        n = len(names)
        self.noise_std = (noise.std_for(names, force_noise_areas(physics.boom, physics.cylinder_joints))
                          if noise is not None else np.zeros(n))
        self._rng = np.random.default_rng(noise.seed if noise is not None else 0)
        self._noise = np.zeros(n)
        self._y = np.zeros(n)
        self._tip = np.zeros(3)
        self._max_step = slew.max_rate_rad_s * self.sample_time_s
        self._max_dstep = slew.max_acceleration_rad_s2 * self.sample_time_s**2  # rad per sample, per sample
        self._last_step = 0.0  # the correction's last change, rad
        self._lo, self._hi = m.actuator_ctrlrange[physics.slew_actuator]
        self.correction = np.zeros(1)
        self._slow = 0.0  # the washout's low-pass of the controller's correction, rad
        self._leak = 1.0 - np.exp(-self.sample_time_s / washout_s) if washout_s > 0 else 0.0
        self.saturated_samples = 0
        self.samples = 0
        self._started = False
        self._data = physics.data
        self._clock = getattr(controller, "stroke_clock", None) if stroke_counter is not None else None
        self._stroke_counter = stroke_counter
        self._normal = physics.data.xmat[self._turret, 1::3]  # live view: the turret's y axis (column 1 of its R)

    def measure(self) -> np.ndarray:
        """The sensor vector with noise (the controller's view)."""
        d = self._data
        self.bus.read(self._y[: self._nb])
        for i, rows in enumerate(self._acc):
            np.take(d.sensordata, rows, out=self._tip)
            self._y[self._nb + i] = self._tip @ self._normal
        if self.noise_std.any():
            self._rng.standard_normal(out=self._noise)
            self._noise *= self.noise_std
            self._y += self._noise
        return self._y

    def update(self, slew_command_rad: float) -> np.ndarray:
        """One controller sample: measure, compute, limit; returns the slew correction (rad) to hold."""
        y = self.measure()
        c = self.controller
        if self._clock is not None:
            self._clock.observe(self._stroke_counter(), self._data.time)
        if not self._started:
            # at rest either way: the design's inputs are accelerations, whose steady reading is nil, so the bumpless
            # start (holding the first, noisy sample: a 0.24° jump in the built-in slew) would only amplify noise
            c.reset(None)
            self._started = True
        u = float(c.output(y)[0])
        self._slow += self._leak * (u - self._slow)
        u -= self._slow
        last, step = float(self.correction[0]), self._last_step
        u_lim = min(max(u, self._lo - slew_command_rad), self._hi - slew_command_rad)
        e = u_lim - last
        # the step towards the (range-limited) correction from which the loop can still brake to it at the
        # acceleration limit, sqrt(2 α T² |e|) (no overshoot), within the rate limit and the acceleration limit
        want = math.copysign(min(abs(e), math.sqrt(2.0 * self._max_dstep * abs(e)), self._max_step), e)
        new = last + min(max(want, step - self._max_dstep), step + self._max_dstep)
        self.correction[0] = min(max(new, self._lo - slew_command_rad), self._hi - slew_command_rad)
        self._last_step = float(self.correction[0]) - last
        c.advance(self.correction)
        self.samples += 1
        self.saturated_samples += abs(self.correction[0] - u) > 1e-12
        return self.correction


class Commands:
    """Step 1 of `boompump.cosim.simulation.CoSimulation`'s loop: the operator's stroke commands plus the controller's held corrections, clamped to the
    actuators' ranges, through the cylinders' proportional valves (`boompump.boom.valves`, updated once per coupling
    step, or per controller sample when that is shorter); and the boom's advance over a coupling step, with the
    controller sampled inside it when its sample time is shorter than the step."""

    def __init__(self, sim):
        physics = sim.physics
        m = physics.model
        actuators = physics.actuators
        self._sim, self._physics = sim, physics
        self._limits = np.ascontiguousarray(m.actuator_ctrlrange[actuators].T)  # (2, n): low, high
        self._loop = sim.control_loop
        self._K = sim.steps_per_coupling
        self._P = sim.control_steps if self._loop is not None else self._K
        self._sub = self._K // self._P if self._P < self._K else 1  # controller samples per coupling step
        # the coupling's force blocks per coupling step (the scenario's force_step_s; a rigid column has one)
        self._coupling = sim.coupling
        self._blocks = sim.coupling.force_blocks
        self._F = self._K // self._blocks  # boom steps per force block
        self._chunk = math.gcd(self._F, self._P if self._sub > 1 else self._K)  # boom steps between events
        self._u_cmd = np.zeros(len(actuators))
        # the operator's stroke commands: commands_at's buffer holds every control, a spatial boom's slew last (the
        # slew schedule's or the lateral loop's), so a cylinder loop adds its correction to the cylinders' part
        self._u_full, self._u_op = sim._u, sim._u[: len(actuators)]
        self._valves = sim.valves
        dt = sim.boom.simulation.timestep_s
        # the valves' command interval: the coupling step, or the controller's sample time inside it
        self._interval_s = (self._P if self._sub > 1 else self._K) * dt
        # a lateral loop (through the slew drive): the slew command (the scenario's slews, or the start's) plus its
        # correction goes into the slew control; the stroke commands stay the operator's. With a cylinder loop
        # beside it (the simulation's ``lateral_loop``, a pair of controllers) both run, at the same sample time.
        self.lateral = self._loop is not None and sim.lateral_control(self._loop.controller)
        self._slew_loop = self._loop if self.lateral else getattr(sim, "lateral_loop", None)
        self.writes_slew = self._slew_loop is not None  # the slew control is the lateral loop's, not the schedule's
        if self.writes_slew:
            self._slew_ctrl, self._slew_act = physics.data.ctrl, physics.slew_actuator
            self._slews = sim.slews
            self._slew_hold = float(physics.data.ctrl[physics.slew_actuator])
            self._slew_base = self._slew_hold

    def _slew(self, update: bool) -> None:
        if update:
            self._slew_loop.update(self._slew_base)
        self._slew_ctrl[self._slew_act] = self._slew_base + self._slew_loop.correction[0]

    def apply(self, k: int, t: float) -> None:
        u = self._sim.commands_at(t)
        loop = self._loop
        if self.writes_slew:
            self._slew_base = self._slews.command_at(t) if self._slews is not None else self._slew_hold
            self._slew((k * self._K) % self._P == 0)
        if loop is not None and not self.lateral:
            u_op = self._u_op if u is self._u_full else u[: len(self._u_cmd)]
            if (k * self._K) % self._P == 0:
                loop.update(u_op)  # sensors as of the last physics step (1 ms acquisition latency)
            np.add(u_op, loop.correction, out=self._u_cmd)
            u = self._u_cmd
        self._valves.command(u, self._interval_s, self._limits)  # clamped to the ranges in place, in the valves' kernel

    def step_boom(self, after) -> None:
        """Advance the boom one coupling step (``after``: `BoomPhysics.step`'s hook inside its first step): in runs
        between the controller's samples and the coupling's force blocks (`LineCoupling.hold_block`: from the
        second block on, each block's mean pipe forces are written where it starts)."""
        if self._sub == 1 and self._blocks == 1:
            self._physics.step(self._K, after)
            return
        physics, K, P, F, C = self._physics, self._K, self._P, self._F, self._chunk
        loop, u_cmd = self._loop, self._u_cmd
        u_op = self._u_op  # the operator's command (commands_at's buffer) holds over the coupling step
        physics.step(C, after)
        for s in range(C, K, C):
            if s % F == 0:
                self._coupling.hold_block(s // F)
            if s % P == 0:
                if self.writes_slew:
                    self._slew(True)
                if not self.lateral:
                    loop.update(u_op)
                    np.add(u_op, loop.correction, out=u_cmd)
                    self._valves.command(u_cmd, self._interval_s, self._limits)
            physics.step(C)
