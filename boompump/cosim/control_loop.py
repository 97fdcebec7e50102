"""A controller in the co-simulation's loop: noisy sensors in, limited and held stroke corrections out.

The controller (any design of `boompump.controllers`: ``sample_time_s``, ``sensor_names``, ``reset``, ``output``,
``advance``) sees only the realistic sensor vector of `boompump.boom.sensors`, with the white, seeded noise of
`SensorNoise` added; its correction (m) is limited by `ActuatorLimits` (magnitude, rate from the valve's rated flow,
and the cylinder's stroke range together with the operator's command) and held until the next sample.
"""

from __future__ import annotations

import numpy as np

from boompump.boom.cylinders import ActuatorLimits
from boompump.boom.sensors import SensorNoise, force_noise_areas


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
            raise ValueError("controller: its sensors do not match the boom's sensor vector")
        cyl = [physics.boom.joints[j].cylinder for j in physics.cylinder_joints]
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
        self._lo = np.zeros(len(cyl))
        self._hi = np.zeros(len(cyl))
        self._tmp = np.zeros(len(cyl))
        self._mask = np.zeros(len(cyl), dtype=bool)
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
        lim = self.limits.max_correction_m
        # stroke range with the operator's command, magnitude, rate (valve flow)
        np.subtract(self._u_lo, u_operator, out=self._lo)
        np.maximum(self._lo, -lim, out=self._lo)
        np.subtract(self.correction, self._max_step, out=self._tmp)
        np.maximum(self._lo, self._tmp, out=self._lo)
        np.subtract(self._u_hi, u_operator, out=self._hi)
        np.minimum(self._hi, lim, out=self._hi)
        np.add(self.correction, self._max_step, out=self._tmp)
        np.minimum(self._hi, self._tmp, out=self._hi)
        np.less(u, self._lo, out=self._mask)
        sat = bool(self._mask.any())
        np.greater(u, self._hi, out=self._mask)
        sat = sat or bool(self._mask.any())
        np.clip(u, self._lo, self._hi, out=self.correction)
        c.advance(self.correction)
        self.samples += 1
        self.saturated_samples += sat
        return self.correction
